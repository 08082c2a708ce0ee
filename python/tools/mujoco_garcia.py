"""An independent MuJoCo model of the Acroname Garcia: a test oracle for garcia-twin.

Written from the specs (``../shared/spec/robot-garcia.md``, ``controller.md``)
and the robot asset (``assets/garcia.toml``), not from garcia-twin's code: the
asset's numbers are read here and turned into an MJCF model, so that each
number has one source. MuJoCo (a 3-D engine with soft contacts) does
everything garcia-twin's rapier2d twin does with its own planar, rigid
solvers:

* chassis: a free body, the asset's mass (less the wheels'), centre of mass
  and yaw inertia; its normal loads come from MuJoCo's 3-D contacts, not from
  statics;
* two wheels on hinges, point contacts (a sphere of the wheel radius: the
  spec's track B is between the contact points), Coulomb friction μ on an
  elliptic cone, made rigid with MuJoCo's no-slip solver;
* a frictionless caster sphere at ``caster_x`` with the rolling resistance
  c·N (N: MuJoCo's contact force) applied against its motion;
* the DC gearmotor law, applied as the actuator torque every step:
  i = (V − k ω)/R clamped to ± current_limit, k = k_t N, torque
  η k i while the motor drives the wheel (k i ω ≥ 0) and k i / η while the
  wheel drives the motor (the gearbox loses 1 − η of the power either way),
  the viscous b ω as joint damping, the rotor's N² J_r as armature;
* the motor module's firmware: a PI speed loop at ``rate_hz`` on a quantised
  encoder (floor to ticks), back-EMF feed-forward k·ω_set, the output clamped
  to the battery, the integral frozen while the voltage is clamped or the
  driver limits the current in the error's direction (conditional
  integration).

It writes logs in the project's CSV format (docs/calibration.md): motion
capture of P, the axle midpoint, at 120 Hz and the wheel set-points sent.

    python python/tools/mujoco_garcia.py --out out/mj.csv --set motor.resistance=4.4

This file is a test oracle, kept out of the installed ``garcia_twin`` package.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
from dataclasses import dataclass, field

import numpy as np

try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

ROOT = pathlib.Path(__file__).resolve().parents[2]
ASSET = ROOT / "assets" / "garcia.toml"
#: Wheel–floor friction and gravity: the scenario defaults (docs/scenarios.md).
FRICTION = 0.8
GRAVITY = 9.81
#: MuJoCo's step [s]: the motor's electrical time constant J R/(η k²) is ~9 ms
#: on the Garcia's free wheel, so the explicit back-EMF is resolved 18 times.
TIMESTEP = 5e-4
#: Contacts as rigid as MuJoCo makes them: a stiff normal (time constant
#: 2 ms, critically damped, 0.5 mm penetration width), friction 100 times
#: stiffer than the normal (impratio) and the no-slip pass, which removes the
#: soft contacts' creep under a tangential force. With MuJoCo's default
#: impratio of 1 the 16 s excitation ends 10 mm from the twin, with 100 2.3 mm.
SOLREF = "0.002 1"
IMPRATIO = 100
NOSLIP_ITERATIONS = 30
#: Motion capture rate [Hz] (OptiTrack Flex 13, the spec's sensor).
POSE_RATE = 120.0
#: Caster sphere radius [m]: the asset gives none; only its contact matters.
CASTER_RADIUS = 0.01
#: Below this speed the caster's rolling resistance fades linearly [m/s]
#: (a regularised Coulomb law: no chatter about rest).
CASTER_V_EPS = 5e-3
#: Time the robot settles onto its contacts before the log starts [s].
SETTLE_S = 0.5


def load_asset(path: pathlib.Path = ASSET, overrides: dict | None = None) -> dict:
    """The asset's values as a flat dict of dotted keys (``motor.resistance``).

    ``overrides`` replaces values (the perturbed robot); the registry's
    per-wheel keys ``geometry.wheel_radius_left`` / ``_right`` default to
    ``geometry.wheel_radius``.
    """
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    flat = {}
    for section, table in doc.items():
        if isinstance(table, dict):
            for k, v in table.items():
                if not isinstance(v, dict):
                    flat[f"{section}.{k}"] = v
    r = flat["geometry.wheel_radius"]
    flat.setdefault("geometry.wheel_radius_left", r)
    flat.setdefault("geometry.wheel_radius_right", r)
    for k, v in (overrides or {}).items():
        if k not in flat:
            raise KeyError(f"{path}: no asset key `{k}` to override")
        flat[k] = v
    return flat


@dataclass
class Motor:
    """A DC gearmotor seen at the wheel (quasi-static current, no inductance)."""

    v_max: float
    resistance: float
    k: float  # k_t N: torque constant at the wheel = back-EMF constant [N m/A]
    eta: float
    i_max: float

    @classmethod
    def from_asset(cls, a: dict) -> "Motor":
        """The motor of asset values ``a``."""
        return cls(
            v_max=a["motor.battery_voltage"],
            resistance=a["motor.resistance"],
            k=a["motor.torque_constant"] * a["motor.gear_ratio"],
            eta=a["motor.gear_efficiency"],
            i_max=a["motor.current_limit"],
        )

    def current(self, volts: float, omega: float) -> float:
        """Winding current i = (V − k ω)/R, clamped to the driver's limit [A]."""
        i = (volts - self.k * omega) / self.resistance
        return max(-self.i_max, min(self.i_max, i))

    def torque(self, volts: float, omega: float) -> float:
        """Gearbox torque at the wheel [N m]: η k i motoring, k i / η generating."""
        i = self.current(volts, omega)
        factor = self.eta if self.k * i * omega >= 0.0 else 1.0 / self.eta
        return factor * self.k * i


