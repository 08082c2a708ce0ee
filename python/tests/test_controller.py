"""Your own controller: a Python law in the Rust loop."""

import importlib.util
import math
import traceback

import numpy as np
import pytest

import garcia_twin as gt
from conftest import PAPER, ROOT


def _load_example(name):
    """A module of examples/python, so that the test runs the example's own law."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / "python" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# Kanayama's law written in Python (examples/python/kanayama.py), as
# src/sim/controller/kanayama.rs derives it.
Kanayama = _load_example("kanayama").Kanayama


def kanayama_scenario():
    sc = gt.Scenario.load(PAPER)
    sc.set("controller.kind", "kanayama")
    return sc


def test_python_kanayama_matches_the_built_in_to_a_nanometre():
    sc = kanayama_scenario()
    built_in = gt.run(sc, model="kinematic").trace
    mine = gt.run(sc, model="kinematic", controller=Kanayama()).trace
    for k in ("x", "y"):
        err = np.max(np.abs(built_in[k] - mine[k]))
        assert err < 1e-9, (k, err)


def test_python_controller_on_the_twin_runs_faster_than_real_time():
    sc = kanayama_scenario()
    r = gt.run(sc, model="dynamic", controller=Kanayama())
    assert r.summary["real_time_factor"] > 1
    assert r.summary["rms_cross_track_m"] < 0.05


def test_wheel_speed_commands_drive_a_circle_of_radius_v_over_omega():
    sc = gt.Scenario.load(PAPER)
    sc.set("duration", 10.0)
    r_w, b = 0.0, 0.0

    class Wheels:
        def reset(self, info):
            nonlocal r_w, b
            r_w, b = info["wheel_radius"], info["wheel_separation"]

        def __call__(self, t, pose, path):
            v, omega = 0.2, 0.5
            return gt.Wheels((v - omega * b / 2) / r_w, (v + omega * b / 2) / r_w)

    tr = gt.run(sc, model="kinematic", controller=Wheels()).trace
    x, y = tr["x"], tr["y"]
    # The circle's centre is R = v/ω to the left of the start.
    x0, y0, psi0 = x[0], y[0], tr["psi"][0]
    R = 0.2 / 0.5
    cx, cy = x0 - R * math.sin(psi0), y0 + R * math.cos(psi0)
    assert np.max(np.abs(np.hypot(x - cx, y - cy) - R)) < 1e-9


def test_an_exception_in_the_controller_propagates_with_its_traceback(tmp_path):
    sc = gt.Scenario.load(PAPER)
    f = tmp_path / "boom.rrd"

    def boom(t, pose, path):
        if t > 1.0:
            raise ZeroDivisionError("the law divided by zero")
        return (0.1, 0.0)

    with pytest.raises(ZeroDivisionError, match="divided by zero") as e:
        gt.run(sc, model="dynamic", controller=boom, record=str(f))
    assert "boom" in "".join(traceback.format_tb(e.value.__traceback__))
    info = gt.inspect_recording(f)
    assert info["has_footer"] and info["has_blueprint"]


def test_nan_and_wrong_shapes_are_refused(tmp_path):
    sc = gt.Scenario.load(PAPER)
    with pytest.raises(gt.SimulationError, match="non-finite") as e:
        gt.run(sc, controller=lambda t, p, path: (float("nan"), 0.0), record=str(tmp_path / "n.rrd"))
    assert e.value.result is not None
    assert gt.inspect_recording(tmp_path / "n.rrd")["has_footer"]
    with pytest.raises(TypeError, match=r"\(v, omega\)"):
        gt.run(sc, controller=lambda t, p, path: (1.0, 2.0, 3.0), record=str(tmp_path / "s.rrd"))
    assert gt.inspect_recording(tmp_path / "s.rrd")["has_footer"]
    with pytest.raises(TypeError, match="callable"):
        gt.run(sc, controller=42)


def test_the_path_helpers_are_consistent(paper):
    seen = {}

    def probe(t, pose, path):
        seen["path"] = path
        return (0.0, 0.0)

    sc = paper.copy()
    sc.set("duration", 0.05)
    gt.run(sc, model="kinematic", controller=probe)
    path = seen["path"]
    # The paper's eight (a cos θ, b cos θ sin θ) with a = 1, b = 2 at θ = 0: (1, 0), tangent +y.
    assert path.point(0.0) == pytest.approx((1.0, 0.0))
    assert path.tangent(0.0) == pytest.approx((0.0, 1.0))
    th = 0.7
    x, y = path.point(th)
    assert path.closest(x, y, near=th) == pytest.approx(th, abs=1e-9)
    # Curvature by finite differences of the heading along arc length.
    h = 1e-5
    dpsi = path.heading(th + h) - path.heading(th - h)
    ds = math.hypot(*np.subtract(path.point(th + h), path.point(th - h)))
    assert path.curvature(th) == pytest.approx(dpsi / ds, rel=1e-5)
    assert path.domain()[0] == "periodic"
