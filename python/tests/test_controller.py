"""Your own controller: a Python law in the Rust loop."""

import math
import traceback

import numpy as np
import pytest

import garcia_twin as gt
from conftest import PAPER


class Kanayama:
    """Kanayama, Kimura, Miyazaki and Noguchi (ICRA 1990), as src/sim/controller/kanayama.rs:
    a reference moving along the path at v_d, θ̇_ref = v_d / s(θ_ref), and
    v = v_r cos ψ_e + K_x x_e, ω = ω_r + v_r (K_y y_e + K_ψ sin ψ_e)."""

    def __init__(self, k_x=1.0, k_y=4.0, k_psi=8.0):
        self.k = (k_x, k_y, k_psi)

    def reset(self, info):
        self.theta = info["initial_theta"]
        self.t_prev = 0.0
        self.theta_dot = 0.0

    def __call__(self, t, pose, path):
        # The built-in law integrates θ_ref by forward Euler over the hold.
        self.theta += self.theta_dot * (t - self.t_prev)
        self.t_prev = t
        x, y, psi = pose
        px, py = path.point(self.theta)
        dx, dy = path.derivative(self.theta)
        s = math.hypot(dx, dy)
        v_d, _ = path.desired_speed(t)
        self.theta_dot = v_d / s
        omega_r = path.curvature(self.theta) * s * self.theta_dot
        sp, cp = math.sin(psi), math.cos(psi)
        ex, ey = px - x, py - y
        x_e, y_e = cp * ex + sp * ey, -sp * ex + cp * ey
        sin_e = (dy / s) * cp - (dx / s) * sp
        cos_e = (dx / s) * cp + (dy / s) * sp
        k_x, k_y, k_psi = self.k
        return (v_d * cos_e + k_x * x_e, omega_r + v_d * (k_y * y_e + k_psi * sin_e))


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