@dataclass
class SpeedLoop:
    """One wheel's firmware PI loop with back-EMF feed-forward (the asset's ``wheel_speed_loop``)."""

    kp: float
    ki: float
    kff: float
    period: float
    rad_per_tick: float
    integral: float = 0.0
    last_read: float = 0.0
    volts: float = 0.0

    def encoder(self, angle: float) -> float:
        """The angle a quadrature encoder reports: whole ticks, rounded down."""
        return math.floor(angle / self.rad_per_tick) * self.rad_per_tick

    def update(self, set_point: float, angle: float, omega: float, motor: Motor) -> float:
        """One loop period: the new terminal voltage [V], held until the next.

        ``omega`` is the wheel's true speed: the driver limits the winding's
        actual current, and the loop knows when its driver is limiting.
        """
        read = self.encoder(angle)
        measured = (read - self.last_read) / self.period
        self.last_read = read
        e = set_point - measured
        ff = self.kff * set_point
        trial = self.integral + e * self.period
        v_trial = ff + self.kp * e + self.ki * trial
        v = max(-motor.v_max, min(motor.v_max, v_trial))
        i_free = (v - motor.k * omega) / motor.resistance
        clamped, limited = v != v_trial, abs(i_free) > motor.i_max
        stuck = math.copysign(1.0, v_trial if clamped else i_free)
        if not (clamped or limited) or math.copysign(1.0, e) != stuck:
            self.integral = trial
        self.volts = max(-motor.v_max, min(motor.v_max, ff + self.kp * e + self.ki * self.integral))
        return self.volts


def wheel_mass(a: dict) -> float:
    """Mass of one wheel [kg], a uniform disc of the asset's spin inertia: 2 J / r²."""
    return 2.0 * a["wheels.wheel_inertia"] / a["geometry.wheel_radius"] ** 2


def chassis_inertial(a: dict) -> tuple[float, list[float], list[float]]:
    """Mass, centre of mass (relative to the wheel-centre frame) and diagonal inertia of the chassis.

    The asset's mass, centre of mass and yaw inertia are the whole robot's, so
    the wheels' share (a point mass at each hub for the yaw) is taken out.
    Roll and pitch inertias, which the asset does not give, are those of a
    uniform box of its footprint and height.
    """
    mw, r, half = wheel_mass(a), a["geometry.wheel_radius"], a["geometry.wheel_separation"] / 2
    m = a["inertia.mass"] - 2 * mw
    com_world = np.array([a["inertia.com_x"], a["inertia.com_y"], a["inertia.com_z"]])
    com = (a["inertia.mass"] * com_world - 2 * mw * np.array([0.0, 0.0, r])) / m
    # Parallel axes about the robot's centre of mass: the wheels (a disc's
    # J/2 about a diameter, at the hubs) and the chassis' own offset.
    hubs = [np.array([0.0, s * half]) for s in (1, -1)]
    wheels = sum(a["wheels.wheel_inertia"] / 2 + mw * float(np.sum((hub - com_world[:2]) ** 2)) for hub in hubs)
    izz = a["inertia.yaw_inertia"] - wheels - m * float(np.sum((com[:2] - com_world[:2]) ** 2))
    l, w, h = a["geometry.length"], a["geometry.width"], a["geometry.height"]
    ixx, iyy = m * (w**2 + h**2) / 12, m * (l**2 + h**2) / 12
    return m, [com[0], com[1], com[2] - r], [ixx, iyy, izz]


