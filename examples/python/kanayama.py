"""Kanayama's tracking law written in Python, run on the twin and on the kinematic plant.

    python examples/python/kanayama.py [SCENARIO]

Kanayama, Kimura, Miyazaki and Noguchi, "A stable tracking control method for an
autonomous mobile robot", ICRA 1990. A reference posture moves along the path at the
desired speed v_d (θ̇_ref = v_d / |Y_r'(θ_ref)|), and

    v = v_r cos ψ_e + K_x x_e,    ω = ω_r + v_r (K_y y_e + K_ψ sin ψ_e),

with (x_e, y_e, ψ_e) the reference's posture in the robot's frame. The same law is
built in (`controller.kind = "kanayama"`); on the kinematic plant this one matches it
to 1e-9 m (python/tests/test_controller.py).
"""

import math
import pathlib
import sys

import garcia_twin as gt

ROOT = pathlib.Path(__file__).resolve().parents[2]


class Kanayama:
    def __init__(self, k_x=1.0, k_y=4.0, k_psi=8.0):
        self.k_x, self.k_y, self.k_psi = k_x, k_y, k_psi

    def reset(self, info):
        self.theta = info["initial_theta"]  # the reference starts at the scenario's θ(0)
        self.t_prev = 0.0
        self.theta_dot = 0.0

    def __call__(self, t, pose, path):
        # θ_ref by forward Euler over the hold, as the built-in law integrates it.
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
        x_e = cp * (px - x) + sp * (py - y)
        y_e = -sp * (px - x) + cp * (py - y)
        sin_e = (dy / s) * cp - (dx / s) * sp
        cos_e = (dx / s) * cp + (dy / s) * sp
        v = v_d * cos_e + self.k_x * x_e
        omega = omega_r + v_d * (self.k_y * y_e + self.k_psi * sin_e)
        return v, omega


def main():
    path = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "scenarios" / "paper_table1.toml"
    sc = gt.Scenario.load(path)
    out = ROOT / "out"
    out.mkdir(exist_ok=True)
    print(f"Kanayama in Python on {sc.name}")
    print("| plant | RMS cross-track [m] | max cross-track [m] | real-time factor |")
    print("|---|---|---|---|")
    for model in ("kinematic", "dynamic"):
        r = gt.run(sc, model=model, controller=Kanayama(), record=str(out / f"kanayama-py-{model}.rrd"))
        s = r.summary
        print(f"| {model} | {s['rms_cross_track_m']:.4f} | {s['max_cross_track_m']:.4f} | {s['real_time_factor']:.0f}× |")
    print(f"recordings: {out}/kanayama-py-*.rrd (open with `rerun`)")


if __name__ == "__main__":
    main()
