"""`VectorPathFollowEnv(randomize="FILE.posterior.toml")`: each episode's robot drawn from a
calibration's posterior, a multivariate normal truncated to the keys' hard ranges."""

import math

import numpy as np
import pytest

from conftest import PAPER

# B and R correlated (ρ = 0.6), far inside their hard ranges; the latency uncorrelated
# with them, its mean 0.8 σ above its hard range's lower end 0 s: 21 % of its normal
# lies below 0 and is cut off, which moves its mean and leaves B's and R's alone.
KEYS = ["geometry.wheel_separation", "motor.resistance", "sensor.latency"]
MEAN = np.array([0.1778, 4.0, 0.004])
STD = np.array([0.002, 0.4, 0.005])
RHO = 0.6
COV = np.diag(STD**2)
COV[0, 1] = COV[1, 0] = RHO * STD[0] * STD[1]

POSTERIOR = f"""source = "hand-written for the tests"
keys = {KEYS!r}
units = ["m", "Ω", "s"]
mean = {MEAN.tolist()!r}
covariance = {COV.tolist()!r}
""".replace("'", '"')


@pytest.fixture
def posterior(tmp_path):
    p = tmp_path / "robot.posterior.toml"
    p.write_text(POSTERIOR, encoding="utf-8")
    return p


def draws(env, resets):
    """The robots of `resets` successive episodes of every sub-env, (resets · N, k)."""
    rows = []
    for i in range(resets):
        _, info = env.reset(seed=7) if i == 0 else env.reset()
        rows.append(np.column_stack([info["randomized"][k] for k in KEYS]))
        assert (info["episode_index"] == i).all()
    return np.vstack(rows)


def truncated_below(mu, sigma, lo):
    """Mean and std of N(mu, sigma²) truncated to [lo, ∞) (closed form)."""
    a = (lo - mu) / sigma
    pdf = math.exp(-a * a / 2) / math.sqrt(2 * math.pi)
    tail = 0.5 * math.erfc(a / math.sqrt(2))
    lam = pdf / tail
    return mu + sigma * lam, sigma * math.sqrt(1 + a * lam - lam * lam)


def test_posterior_draws_have_its_mean_covariance_and_truncation(posterior):
    from garcia_twin.gym import VectorPathFollowEnv

    env = VectorPathFollowEnv(100, PAPER, randomize=posterior, num_threads=2)
    p = env.posterior()
    assert p["keys"] == KEYS
    np.testing.assert_allclose(p["mean"], MEAN)
    np.testing.assert_allclose(p["covariance"], COV)
    x = draws(env, 40)
    n = len(x)
    assert n == 4000
    # Every draw is a distinct robot, inside the hard range (latency ≥ 0 s).
    assert len(np.unique(x[:, 1])) == n
    assert (x[:, 2] >= 0).all()
    # B and R: the sample mean within 4 standard errors σ/√n (n = 4000: 0.063 σ).
    se = STD[:2] / math.sqrt(n)
    assert (np.abs(x[:, :2].mean(axis=0) - MEAN[:2]) < 4 * se).all(), x[:, :2].mean(axis=0)
    # Their variances within 4 standard errors of a sample variance, σ² √(2/n) (9 %),
    # and their correlation within 4 (1 − ρ²)/√n (0.04).
    var = x[:, :2].var(axis=0, ddof=1)
    assert (np.abs(var / STD[:2] ** 2 - 1) < 4 * math.sqrt(2 / n)).all(), var
    r = np.corrcoef(x[:, 0], x[:, 1])[0, 1]
    assert abs(r - RHO) < 4 * (1 - RHO**2) / math.sqrt(n), r
    # The latency: the truncated normal's mean and std (closed form), not the
    # untruncated mean 0.004 s, which lies 22 standard errors below.
    m, s = truncated_below(MEAN[2], STD[2], 0.0)
    assert abs(x[:, 2].mean() - m) < 4 * s / math.sqrt(n), (x[:, 2].mean(), m)
    assert abs(x[:, 2].mean() - MEAN[2]) > 10 * s / math.sqrt(n)
    assert abs(x[:, 2].std(ddof=1) / s - 1) < 4 * math.sqrt(2 / n)
    # Uncorrelated keys stay uncorrelated (|r| within 4/√n).
    for j in (0, 1):
        assert abs(np.corrcoef(x[:, j], x[:, 2])[0, 1]) < 4 / math.sqrt(n)
    env.close()


def test_the_same_seed_draws_the_same_robots_whatever_the_envs_and_threads(posterior):
    from garcia_twin.gym import VectorPathFollowEnv

    small = VectorPathFollowEnv(3, PAPER, randomize=posterior, num_threads=1)
    large = VectorPathFollowEnv(8, PAPER, randomize=str(posterior), num_threads=2)
    a = draws(small, 3).reshape(3, 3, -1)
    b = draws(large, 3).reshape(3, 8, -1)
    # Sub-env k's episode e is the same robot in both.
    np.testing.assert_array_equal(a, b[:, :3])
    # Episodes and sub-envs differ from one another.
    assert len(np.unique(b[..., 1])) == 24
    # reset(seed=…) numbers the episodes from 0 again: the same robots.
    _, info = large.reset(seed=7)
    np.testing.assert_array_equal(info["randomized"]["motor.resistance"], b[0, :, 1])
    _, info = large.reset(seed=8)
    assert (info["randomized"]["motor.resistance"] != b[0, :, 1]).all()


def test_an_autoreset_draws_the_next_robot(posterior):
    from garcia_twin.gym import VectorPathFollowEnv

    env = VectorPathFollowEnv(2, PAPER, randomize=posterior, seed=3)
    _, info = env.reset(seed=3)
    first = info["randomized"]["motor.resistance"].copy()
    # Drive both straight at full speed off the path: each terminates, and the next
    # step starts its episode 1 with a new robot (NEXT_STEP autoreset).
    for _ in range(2000):
        _, _, term, trunc, info = env.step(np.tile([1.0, 0.0], (2, 1)))
        if (info["episode_index"] == 1).all():
            break
    assert (info["episode_index"] == 1).all()
    again = VectorPathFollowEnv(2, PAPER, randomize=posterior)
    again.reset(seed=3)
    _, info2 = again.reset()
    np.testing.assert_array_equal(info["randomized"]["motor.resistance"],
                                  info2["randomized"]["motor.resistance"])
    assert (info["randomized"]["motor.resistance"] != first).all()


def test_a_bad_posterior_names_the_file_and_the_reason(tmp_path):
    from garcia_twin.gym import VectorPathFollowEnv

    missing = tmp_path / "none.posterior.toml"
    with pytest.raises(FileNotFoundError, match="none.posterior.toml"):
        VectorPathFollowEnv(1, PAPER, randomize=missing)
    for text, says in [
        ("keys = [\n", "bad.posterior.toml"),
        (POSTERIOR.replace("[0.1778, 4.0, 0.004]", "[0.1778, 4.0]"), "mean"),
        (POSTERIOR.replace("motor.resistance", "motor.resistence"), "motor.resistence"),
        (POSTERIOR.replace(str(float(COV[2, 2])), "-1.0"), "covariance"),
        (POSTERIOR.replace("4.0,", "nan,"), "mean"),
    ]:
        bad = tmp_path / "bad.posterior.toml"
        bad.write_text(text, encoding="utf-8")
        with pytest.raises(ValueError, match=says) as e:
            VectorPathFollowEnv(1, PAPER, randomize=bad)
        assert "bad.posterior.toml" in str(e.value)
    with pytest.raises(ValueError, match="posterior.toml"):
        VectorPathFollowEnv(1, PAPER, randomize=42)
