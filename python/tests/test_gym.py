"""The Gymnasium environments: checker, determinism over threads, NEXT_STEP autoreset,
randomisation that reaches the physics, clipping and bad input."""

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import garcia_twin  # noqa: E402  (registers GarciaTwin/PathFollow-v0)
from garcia_twin.gym import PathFollowEnv, VectorPathFollowEnv, default_scenario  # noqa: E402


def paper(**values):
    sc = garcia_twin.Scenario.load(default_scenario())
    if values:
        sc.update(values)
    return sc


def test_check_env_passes_without_warnings(tmp_path):
    from gymnasium.utils.env_checker import check_env

    for mode in (None, "rgb_array", "rerun"):
        # Made through the registry, so that the checker can remake it in other modes.
        # (make deep-copies its arguments: the scenario goes by its path.)
        env = gymnasium.make("GarciaTwin/PathFollow-v0", scenario=default_scenario(),
                             render_mode=mode, rrd_dir=str(tmp_path)).unwrapped
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env, skip_render_check=mode is None)
        assert [str(w.message) for w in caught] == []
        env.close()


def test_rgb_array_draws_the_robot_where_it_is():
    env = PathFollowEnv(paper(duration=2.0), render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (400, 400, 3) and img.dtype == np.uint8
    robot = np.all(img == (230, 120, 30), axis=2)
    path = np.all(img == (40, 70, 200), axis=2)
    assert robot.sum() > 20 and path.sum() > 500
    for _ in range(30):
        env.step(np.array([1.0, 0.0]))
    moved = np.all(env.render() == (230, 120, 30), axis=2)
    assert (moved & ~robot).sum() > 20


def test_registered_and_made_by_gymnasium():
    env = gymnasium.make("GarciaTwin/PathFollow-v0")
    obs, info = env.reset(seed=3)
    assert obs.shape == (10,) and info["episode_index"] == 0
    venv = gymnasium.make_vec("GarciaTwin/PathFollow-v0", num_envs=3,
                              vectorization_mode="vector_entry_point",
                              scenario=paper(duration=1.0))
    obs, _ = venv.reset(seed=3)
    assert obs.shape == (3, 10)
    assert venv.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP


def rollout(threads, steps=150):
    env = VectorPathFollowEnv(4, paper(duration=0.5), num_threads=threads, seed=11,
                              randomize={"physics.friction": (0.3, 0.9),
                                         "sensor.latency": (0.0, 0.04)})
    assert env.native.num_threads == threads
    rng = np.random.default_rng(5)
    obs, info = env.reset(seed=11)
    out = [obs]
    rewards = []
    drawn = [info["randomized"]["physics.friction"]]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, (4, 2)) * [0.6, 0.3] + [0.3, 0])
        out.append(obs)
        rewards.append(r)
        drawn.append(info["randomized"]["physics.friction"])
    return np.array(out), np.array(rewards), np.array(drawn)


def test_same_seed_same_results_on_one_and_two_threads():
    o1, r1, d1 = rollout(1)
    o2, r2, d2 = rollout(2)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
    # 0.5 s episodes at 120 Hz: several autoresets in 150 steps, each a fresh draw.
    assert len(np.unique(d1)) > 4
    assert np.all((d1 >= 0.3) & (d1 <= 0.9))


def test_a_reset_from_the_copied_start_is_a_fresh_episode():
    # Without randomisation every episode starts from one start state built
    # once and copied; a "randomised" key drawn from a one-point range makes
    # the env compile the scenario and build the twin anew at every episode.
    # Both must give the same episodes bit for bit, on the dynamic plant, over
    # several autoresets, on two threads (each thread's copies reuse the
    # physics workspaces of the episodes it dropped). With sensor noise, so
    # that each episode's own seed shows.
    sc = paper(**{"duration": 0.3, "sensor.noise_xy": 0.01, "sensor.noise_psi": 0.02})
    mu = sc.get("physics.friction")
    rng = np.random.default_rng(3)
    acts = rng.uniform(-1, 1, (120, 4, 2)) * [0.6, 0.5] + [0.3, 0]

    def rollout(**kw):
        env = VectorPathFollowEnv(4, sc, num_threads=2, seed=7, **kw)
        out = [env.reset(seed=7)[0]]
        ends = 0
        for a in acts:
            obs, r, term, trunc, info = env.step(a)
            out.append(np.concatenate([obs, r[:, None], env.native.poses()], axis=1))
            ends += int(term.sum() + trunc.sum())
        return out, ends, info["episode_index"]

    copied, ends, episodes = rollout()
    built, _, _ = rollout(randomize={"physics.friction": (mu, mu)})
    assert ends >= 8 and min(episodes) >= 2
    for k, (a, b) in enumerate(zip(copied, built)):
        assert np.array_equal(a, b), f"step {k}"


def test_autoreset_follows_next_step():
    # 1 m off the figure eight's start: past the 0.5 m limit, terminated at once.
    env = VectorPathFollowEnv(2, paper(**{"initial.x": 1.6}), seed=0)
    first, info = env.reset(seed=0)
    assert list(info["episode_index"]) == [0, 0]
    obs, r, term, trunc, info = env.step(np.zeros((2, 2)))
    assert term.all() and not trunc.any()
    assert list(info["termination"]) == [1, 1]
    # The next step resets and ignores the action: the first observation of
    # episode 1, reward 0, neither terminated nor truncated.
    obs, r, term, trunc, info = env.step(np.full((2, 2), 0.7))
    assert np.array_equal(obs, first)
    assert np.all(r == 0.0) and not term.any() and not trunc.any()
    assert list(info["episode_index"]) == [1, 1]
    obs, r, term, trunc, info = env.step(np.zeros((2, 2)))
    assert term.all()


