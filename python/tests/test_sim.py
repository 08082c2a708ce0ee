"""Sim: the loop one control period at a time, and snapshots."""

import numpy as np
import pytest

import garcia_twin as gt
from conftest import PAPER


@pytest.mark.parametrize("model", ["kinematic", "dynamic"])
def test_stepping_the_laws_commands_reproduces_run(paper, model):
    sc = paper.copy()
    sc.set("duration", 8.0)
    ref = gt.run(sc, model=model).trace
    sim = gt.Sim(sc, model=model)
    xs = [sim.pose[0]]
    for v, w in zip(ref["v"][:-1], ref["omega"][:-1]):
        obs = sim.step((v, w))
        xs.append(obs["pose"][0])
    assert obs["done"]
    assert np.array_equal(np.array(xs), ref["x"])
    tr = sim.trace
    for k in ("x", "y", "psi"):
        assert np.array_equal(tr[k], ref[k][:-1]), k
    with pytest.raises(RuntimeError, match="reset"):
        sim.step((0.0, 0.0))


@pytest.mark.parametrize("model", ["kinematic", "dynamic"])
def test_snapshot_restore_replays_bit_for_bit(paper, model):
    sim = gt.Sim(paper, model=model)
    rng = np.random.default_rng(3)
    cmds = [(0.2 + 0.1 * rng.standard_normal(), rng.standard_normal()) for _ in range(300)]
    for c in cmds[:100]:
        sim.step(c)
    snap = sim.snapshot()
    a = [sim.step(c) for c in cmds[100:]]
    sim.restore(snap)
    b = [sim.step(c) for c in cmds[100:]]
    assert a == b
    assert sim.time == pytest.approx(300 / paper.control_rate)


def test_reset_starts_over(paper):
    sim = gt.Sim(paper, model="dynamic")
    first = [sim.step((0.3, 0.4)) for _ in range(50)]
    sim.reset()
    again = [sim.step((0.3, 0.4)) for _ in range(50)]
    assert first == again
    assert sim.wheel_speeds is not None and len(sim.loads) == 3
    # Statics by hand: at rest the three contacts carry the robot's weight m g.
    sim.reset()
    m = paper.get("inertia.mass") + paper.get("robot.payload")
    assert sum(sim.loads) == pytest.approx(m * paper.get("physics.gravity"), rel=1e-9)


def test_record_writes_the_episode(paper, tmp_path):
    sim = gt.Sim(paper, model="kinematic")
    for _ in range(120):
        sim.step((0.2, 0.1))
    f = tmp_path / "sim.rrd"
    sim.record(str(f))
    info = gt.inspect_recording(f)
    assert info["has_footer"] and info["has_blueprint"]


def test_bad_commands(paper):
    sim = gt.Sim(paper, model="kinematic")
    with pytest.raises(TypeError):
        sim.step("fast")
    with pytest.raises(gt.SimulationError, match="non-finite"):
        sim.step((float("inf"), 0.0))
