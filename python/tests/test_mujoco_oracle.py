"""An independent engine as the twin's oracle: logs of a MuJoCo Garcia, replayed and calibrated by garcia-twin.

python/tools/mujoco_garcia.py builds the Garcia in MuJoCo from the specs and
the asset (3-D soft contacts, its own motor and firmware code, nothing of
garcia-twin's). Its logs are the "real robot" here: the twin must replay the
nominal one closely, and `calibrate` must recover a perturbed robot's values
within the ± it reports (docs/calibration.md, "An independent engine").
"""

import json
import math
import pathlib
import subprocess
import sys

import pytest

from conftest import ROOT, cli_binary

pytest.importorskip("mujoco", reason="the MuJoCo oracle needs the `mujoco` package (pip install mujoco)")
pytest.importorskip("tomllib" if sys.version_info >= (3, 11) else "tomli",
                    reason="reading the asset needs tomllib (Python >= 3.11) or tomli")
sys.path.insert(0, str(ROOT / "python" / "tools"))
import mujoco_garcia as mg  # noqa: E402

R_TRUE = 4.4  # the asset's 4.0 Ω + 10 %
R_LEFT_TRUE = 0.0508 * 0.98  # the left wheel 2 % small


def garcia_twin(*args: str) -> dict:
    """`garcia-twin ARGS --json`, parsed."""
    out = subprocess.run([str(cli_binary()), *args, "--json"], cwd=ROOT, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """MuJoCo logs of the excitation schedule: nominal, R + 10 %, left radius − 2 %."""
    d = tmp_path_factory.mktemp("mujoco")
    nominal = mg.load_asset()
    cases = {"nominal": {}, "resistance": {"motor.resistance": R_TRUE},
             "radius": {"geometry.wheel_radius_left": R_LEFT_TRUE}}
    out = {}
    for name, overrides in cases.items():
        rows = mg.simulate(mg.load_asset(overrides=overrides), mg.excitation())
        mg.write_log(d / f"{name}.csv", rows, nominal)
        out[name] = d / f"{name}.csv"
    return out


def calibrate(log: pathlib.Path, keys: str, *extra: str) -> dict:
    """The calibration report of `keys` fitted to `log`, by fitted key."""
    rep = garcia_twin("calibrate", str(log), "--fit", keys, "--out", str(log.with_suffix(".toml")), *extra)
    return {p["key"]: p for p in rep["parameters"]}


def sigmas_off(p: dict, truth: float) -> float:
    """How many reported standard deviations the fit is from the truth."""
    return abs(p["fitted"] - truth) / p["std"]


def test_mujoco_model_is_the_assets_robot():
    """The generated model has the asset's total mass and, about its centre of mass, its yaw inertia."""
    mujoco = pytest.importorskip("mujoco")
    a = mg.load_asset()
    g = mg.Garcia(a)
    mujoco.mj_forward(g.model, g.data)
    masses = g.model.body_mass[1:]
    assert math.isclose(sum(masses), a["inertia.mass"], rel_tol=1e-12)
    com = sum(m * g.data.xipos[i + 1] for i, m in enumerate(masses)) / sum(masses)
    assert abs(com[0] - a["inertia.com_x"]) < 1e-12 and abs(com[2] - a["inertia.com_z"]) < 1e-12
    # Yaw inertia of all bodies about the vertical through the centre of mass.
    izz = 0.0
    for i, m in enumerate(masses):
        rot = g.data.ximat[i + 1].reshape(3, 3)
        i_world = rot @ (g.model.body_inertia[i + 1] * rot.T)
        d = g.data.xipos[i + 1][:2] - com[:2]
        izz += i_world[2, 2] + m * float(d @ d)
    assert math.isclose(izz, a["inertia.yaw_inertia"], rel_tol=1e-9)


def rigid_straight_step(a: dict, set_point: float, times_ms: list[int]) -> list[float]:
    """The left wheel's speed [rad/s] at ``times_ms`` after a set-point step from rest, both wheels
    alike, for a rigid robot rolling straight without slip: (J + m r²/2) ω̇ = τ_motor − b ω − r F_c/2,
    F_c = c N_c the caster's resistance with its load from the statics with the inertial load
    (N_c = m g (c_x − a h/g)/x_c), integrated at 1 µs. The firmware and motor law are the oracle's."""
    m, r, h, g = a["inertia.mass"], a["geometry.wheel_radius"], a["inertia.com_z"], mg.GRAVITY
    j_eff = a["wheels.wheel_inertia"] + a["motor.gear_ratio"] ** 2 * a["motor.rotor_inertia"] + m * r * r / 2
    motor = mg.Motor.from_asset(a)
    loop = mg.SpeedLoop(a["wheel_speed_loop.kp"], a["wheel_speed_loop.ki"], motor.k,
                        1.0 / a["wheel_speed_loop.rate_hz"], 2 * math.pi / 2**40)
    dt, every = 1e-6, round(1.0 / (a["wheel_speed_loop.rate_hz"] * 1e-6))
    w = angle = accel = 0.0
    out = []
    for k in range(max(times_ms) * 1000):
        if k % every == 0:
            loop.update(set_point, angle, w, motor)
        n_c = max(0.0, m * g * (a["inertia.com_x"] - accel * h / g) / a["wheels.caster_x"])
        caster = a["wheels.caster_rolling_resistance"] * n_c * min(1.0, r * w / mg.CASTER_V_EPS) * r / 2
        w_dot = (motor.torque(loop.volts, w) - a["motor.viscous_friction"] * w - caster) / j_eff
        w, angle, accel = w + w_dot * dt, angle + (w + w_dot * dt) * dt, r * w_dot
        if (k + 1) % 1000 == 0 and (k + 1) // 1000 in times_ms:
            out.append(w)
    return out


def test_mujoco_wheel_step_is_the_rigid_robots():
    """A 2 rad/s step from rest, ideal encoders: MuJoCo's wheel speed follows the rigid
    straight-line robot within 1.5 % at 5 ms and 0.5 % from 10 ms on (measured 0.7 % and
    ≤ 0.12 %). The oracle's soft 3-D contacts and free chassis add nothing a rigid robot
    would not do. (The twin follows the same rigid robot within 1.5 % at 1 ms and 0.3 % at
    0.1 ms: tests/wheel_step.rs; it was 10 % slower at 20 ms before its motor step was
    coupled to the wheel contact: docs/calibration.md.)"""
    a = mg.load_asset()
    a["wheel_speed_loop.encoder_ticks_per_rev"] = 2**40
    times = [5, 10, 20, 40, 80]
    ref = rigid_straight_step(a, 2.0, times)
    g = mg.Garcia(a)
    g.settle()
    g.set_points = (2.0, 2.0)
    got, per = [], round(1e-3 / mg.TIMESTEP)
    for k in range(1, max(times) + 1):
        for _ in range(per):
            g.step()
        if k in times:
            got.append(float(g.data.qvel[g.dof[0]]))
    for t, want, have in zip(times, ref, got):
        assert abs(have - want) < (0.015 if t < 10 else 0.005) * want, (t, want, have)


def test_twin_replays_the_nominal_mujoco_robot_within_2_mm(logs):
    """The twin follows the MuJoCo Garcia open loop over the whole 16 s log within 2 mm
    (measured 0.98 mm; 2.29 mm before the twin's motor step was coupled to its wheel
    contact, when this bound was 7 mm), 0.5 mm RMS at 1 s (measured 0.14 mm, was 0.31),
    and within a sixth of the kinematic plant's error at 1 s (2.08 mm)."""
    rep = garcia_twin("replay", str(logs["nominal"]), "--no-record", "--horizons", "1")
    twin, kin = rep["twin"], rep["kinematic"]
    assert twin["max_position_m"] < 2e-3, twin
    assert twin["horizons"][0]["rms_position_m"] < 5e-4
    assert twin["horizons"][0]["rms_position_m"] < kin["horizons"][0]["rms_position_m"] / 6, (twin, kin)


def test_resistance_interval_covers_with_the_considered_keys(logs):
    """R of the MuJoCo robot (4.4 Ω) lies inside the reported 95 % interval with the default
    consider; the jackknife alone (`--consider none`) is over ten times narrower."""
    with_consider = calibrate(logs["resistance"], "motor.resistance")["motor.resistance"]
    assert sigmas_off(with_consider, R_TRUE) < 1.96, with_consider
    alone = calibrate(logs["resistance"], "motor.resistance", "--consider", "none")["motor.resistance"]
    assert alone["fitted"] == with_consider["fitted"]
    # Measured: 4.027 ± 0.042 Ω alone, −8.5 % and 8.9 σ from the truth; the
    # considered keys widen it to ± 0.94 Ω (docs/calibration.md says why).
    # (3.944 ± 0.033, 13.7 σ, before the twin's motor step was coupled.)
    assert alone["std"] < with_consider["std"] / 10, (alone, with_consider)


def test_wheel_radii_recovered_and_covered(logs):
    """A left wheel 2 % small: both radii within 0.1 % of the truth (measured 0.004 % and
    0.014 %) and inside their 95 % intervals."""
    fit = calibrate(logs["radius"], "wheel_radius_left,wheel_radius_right")
    for key, truth in [("geometry.wheel_radius_left", R_LEFT_TRUE), ("geometry.wheel_radius_right", 0.0508)]:
        p = fit[key]
        assert abs(p["fitted"] - truth) < 1e-3 * truth, p
        assert sigmas_off(p, truth) < 1.96, p
