"""Train a linear path-following policy on the twin by the cross-entropy method.

    python examples/python/train_cem.py [--generations 20] [--population 32] [--duration 12]

No deep-learning framework: the policy is a = tanh(W · (obs ⊙ scale) + b), 2 × 10 + 2
parameters, and CEM keeps a Gaussian over them. Each generation draws `population`
candidates and runs each for one episode on its own sub-environment of
VectorPathFollowEnv (the paper scenario on the physics twin, shortened to `duration`
seconds, so that the 64-wide vector steps in Rust across threads); the best quarter
(the elite) sets the next mean and standard deviation.

At the end the best mean policy and the scenario's own maneuvering law (its commands
read from the same environment with teacher=True, so through the same action scaling,
physics and reward) are both run once and compared: return, RMS and largest true
cross-track error, and the path covered.
"""

import argparse
import time

import numpy as np

import garcia_twin as gt
from garcia_twin.gym import VectorPathFollowEnv, default_scenario

# Observation scales: errors in m and rad, curvatures in 1/m, v in m/s, ω in rad/s,
# wheel speeds in rad/s (up to ~20): all of order one after scaling.
SCALE = np.array([2.0, 4.0, 1.0, 0.5, 0.5, 0.5, 2.0, 0.5, 0.05, 0.05])


def policy(params, obs):
    """The candidates' actions: params (P, 22), obs (P, 10) → (P, 2)."""
    w = params[:, :20].reshape(-1, 2, 10)
    b = params[:, 20:]
    return np.tanh(np.einsum("pij,pj->pi", w, obs * SCALE) + b)


def episode_returns(env, act):
    """One episode per sub-env from a seeded reset: the return of each (the steps after
    its first termination or truncation, autoreset ones included, are not counted), its
    RMS and largest true cross-track error [m], its path covered [m] and its RMS
    cross-track error over the episode's second half [m] (after the start's transient;
    NaN if it ended before)."""
    obs, _ = env.reset(seed=0)
    n = env.num_envs
    ret = np.zeros(n)
    sq = np.zeros(n)
    worst = np.zeros(n)
    covered = np.zeros(n)
    steps = np.zeros(n)
    late_sq = np.zeros(n)
    late = np.zeros(n)
    half = 0.5 * env.native.duration
    live = np.ones(n, dtype=bool)
    while live.any():
        obs, r, term, trunc, info = env.step(act(obs))
        y = info["cross_track"]
        ret += np.where(live, r, 0.0)
        sq += np.where(live, y * y, 0.0)
        worst = np.where(live, np.maximum(worst, np.abs(y)), worst)
        covered += np.where(live, info["progress"], 0.0)
        steps += live
        in_late = live & (info["t"] > half)
        late_sq += np.where(in_late, y * y, 0.0)
        late += in_late
        live &= ~(term | trunc)
    with np.errstate(invalid="ignore", divide="ignore"):
        late_rms = np.sqrt(late_sq / late)
    return ret, np.sqrt(sq / steps), worst, covered, late_rms


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--population", type=int, default=32)
    ap.add_argument("--duration", type=float, default=12.0, help="episode length [s]")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    sc = gt.Scenario.load(default_scenario())
    sc.set("duration", args.duration)
    env = VectorPathFollowEnv(args.population, sc, num_threads=args.threads)
    rng = np.random.default_rng(args.seed)
    dim = 22
    mean = np.zeros(dim)
    # Start by driving forward at about the scenario's 0.25 m/s (v = a₀ v_max, 1 m/s).
    mean[20] = np.arctanh(0.25)
    std = np.full(dim, 0.5)
    n_elite = max(2, args.population // 4)
    t0 = time.perf_counter()
    print(f"CEM: {args.population} candidates × {args.generations} generations, "
          f"{args.duration:g} s episodes on the twin ({env.native.num_threads} threads)")
    for g in range(args.generations):
        cand = mean + std * rng.standard_normal((args.population, dim))
        cand[0] = mean  # the current mean is always evaluated
        ret, rms, *_ = episode_returns(env, lambda o: policy(cand, o))
        elite = cand[np.argsort(ret)[-n_elite:]]
        mean = elite.mean(axis=0)
        std = elite.std(axis=0) + 0.02 * (1 - g / args.generations)
        best = np.argmax(ret)
        print(f"gen {g + 1:2d}: best return {ret[best]:7.3f} m (RMS cross-track "
              f"{rms[best] * 100:5.1f} cm), mean {ret.mean():7.3f} m, "
              f"elapsed {time.perf_counter() - t0:5.1f} s")

    one = VectorPathFollowEnv(1, sc, teacher=True)
    pol = episode_returns(one, lambda o: policy(mean[None, :], o))
    law = episode_returns(one, lambda o: one.law_actions())
    print()
    print("| controller | return [m] | RMS cross-track [cm] | max cross-track [cm] "
          "| RMS cross-track, 2nd half [cm] | path covered [m] |")
    print("|---|---|---|---|---|---|")
    for name, (r, rms, worst, cov, late) in (("CEM linear policy", pol), ("maneuvering law", law)):
        print(f"| {name} | {r[0]:.3f} | {rms[0] * 100:.1f} | {worst[0] * 100:.1f} "
              f"| {late[0] * 100:.1f} | {cov[0]:.2f} |")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
