"""Fleets from Python (issue 25, section 5): `run` and `Sim` on a fleet against the command
line, and the PettingZoo `FleetParallelEnv` against the library's fleet run."""

import math
import subprocess

import numpy as np
import pytest

import garcia_twin as gt

from conftest import ROOT, cli_binary, cli_json

LINES = ROOT / "scenarios" / "fleet" / "three_lines.toml"


@pytest.fixture
def fleet():
    return gt.Fleet.load(LINES)


def noisy_copy(tmp_path, extra="", k_c="0.5"):
    """three_lines.toml with position noise on every sensor, its asset path absolute."""
    text = LINES.read_text()
    text = text.replace('"../../assets/garcia.toml"', f'"{ROOT / "assets" / "garcia.toml"}"')
    text = text.replace("[sensor]\nrate_hz = 100.0", "[sensor]\nrate_hz = 100.0\nnoise_xy = 0.01")
    text = text.replace("k_c = 0.5", f"k_c = {k_c}")
    path = tmp_path / "noisy_lines.toml"
    path.write_text(text + extra)
    return path


def test_fleet_summary_equals_the_command_lines_json(fleet):
    for seed in (None, 5):
        args = ["--plant", "kinematic"] + ([] if seed is None else ["--seed", str(seed)])
        cli = cli_json(str(LINES), *args)
        py = gt.run(fleet, model="kinematic", seed=seed).summary
        assert py == cli
        assert [r["name"] for r in py["robots"]] == ["right", "middle", "left"]
        # The coordination term brought the three abreast: e(0) = 0.5 m of shift.
        assert py["coordination_error_initial"] == pytest.approx(0.5)
        assert py["coordination_error_final"] < 0.05