def build_xml(a: dict, friction: float = FRICTION) -> str:
    """The MJCF model of the Garcia of asset values ``a``, on a flat floor of friction μ."""
    r, half = a["geometry.wheel_radius"], a["geometry.wheel_separation"] / 2
    m, com, inertia = chassis_inertial(a)
    mw, jw = wheel_mass(a), a["wheels.wheel_inertia"]
    armature = a["motor.gear_ratio"] ** 2 * a["motor.rotor_inertia"]
    cx, rc = a["wheels.caster_x"], CASTER_RADIUS
    l, w, h, nose = a["geometry.length"], a["geometry.width"], a["geometry.height"], a["geometry.axle_to_nose"]
    box_x = nose - l / 2

    def wheel(name: str, y: float, radius: float) -> str:
        return f"""
      <body name="{name}" pos="0 {y} 0">
        <joint name="{name}" type="hinge" axis="0 1 0" damping="{a['motor.viscous_friction']}" armature="{armature}"/>
        <inertial pos="0 0 0" mass="{mw}" diaginertia="{jw / 2} {jw} {jw / 2}"/>
        <geom name="{name}" type="sphere" size="{radius}" contype="1" conaffinity="0" condim="3" friction="{friction} 0 0"/>
      </body>"""

    return f"""<mujoco model="garcia">
  <option timestep="{TIMESTEP}" gravity="0 0 {-GRAVITY}" integrator="implicitfast" cone="elliptic"
          impratio="{IMPRATIO}" noslip_iterations="{NOSLIP_ITERATIONS}"/>
  <default><geom solref="{SOLREF}" solimp="0.95 0.99 0.0005"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="50 50 0.1" contype="1" conaffinity="1" condim="3" friction="{friction} 0 0"/>
    <body name="chassis" pos="0 0 {r}">
      <freejoint/>
      <inertial pos="{com[0]} {com[1]} {com[2]}" mass="{m}" diaginertia="{inertia[0]} {inertia[1]} {inertia[2]}"/>
      <geom name="body" type="box" pos="{box_x} 0 {h / 2}" size="{l / 2} {w / 2 - 0.02} {h / 2}" contype="0" conaffinity="0"/>
      <geom name="caster" type="sphere" pos="{cx} 0 {rc - r}" size="{rc}" contype="1" conaffinity="0" condim="1" priority="1" friction="0 0 0"/>
      {wheel("wheel_left", half, a["geometry.wheel_radius_left"])}
      {wheel("wheel_right", -half, a["geometry.wheel_radius_right"])}
    </body>
  </worldbody>
  <actuator>
    <motor name="left" joint="wheel_left"/>
    <motor name="right" joint="wheel_right"/>
  </actuator>
</mujoco>"""


@dataclass
class Schedule:
    """An open-loop schedule: wheel set-points [rad/s] held over each duration [s]."""

    steps: list[tuple[float, float, float]] = field(default_factory=list)

    def at(self, t: float) -> tuple[float, float]:
        """The (left, right) set-points in force at time ``t``."""
        start = 0.0
        for dur, left, right in self.steps:
            if t < start + dur:
                return left, right
            start += dur
        return 0.0, 0.0

    def duration(self) -> float:
        """Length of the schedule [s]."""
        return sum(s[0] for s in self.steps)


def excitation(seed: int = 3, steps: int = 36, dwell: float = 0.4) -> Schedule:
    """Steps and turns rich enough to excite the motor, from rest to rest.

    A seeded random walk of both wheels' set-points in steps of 0 or ±2 rad/s
    (within ±6 rad/s), each held ``dwell`` seconds: a 2 rad/s step stays inside
    the 0.6 A current limit (k·Δω + kp·Δω = 1.9 V over 4 Ω), where the winding
    resistance shapes the transient, and unequal steps turn and arc both ways.
    It ends with a staircase back to rest.
    """
    rng = np.random.default_rng(seed)
    wheels, out = np.zeros(2), [(0.5, 0.0, 0.0)]
    for _ in range(steps):
        wheels = np.clip(wheels + 2.0 * rng.integers(-1, 2, size=2), -6.0, 6.0)
        out.append((dwell, float(wheels[0]), float(wheels[1])))
    while np.any(wheels != 0.0):
        wheels -= 2.0 * np.sign(wheels)
        out.append((dwell, float(wheels[0]), float(wheels[1])))
    out.append((0.5, 0.0, 0.0))
    return Schedule(out)