def test_reset_mask_resets_only_the_masked():
    env = VectorPathFollowEnv(3, paper(duration=1.0), seed=0)
    first, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(np.full((3, 2), 0.3))
    obs2, info = env.reset(options={"reset_mask": np.array([False, True, False])})
    assert np.array_equal(obs2[1], first[1]) and np.array_equal(obs2[[0, 2]], obs[[0, 2]])
    assert list(info["episode_index"]) == [0, 1, 0] and list(info["_t"]) == [False, True, False]
    # Five updates at 120 Hz on the 1 ms physics clock: t = 42 ms.
    assert list(info["t"]) == [0.042, 0.0, 0.042]


def test_truncation_at_the_duration_then_reset():
    env = VectorPathFollowEnv(1, paper(duration=0.1), model="kinematic", teacher=True)
    env.reset(seed=0)
    steps = 0
    while True:
        obs, r, term, trunc, info = env.step(env.law_actions())
        steps += 1
        if trunc[0]:
            break
        assert steps < 100
    assert not term[0] and steps == 12 and abs(info["t"][0] - 0.1) < 1e-9
    obs, r, term, trunc, info = env.step(np.zeros((1, 2)))
    assert r[0] == 0.0 and info["t"][0] == 0.0 and info["episode_index"][0] == 1


def test_law_commands_through_the_env_reproduce_run():
    sc = paper(duration=3.0)
    res = garcia_twin.run(sc, model="kinematic")
    env = VectorPathFollowEnv(1, sc, model="kinematic", teacher=True)
    env.reset(seed=0)
    xs = []
    for _ in range(len(res.trace["t"]) - 1):
        env.step(env.law_actions())
        xs.append(env.native.poses()[0])
    xs = np.array(xs)
    assert np.max(np.abs(xs[:, 0] - res.trace["x"][1:])) < 1e-9
    assert np.max(np.abs(xs[:, 1] - res.trace["y"][1:])) < 1e-9


def test_randomised_friction_is_in_info_and_in_the_physics():
    # Full speed with a turn: on μ = 0.05 the wheels spin out and the robot barely
    # moves; on μ = 0.9 they grip. Same actions, same wheel commands.
    runs = {}
    for mu in (0.05, 0.9):
        env = VectorPathFollowEnv(1, paper(duration=2.0), seed=1,
                                  randomize={"physics.friction": (mu, mu)})
        _, info = env.reset(seed=1)
        assert info["randomized"]["physics.friction"][0] == mu
        poses = [env.native.poses()[0]]
        for _ in range(60):
            obs, _, term, _, info = env.step(np.array([[1.0, 0.6]]))
            assert info["randomized"]["physics.friction"][0] == mu
            poses.append(env.native.poses()[0])
            assert not term[0]
        p = np.array(poses)
        # Distance the chassis travelled, and the speed the wheels claim (obs v).
        runs[mu] = (np.hypot(*np.diff(p[:, :2], axis=0).T).sum(), obs[0, 6])
    (low, v_low), (high, v_high) = runs[0.05], runs[0.9]
    assert low < 0.5 * high, runs
    # The wheels turned about as fast on both floors: the difference is slip.
    assert v_low > 0.5 * v_high, runs


def test_an_action_outside_the_space_is_clipped():
    env = VectorPathFollowEnv(2, paper(duration=1.0), seed=0)
    env.reset(seed=0)
    for _ in range(10):
        obs, r, _, _, info = env.step(np.array([[5.0, -3.0], [1.0, -1.0]]))
        assert list(info["clipped"]) == [True, False]
        assert np.array_equal(obs[0], obs[1]) and r[0] == r[1]


def test_nan_action_raises_value_error():
    env = VectorPathFollowEnv(2, paper(duration=1.0))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[0.1, 0.0], [np.nan, 0.0]]))
    single = PathFollowEnv(paper(duration=1.0))
    single.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        single.step(np.array([np.inf, 0.0]))


def test_bad_randomize_key_names_the_nearest():
    with pytest.raises(KeyError, match="physics.friction"):
        VectorPathFollowEnv(1, paper(), randomize={"physics.frction": (0.3, 0.9)})
    with pytest.raises(ValueError, match="low ≤ high"):
        VectorPathFollowEnv(1, paper(), randomize={"physics.friction": (0.9, 0.3)})
    with pytest.raises(ValueError, match="sensor.latency"):
        VectorPathFollowEnv(1, paper(), randomize={"sensor.latency": (0.0, 5.0)})


def test_rerun_mode_writes_each_episode(tmp_path):
    env = PathFollowEnv(paper(duration=0.2), render_mode="rerun", rrd_dir=str(tmp_path))
    for seed in (0, None):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(np.array([0.25, 0.0]))
            done = term or trunc
    env.close()
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["episode_0000.rrd", "episode_0001.rrd"]
    assert all((tmp_path / f).stat().st_size > 1000 for f in files)