def test_the_twin_plant_on_a_fleet_is_what_the_command_line_says(fleet):
    out = subprocess.run(
        [str(cli_binary()), "run", "--json", "--no-record", str(LINES), "--plant", "twin"],
        cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        # Refused (no twin fleet yet): the same reason, in the same words.
        reason = out.stderr.strip().splitlines()[-1].split(": ", 2)[-1]
        with pytest.raises(ValueError) as e:
            gt.run(fleet, model="twin")
        assert reason in str(e.value)
        with pytest.raises(ValueError):
            gt.Sim(fleet, model="twin")
    else:
        assert gt.run(fleet, model="twin").summary == cli_json(str(LINES), "--plant", "twin")


def test_a_fleet_run_refuses_one_robots_options(fleet):
    with pytest.raises(ValueError, match="`controller`: not available for a fleet"):
        gt.run(fleet, model="kinematic", controller=lambda t, p, path: (0.0, 0.0))
    with pytest.raises(TypeError, match="Scenario or a garcia_twin.Fleet"):
        gt.run(str(LINES), model="kinematic")
    with pytest.raises(ValueError, match=r"three_lines.toml: a fleet scenario .*Fleet.load"):
        gt.Scenario.load(LINES)
    with pytest.raises(ValueError, match=r"paper_table1.toml: `robots`: must be an array"):
        gt.Fleet.load(ROOT / "scenarios" / "paper_table1.toml")


def test_sim_on_a_fleet_steps_the_run_row_for_row(fleet):
    run = gt.run(fleet, model="kinematic")
    sim = gt.Sim(fleet, model="kinematic")
    assert isinstance(sim, gt.FleetSim)
    obs = sim.observe()
    assert [o["name"] for o in obs] == fleet.robots
    for _ in range(10_000):
        if sim.done:
            break
        obs = sim.step()
    assert sim.done and sim.time == pytest.approx(fleet.duration)
    for name, tr in run.traces.items():
        for col, x in tr.items():
            np.testing.assert_array_equal(sim.traces[name][col], x, err_msg=f"{name}.{col}")
    # The observation is the plant's: the last row's true pose.
    assert obs[1]["pose"] == pytest.approx(
        (run.traces["middle"]["x"][-1], run.traces["middle"]["y"][-1], run.traces["middle"]["psi"][-1]))
    with pytest.raises(RuntimeError, match="call reset"):
        sim.step()
    sim.reset()
    assert sim.time == 0.0 and not sim.done


def test_sim_on_a_fleet_sends_the_callers_commands(fleet):
    sim = gt.Sim(fleet, model="kinematic")
    start = [o["pose"] for o in sim.observe()]
    T = 1.0 / fleet.rate_hz
    # Robot 0 stands still; robot 1 drives straight at 0.3 m/s; robot 2 runs its law.
    obs = sim.step([(0.0, 0.0), (0.3, 0.0), None])
    assert obs[0]["pose"] == pytest.approx(start[0], abs=1e-12)
    x, y, psi = start[1]
    # The kinematic unicycle: v T along the heading, the heading kept.
    assert obs[1]["pose"] == pytest.approx((x + 0.3 * T * math.cos(psi), y + 0.3 * T * math.sin(psi), psi),
                                           abs=1e-9)
    law = gt.Sim(fleet, model="kinematic").step()
    assert obs[2]["pose"] == law[2]["pose"]
    with pytest.raises(ValueError, match="one per robot"):
        sim.step([(0.0, 0.0)])


def test_parallel_api_test_passes(fleet):
    from pettingzoo.test import parallel_api_test
    from garcia_twin.multiagent import FleetParallelEnv

    parallel_api_test(FleetParallelEnv(fleet, model="kinematic"), num_cycles=300)
    parallel_api_test(FleetParallelEnv(fleet, model="kinematic", action="wheels", residual=True),
                      num_cycles=300)


def run_env(env, actions=None, seed=None, steps=100_000):
    """Step `env` to its end (or `steps`), recording observations and rewards."""
    obs, _ = env.reset(seed=seed)
    seen, rewards = [obs], []
    rng = np.random.default_rng(0)
    for _ in range(steps):
        if not env.agents:
            break
        acts = {a: (np.zeros(2) if actions is None else rng.uniform(-actions, actions, 2))
                for a in env.agents}
        obs, r, _, _, _ = env.step(acts)
        seen.append(obs)
        rewards.append(r)
    return seen, rewards


def test_zero_residual_actions_are_the_fleet_run(fleet):
    from garcia_twin.multiagent import FleetParallelEnv

    env = FleetParallelEnv(fleet, model="kinematic", residual=True, keep_trace=True)
    _, rewards = run_env(env)
    run = gt.run(fleet, model="kinematic")
    assert len(rewards) == round(fleet.duration * fleet.rate_hz)
    for name, tr in run.traces.items():
        for col, x in tr.items():
            np.testing.assert_array_equal(env.traces()[name][col], x, err_msg=f"{name}.{col}")
    # Settled on lines along x: the reward is the progress less a small penalty, so the
    # last 10 s of rewards add up to the distance each robot covered along x.
    k = round(10 * fleet.rate_hz)
    for name in fleet.robots:
        x = run.traces[name]["x"]
        covered = sum(r[name] for r in rewards[-k:])
        assert covered == pytest.approx(x[-1] - x[-1 - k], rel=1e-3)
        assert 1.5 < covered < 2.5  # about 0.2 m/s for 10 s


def test_the_fleet_env_is_deterministic_by_seed(tmp_path):
    from garcia_twin.multiagent import FleetParallelEnv

    path = noisy_copy(tmp_path)
    a = run_env(FleetParallelEnv(path, model="kinematic"), actions=0.3, seed=11, steps=200)
    b = run_env(FleetParallelEnv(path, model="kinematic"), actions=0.3, seed=11, steps=200)
    c = run_env(FleetParallelEnv(path, model="kinematic"), actions=0.3, seed=12, steps=200)
    for sa, sb in zip(a[0], b[0]):
        for k in sa:
            np.testing.assert_array_equal(sa[k], sb[k])
    assert a[1] == b[1]
    # Another seed, another sensor noise: the measured errors differ.
    assert any(not np.array_equal(sa[k], sc[k]) for sa, sc in zip(a[0], c[0]) for k in sa)


def test_reset_restarts_from_the_compiled_fleet(tmp_path):
    from garcia_twin.multiagent import FleetParallelEnv

    path = noisy_copy(tmp_path)
    env = FleetParallelEnv(path, model="kinematic", residual=True)
    first = run_env(env, seed=3, steps=150)
    # The file changes (another k_c) and then goes: a reset neither reads nor compiles it.
    noisy_copy(tmp_path, k_c="2.0")
    other = run_env(FleetParallelEnv(path, model="kinematic", residual=True), seed=3, steps=150)
    path.unlink()
    again = run_env(env, seed=3, steps=150)
    assert again[1] == first[1]
    assert other[1] != first[1]


def test_a_terminated_agent_is_removed(fleet):
    from garcia_twin.multiagent import FleetParallelEnv

    env = FleetParallelEnv(fleet, model="kinematic")
    env.reset()
    gone_at = None
    for k in range(10_000):
        if not env.agents:
            break
        # "right" drives a circle of v/ω = 0.5/1.125 = 0.44 m radius to its left, leaving
        # its line (0.5 m of cross-track allowed); the others stand still on theirs.
        acts = {a: np.array([0.5, 0.1]) if a == "right" else np.zeros(2) for a in env.agents}
        obs, rew, term, trunc, info = env.step(acts)
        assert set(obs) == set(rew) == set(term) == set(trunc) == set(info) == set(acts)
        if term.get("right"):
            gone_at = k
            assert info["right"]["termination"] == "off_path"
            assert "right" not in env.agents and env.agents == ["middle", "left"]
        elif gone_at is not None:
            assert "right" not in obs
    # Off by 0.5 m a quarter of a circle or so later: about 1.4 s at 1.125 rad/s.
    assert gone_at is not None and 0.5 * fleet.rate_hz < gone_at < 3 * fleet.rate_hz
    # The other two ran to the duration and were truncated there.
    assert not env.agents and trunc == {"middle": True, "left": True}


def test_bad_actions_and_arguments_are_refused_in_words(fleet):
    from garcia_twin.multiagent import FleetParallelEnv

    env = FleetParallelEnv(fleet, model="kinematic")
    env.reset()
    with pytest.raises(ValueError, match="robot 1: action component 0 is NaN"):
        env.step({"right": np.zeros(2), "middle": np.array([np.nan, 0.0]), "left": np.zeros(2)})
    with pytest.raises(KeyError, match="left"):
        env.step({"right": np.zeros(2), "middle": np.zeros(2)})
    with pytest.raises(ValueError, match="`action`"):
        FleetParallelEnv(fleet, model="kinematic", action="throttle")
    with pytest.raises(ValueError, match="`model`"):
        FleetParallelEnv(fleet, model="rapier")