def scenario_toml(schedule: Schedule, asset: pathlib.Path, friction: float = FRICTION) -> str:
    """A garcia-twin scenario running ``schedule`` open loop on ``asset``: the twin on the same commands.

    Its pose sensor and commands run at the log's 120 Hz, its floor has the
    same μ; each set-point change is two points at one time (a step).
    """
    points, t = [], 0.0
    prev = (0.0, 0.0)
    for dur, left, right in schedule.steps:
        points += [f"  [{t!r}, {prev[0]!r}, {prev[1]!r}],", f"  [{t!r}, {left!r}, {right!r}],"]
        prev, t = (left, right), t + dur
    points.append(f"  [{t!r}, {prev[0]!r}, {prev[1]!r}],")
    body = "\n".join(points)
    return f"""name = "mujoco_excitation"
description = "The MuJoCo oracle's excitation schedule (python/tools/mujoco_garcia.py)"
duration = {schedule.duration()!r}

[initial]
x = 0.0
y = 0.0
psi = 0.0

[robot]
asset = "{asset.resolve()}"

[sensor]
rate_hz = {POSE_RATE!r}

[physics]
dt = 0.001
friction = {friction!r}

[commands]
rate_hz = {POSE_RATE!r}
wheels = [
{body}
]
"""


class Garcia:
    """A MuJoCo Garcia: model, data, motors and firmware, stepped together."""

    def __init__(self, asset: dict, friction: float = FRICTION):
        import mujoco

        self.mj = mujoco
        self.a = asset
        self.model = mujoco.MjModel.from_xml_string(build_xml(asset, friction))
        self.data = mujoco.MjData(self.model)
        self.motor = Motor.from_asset(asset)
        self.loop_every = round(1.0 / (asset["wheel_speed_loop.rate_hz"] * TIMESTEP))
        period = self.loop_every * TIMESTEP
        kff = self.motor.k if asset["wheel_speed_loop.feedforward"] else 0.0
        # No tick count in the asset: an ideal encoder (a tick far below any motion).
        q = 2 * math.pi / asset.get("wheel_speed_loop.encoder_ticks_per_rev", 2**40)
        self.loops = [SpeedLoop(asset["wheel_speed_loop.kp"], asset["wheel_speed_loop.ki"], kff, period, q)
                      for _ in range(2)]
        j = lambda n: self.model.joint(n)  # noqa: E731
        self.qpos = [j("wheel_left").qposadr[0], j("wheel_right").qposadr[0]]
        self.dof = [j("wheel_left").dofadr[0], j("wheel_right").dofadr[0]]
        self.chassis = self.model.body("chassis").id
        self.caster = self.model.geom("caster").id
        self.k = 0
        self.set_points = (0.0, 0.0)
        self.max_set = asset["wheels.max_wheel_speed"] / asset["geometry.wheel_radius"]

    def pose(self) -> tuple[float, float, float]:
        """(x, y, ψ) of P, the axle midpoint (the chassis frame's origin)."""
        x, y, _ = self.data.xpos[self.chassis]
        w, qx, qy, qz = self.data.xquat[self.chassis]
        return x, y, math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))

    def caster_force(self) -> None:
        """Rolling resistance c·N at the caster, against its contact's motion."""
        d, mj = self.data, self.mj
        d.xfrc_applied[self.chassis] = 0.0
        for c in range(d.ncon):
            con = d.contact[c]
            if self.caster not in (con.geom1, con.geom2):
                continue
            f6 = np.zeros(6)
            mj.mj_contactForce(self.model, d, c, f6)
            vel = np.zeros(6)
            mj.mj_objectVelocity(self.model, d, mj.mjtObj.mjOBJ_GEOM, self.caster, vel, 0)
            v = vel[3:5]
            speed = float(np.hypot(*v))
            if speed == 0.0:
                return
            fade = min(1.0, speed / CASTER_V_EPS)
            force = np.zeros(3)
            force[:2] = -self.a["wheels.caster_rolling_resistance"] * f6[0] * fade * v / speed
            arm = con.pos - d.xipos[self.chassis]
            d.xfrc_applied[self.chassis, :3] = force
            d.xfrc_applied[self.chassis, 3:] = np.cross(arm, force)

    def step(self) -> None:
        """One MuJoCo step: the firmware on its period, the motors, the caster, the physics."""
        d = self.data
        if self.k % self.loop_every == 0:
            for i, lp in enumerate(self.loops):
                sp = max(-self.max_set, min(self.max_set, self.set_points[i]))
                lp.update(sp, d.qpos[self.qpos[i]], d.qvel[self.dof[i]], self.motor)
        for i, lp in enumerate(self.loops):
            d.ctrl[i] = self.motor.torque(lp.volts, d.qvel[self.dof[i]])
        self.caster_force()
        self.mj.mj_step(self.model, d)
        self.k += 1

    def settle(self, seconds: float = SETTLE_S) -> None:
        """Let the robot sink onto its soft contacts, motors holding zero; then restart the clock."""
        for _ in range(round(seconds / TIMESTEP)):
            self.step()
        self.k = 0
        for lp in self.loops:
            lp.integral, lp.volts = 0.0, 0.0


