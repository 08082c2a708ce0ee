"""Speed of the Python package.

    python python/bench.py            # every section
    python python/bench.py vector     # some of them

Figures are printed, never asserted: this machine is shared and noisy.
"""

import pathlib
import statistics
import sys
import time

import numpy as np

import garcia_twin as gt

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper_table1.toml"


def bench_vector_env(env_steps=3200, repeat=3):
    """VectorPathFollowEnv on the twin (paper scenario): env-steps/s for 1, 8 and 64
    sub-environments on 1 and 2 threads, and the 2-thread/1-thread ratio at 64.

    Each figure is the median of `repeat` passes of about `env_steps` env-steps (one
    control period of 1/120 s each, eight physics steps), the 1- and 2-thread pools
    alternated pass by pass so that both see the same load. Actions are fixed random
    draws, so some episodes end and autoreset inside the timing, as in training.
    """
    from garcia_twin.gym import VectorPathFollowEnv

    sc = gt.Scenario.load(PAPER)
    print("## VectorPathFollowEnv (paper scenario, dynamic plant, 120 Hz steps)")
    print("| envs | 1 thread [env-steps/s] | 2 threads [env-steps/s] | 2/1 |")
    print("|---|---|---|---|")
    ratio64 = None
    for n in (1, 8, 64):
        steps = max(env_steps // n, 20)
        acts = np.random.default_rng(0).uniform(-1, 1, (steps, n, 2)) * [0.3, 0.1] + [0.25, 0]
        envs = {t: VectorPathFollowEnv(n, sc, num_threads=t, seed=0) for t in (1, 2)}
        rates = {1: [], 2: []}
        for _ in range(repeat):
            for t, env in envs.items():
                env.reset(seed=0)
                t0 = time.perf_counter()
                for a in acts:
                    env.step(a)
                rates[t].append(n * steps / (time.perf_counter() - t0))
        r1, r2 = statistics.median(rates[1]), statistics.median(rates[2])
        print(f"| {n} | {r1:,.0f} | {r2:,.0f} | {r2 / r1:.2f} |")
        if n == 64:
            ratio64 = r2 / r1
    print()
    print(f"2 threads / 1 thread at 64 envs: {ratio64:.2f}× (target ≥ 1.8)")
    print()


SECTIONS = {
    "vector": bench_vector_env,
}

if __name__ == "__main__":
    wanted = sys.argv[1:] or list(SECTIONS)
    for name in wanted:
        if name not in SECTIONS:
            sys.exit(f"unknown section {name!r}; sections: {', '.join(SECTIONS)}")
        SECTIONS[name]()