def simulate(asset: dict, schedule: Schedule, friction: float = FRICTION) -> list[tuple]:
    """Rows (t, x, y, ψ, ω_set_left, ω_set_right) at the pose rate, from rest.

    A row's set-points are sent at its time and hold to the next row, as the
    log format reads them. The heading is unwrapped.
    """
    g = Garcia(asset, friction)
    g.settle()
    rows, frame, psi_prev, turns = [], -1, None, 0.0
    n = round(schedule.duration() / TIMESTEP)
    for k in range(n + 1):
        t = k * TIMESTEP
        if math.floor(t * POSE_RATE + 1e-9) > frame:
            frame = math.floor(t * POSE_RATE + 1e-9)
            x, y, psi = (float(c) for c in g.pose())
            if psi_prev is not None:
                turns += round((psi_prev - psi) / (2 * math.pi))
            psi_prev = psi
            g.set_points = schedule.at(t)
            rows.append((t, x, y, psi + 2 * math.pi * turns, *g.set_points))
        if k < n:
            g.step()
    return rows


def write_log(path: pathlib.Path, rows: list[tuple], nominal: dict) -> None:
    """The project's CSV log: pose of P and both command pairs (v, ω with the nominal r, B)."""
    r, b = nominal["geometry.wheel_radius"], nominal["geometry.wheel_separation"]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as f:
        f.write("# MuJoCo Garcia (python/tools/mujoco_garcia.py)\n# start = rest\n")
        f.write("t,x,y,psi,wheel_left,wheel_right,v,omega\n")
        for t, x, y, psi, wl, wr in rows:
            v, om = r * (wl + wr) / 2, r * (wr - wl) / b
            f.write(f"{t!r},{x!r},{y!r},{psi!r},{wl!r},{wr!r},{v!r},{om!r}\n")
    tmp.replace(path)


def parse_overrides(items: list[str]) -> dict:
    """``KEY=VALUE`` strings as a dict of floats; a clear error otherwise."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[key.strip()] = float(value)
        except ValueError:
            sys.exit(f"--set {item!r}: expected KEY=NUMBER, e.g. motor.resistance=4.4")
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line: write one log of the (perturbed) Garcia on the excitation schedule."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--asset", type=pathlib.Path, default=ASSET)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="perturb an asset value of the simulated robot (the log's truth)")
    p.add_argument("--friction", type=float, default=FRICTION)
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--scenario", type=pathlib.Path,
                   help="also write the schedule as a garcia-twin scenario (the twin on the same commands)")
    args = p.parse_args(argv)
    if args.scenario:
        args.scenario.write_text(scenario_toml(excitation(), args.asset, args.friction))
    nominal = load_asset(args.asset)
    asset = load_asset(args.asset, parse_overrides(args.set))
    rows = simulate(asset, excitation(), args.friction)
    write_log(args.out, rows, nominal)
    print(f"{args.out}: {len(rows)} rows, {rows[-1][0]:.3f} s, final pose "
          f"({rows[-1][1]:.4f}, {rows[-1][2]:.4f}, {rows[-1][3]:.4f})")


if __name__ == "__main__":
    main()
