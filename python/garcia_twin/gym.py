"""Gymnasium environments of the twin: follow a scenario's path with the Garcia.

``PathFollowEnv`` (registered as ``GarciaTwin/PathFollow-v0``) is one episode at a time;
``VectorPathFollowEnv`` steps N of them in Rust across threads, with the GIL released.
Both are the Rust library's task ``garcia_twin::sim::gym_task`` on the scenario's
sampled loop: the scenario's physics, sensor (rate, latency, noise), control rate and
duration, with the agent in the controller's place.

Spaces
------
Action: ``Box(-1, 1, (2,), float64)``, held for one control period T = 1/``rate_hz``.

- ``action="twist"``: (v, ω) = (a₀ v_max, a₁ ω_max);
- ``action="wheels"``: (ω_l, ω_r) = (a₀ w_max, a₁ w_max).

v_max is the robot asset's ``wheels.max_wheel_speed`` (the rim speed the twin clamps
each wheel to; 1.0 m/s on the Garcia), ω_max = 2 v_max / B and w_max = v_max / r with
the asset's ``geometry.wheel_separation`` B and ``geometry.wheel_radius`` r. A component
outside [−1, 1] is clipped to it (``info["clipped"]`` says so); NaN or ±inf raises
``ValueError``.

Observation: ``Box(float64)`` of length 7 + len(lookahead), from the *measured* pose
(what the scenario's sensor gives a controller) against the closest point of the path,
tracked from step to step:

- ``x_e``, ``y_e`` [m]: the robot's position in the path frame at the closest point
  (x along the tangent, y to the left; x_e ≈ 0 but past an open path's end, y_e the
  signed cross-track error);
- ``psi_e`` [rad]: heading minus the path's heading, in (−π, π];
- ``kappa_i`` [1/m]: the path's signed curvature at arc length ``lookahead[i]`` ahead
  (default 0.25, 0.5, 1.0 m);
- ``v`` [m/s], ``omega`` [rad/s]: the unicycle of the wheel speeds (controller's r, B);
- ``w_left``, ``w_right`` [rad/s]: the true wheel speeds (the held command's on the
  kinematic plant).

Reward (metres, from the *true* pose): r = Δs − T (w_y y² + w_ψ ψ̃² + w_v (Δs/T − v_d)²):
Δs the progress of the closest point along the path during the step, y and ψ̃ the true
cross-track and heading errors at its end, v_d the scenario's desired speed; weights
``cross_track`` w_y = 1 /(m s), ``heading`` w_ψ = 0.1 m/(rad² s), ``speed`` w_v = 0 s/m by
default. A return is the path length covered minus ∫(w_y y² + w_ψ ψ̃² + w_v (ṡ − v_d)²) dt.

Termination: the true position farther than ``off_path_limit`` (0.5 m) from the path, a
collision of the chassis with the arena, or a tipped contact (a wheel's or the caster's
normal load ≤ 0 N). ``info["termination"]`` names it. Truncation: the scenario's
duration.

Autoreset (vector env): Gymnasium's default NEXT_STEP mode. The step after a sub-env's
termination or truncation resets it and ignores its action: it returns the new episode's
first observation, reward 0 and terminated = truncated = False.

Randomisation: ``randomize={"physics.friction": (0.3, 0.9), "sensor.latency": (0, 0.04)}``
draws each registry key uniformly from its range for every episode of every sub-env,
from a ChaCha8 stream keyed by (seed, sub-env index, episode number): the same seed
gives the same episodes on any number of threads. The drawn values are in
``info["randomized"]``.

``randomize="out/robot.posterior.toml"`` (the posterior ``calibrate --out out/robot.toml``
writes) draws each episode's keys from the calibration's posterior instead: a
multivariate normal truncated to the keys' hard ranges, written into the episode's
scenario and robot asset as a sweep's ``design = "posterior"`` writes a variant. Episode
e of sub-env k under seed s is ``Posterior::draw_at(s, k · 2⁴⁴ + e)``: the same seed
gives the same robots, and sub-env k's robots do not depend on the number of sub-envs
or threads. ``posterior()`` returns the file's keys, mean and covariance.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

import gymnasium
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native

__all__ = ["PathFollowEnv", "VectorPathFollowEnv", "TERMINATIONS", "default_scenario"]

#: ``info["termination"]`` codes of the native environment, by name.
TERMINATIONS = ("", "off_path", "collision", "tipped")


def default_scenario() -> str:
    """The paper scenario (``scenarios/paper_table1.toml`` of the source tree)."""
    return _native.default_scenario_path()


def _scenario(scenario) -> _native.Scenario:
    if scenario is None:
        scenario = default_scenario()
    if isinstance(scenario, _native.Scenario):
        return scenario
    return _native.Scenario.load(os.fspath(scenario))


def _observation_space(lookahead_len: int) -> spaces.Box:
    """Finite bounds no run reaches: the parameter registry's for positions (10⁴ m),
    speeds (100 m/s), yaw rates (10³ rad/s) and wheel speeds (10⁴ rad/s); curvature
    10⁴ /m (a 0.1 mm radius); ψ_e within ±π."""
    high = np.array([1e4, 1e4, np.pi] + [1e4] * lookahead_len + [100.0, 1e3, 1e4, 1e4])
    return spaces.Box(-high, high, dtype=np.float64)


def _native_env(scenario, num_envs, *, model, action, lookahead, off_path_limit, weights,
                randomize, num_threads, seed, keep_trace, teacher):
    return _native.VecPathFollow(
        _scenario(scenario),
        int(num_envs),
        model=model,
        action=action,
        lookahead=None if lookahead is None else [float(x) for x in lookahead],
        off_path_limit=float(off_path_limit),
        weights=weights,
        randomize=os.fspath(randomize) if isinstance(randomize, os.PathLike) else randomize,
        num_threads=num_threads,
        seed=seed,
        keep_trace=keep_trace,
        teacher=teacher,
    )


class VectorPathFollowEnv(VectorEnv):
    """N path-following episodes stepped together in Rust (see the module's docstring
    for the spaces, reward, termination, NEXT_STEP autoreset and ``randomize``).

    ``VectorPathFollowEnv(num_envs=8, scenario=None, model="twin", action="twist",
    lookahead=(0.25, 0.5, 1.0), off_path_limit=0.5, weights=None, randomize=None,
    num_threads=None, seed=None, teacher=False)``: ``scenario`` is a path or a
    ``Scenario`` (default: the paper's); ``num_threads`` the threads that step it, the
    caller's among them (default: one per core); ``seed`` the draws' seed until
    ``reset(seed=…)`` (default the scenario's); ``randomize`` a dict of ranges or the
    path of a calibration's ``FILE.posterior.toml`` (see the module's docstring); ``teacher=True`` runs the scenario's own law alongside, whose normalised
    commands ``law_actions()`` gives (for baselines and imitation).

    ``info`` holds arrays of length N: ``episode_index`` (each sub-env's episode number;
    not ``episode``, which RecordEpisodeStatistics writes),
    ``randomized`` (a dict of key → drawn values), ``clipped``, ``termination`` (codes,
    see ``TERMINATIONS``), ``cross_track`` [m], ``progress`` [m] and ``t`` [s]; each with
    its ``_key`` mask.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 8, scenario=None, model: str = "twin",
                 action: str = "twist", lookahead=(0.25, 0.5, 1.0), off_path_limit: float = 0.5,
                 weights: dict | None = None, randomize: dict | None = None,
                 num_threads: int | None = None, seed: int | None = None,
                 teacher: bool = False):
        self._native = _native_env(
            scenario, num_envs, model=model, action=action, lookahead=lookahead,
            off_path_limit=off_path_limit, weights=weights, randomize=randomize,
            num_threads=num_threads, seed=seed, keep_trace=False, teacher=teacher)
        self.num_envs = int(num_envs)
        self.render_mode = None
        k = self._native.obs_len
        self.single_observation_space = _observation_space(k - 7)
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float64)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._obs = np.zeros((self.num_envs, k), dtype=np.float64)
        self._keys = self._native.keys()

    @property
    def native(self):
        """The native engine (``garcia_twin._native.VecPathFollow``)."""
        return self._native

    def posterior(self) -> dict | None:
        """With ``randomize="FILE.posterior.toml"``: ``{"keys": [...], "mean": (k,) array,
        "covariance": (k, k) array}`` of the file (SI units); else None."""
        p = self._native.posterior()
        if p is None:
            return None
        keys, mean, cov = p
        return {"keys": list(keys), "mean": np.asarray(mean), "covariance": np.asarray(cov)}

    def _info(self) -> dict[str, Any]:
        n = self._native
        mask = np.ones(self.num_envs, dtype=bool)
        drawn = n.drawn()
        info = {
            "episode_index": n.episodes().astype(np.int64),
            "randomized": {k: drawn[:, i].copy() for i, k in enumerate(self._keys)},
            "clipped": n.clipped(),
            "termination": n.termination(),
            "cross_track": n.cross_track(),
            "progress": n.progress(),
            "t": n.times(),
        }
        for k in list(info):
            info["_" + k] = mask
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset every sub-env (``seed``: number the episodes from 0 under it), or with
        ``options={"reset_mask": mask}`` (a bool array of length N) only those where
        ``mask`` is true, each to its next episode (the seed is then that of the last
        full reset)."""
        mask = None if options is None else options.get("reset_mask")
        if mask is None:
            super().reset(seed=seed)
            self._native.reset(self._obs, seed=seed)
            return self._obs.copy(), self._info()
        if seed is not None:
            raise ValueError("a seed goes with a full reset, not with `reset_mask`")
        if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_
                and mask.shape == (self.num_envs,)):
            raise TypeError(f"`options['reset_mask']` must be a numpy bool array of shape "
                            f"({self.num_envs},)")
        self._native.reset_mask(mask, self._obs)
        info = self._info()
        for k in list(info):
            if k.startswith("_"):
                info[k] = mask.copy()
        return self._obs.copy(), info

    def step(self, actions):
        """Step every sub-env; NEXT_STEP autoreset (see the class docstring)."""
        a = np.ascontiguousarray(actions, dtype=np.float64).reshape(self.num_envs, 2)
        self._native.step(a, self._obs)
        n = self._native
        return self._obs.copy(), n.rewards(), n.terminated(), n.truncated(), self._info()

    def law_actions(self) -> np.ndarray:
        """The normalised action the scenario's own law commands now (needs ``teacher=True``)."""
        return self._native.law_actions()


class PathFollowEnv(gymnasium.Env):
    """One path-following episode of a scenario (see the module's docstring for the
    spaces, reward, termination and truncation).

    ``PathFollowEnv(scenario=None, model="twin", action="twist", render_mode=None,
    lookahead=(0.25, 0.5, 1.0), off_path_limit=0.5, weights=None, randomize=None,
    rrd_dir="episodes")``. ``render_mode="rgb_array"``: ``render()`` draws the arena, the
    path and the robot (numpy only). ``render_mode="rerun"``: every episode is written to
    ``rrd_dir/episode_NNNN.rrd`` when it ends (or when ``reset``/``close`` cuts it), with
    the command line's blueprint. Stepping a finished episode raises ``RuntimeError``.
    """

    metadata = {"render_modes": ["rgb_array", "rerun"], "render_fps": 30}

    def __init__(self, scenario=None, model: str = "twin", action: str = "twist",
                 render_mode: str | None = None, lookahead=(0.25, 0.5, 1.0),
                 off_path_limit: float = 0.5, weights: dict | None = None,
                 randomize: dict | None = None, rrd_dir: str = "episodes",
                 teacher: bool = False):
        if render_mode not in (None, "rgb_array", "rerun"):
            raise ValueError(
                f"`render_mode`: must be None, \"rgb_array\" or \"rerun\", got {render_mode!r}")
        self.render_mode = render_mode
        self._native = _native_env(
            scenario, 1, model=model, action=action, lookahead=lookahead,
            off_path_limit=off_path_limit, weights=weights, randomize=randomize,
            num_threads=1, seed=None, keep_trace=render_mode == "rerun", teacher=teacher)
        k = self._native.obs_len
        self.observation_space = _observation_space(k - 7)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float64)
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self._native.period))
        self._obs = np.zeros((1, k), dtype=np.float64)
        self._keys = self._native.keys()
        self._done = True
        self._steps = 0
        self._written = True
        self._rrd_dir = rrd_dir
        self._frame = None

    @property
    def native(self):
        """The native engine (one sub-environment)."""
        return self._native

    def _info(self) -> dict[str, Any]:
        n = self._native
        drawn = n.drawn()
        return {
            "episode_index": int(n.episodes()[0]),
            "randomized": {k: float(drawn[0, i]) for i, k in enumerate(self._keys)},
            "clipped": bool(n.clipped()[0]),
            "termination": TERMINATIONS[int(n.termination()[0])],
            "cross_track": float(n.cross_track()[0]),
            "progress": float(n.progress()[0]),
            "t": float(n.times()[0]),
        }

    def _write_episode(self):
        if self.render_mode == "rerun" and not self._written and self._steps > 0:
            os.makedirs(self._rrd_dir, exist_ok=True)
            ep = int(self._native.episodes()[0])
            self._native.record(0, os.path.join(self._rrd_dir, f"episode_{ep:04d}.rrd"))
        self._written = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode (``seed``: number the episodes from 0 under it)."""
        super().reset(seed=seed)
        self._write_episode()
        self._native.reset(self._obs, seed=seed)
        self._done = False
        self._steps = 0
        self._written = False
        return self._obs[0].copy(), self._info()

    def step(self, action):
        """Hold ``action`` for one control period; see the class docstring."""
        if self._done:
            raise RuntimeError("the episode has ended (or not begun): call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"the action has shape {a.shape}, not (2,)")
        self._native.step(a.reshape(1, 2), self._obs)
        n = self._native
        reward = float(n.rewards()[0])
        terminated = bool(n.terminated()[0])
        truncated = bool(n.truncated()[0])
        self._steps += 1
        self._done = terminated or truncated
        info = self._info()
        if self._done:
            self._write_episode()
        return self._obs[0].copy(), reward, terminated, truncated, info

    def law_action(self) -> np.ndarray:
        """The normalised action the scenario's own law commands now (needs ``teacher=True``)."""
        return self._native.law_actions()[0]

    def render(self):
        """``rgb_array``: an (H, W, 3) uint8 image of arena, path and robot; else None."""
        if self.render_mode != "rgb_array":
            return None
        if self._frame is None:
            self._frame = _Canvas(self._native)
        return self._frame.draw(self._native.poses()[0])

    def close(self):
        """Write an unfinished episode's recording (``render_mode="rerun"``)."""
        self._write_episode()
        super().close()


class _Canvas:
    """The static part of the picture (path, obstacles) and the world → pixel map."""

    SIZE = 400

    def __init__(self, native):
        path = np.asarray(native.path_points(2000))
        obstacles = [np.asarray(o) for o in native.obstacles()]
        length, width, nose = native.footprint()
        self.robot = (length, width, nose)
        pts = np.vstack([path] + obstacles)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        margin = 0.1 * float(max(hi - lo)) + length
        self.lo = lo - margin
        self.scale = (self.SIZE - 1) / float(max(hi - lo) + 2 * margin)
        img = np.full((self.SIZE, self.SIZE, 3), 255, dtype=np.uint8)
        for o in obstacles:
            img[self._polygon_mask(o)] = (150, 150, 150)
        px = self._px(path)
        for dx in (0, 1):
            for dy in (0, 1):
                x = np.clip(px[:, 0] + dx, 0, self.SIZE - 1)
                y = np.clip(px[:, 1] + dy, 0, self.SIZE - 1)
                img[y, x] = (40, 70, 200)
        self.background = img
        yy, xx = np.mgrid[0:self.SIZE, 0:self.SIZE]
        # World coordinates of each pixel centre (image rows grow downwards: y up).
        self.wx = self.lo[0] + xx / self.scale
        self.wy = self.lo[1] + (self.SIZE - 1 - yy) / self.scale

    def _px(self, p):
        x = np.round((p[:, 0] - self.lo[0]) * self.scale).astype(int)
        y = self.SIZE - 1 - np.round((p[:, 1] - self.lo[1]) * self.scale).astype(int)
        return np.stack([x, y], axis=1)

    def _polygon_mask(self, poly):
        yy, xx = np.mgrid[0:self.SIZE, 0:self.SIZE]
        wx = self.lo[0] + xx / self.scale
        wy = self.lo[1] + (self.SIZE - 1 - yy) / self.scale
        mask = np.ones_like(wx, dtype=bool)
        n = len(poly)
        # A convex counter-clockwise polygon: inside is left of every edge.
        for i in range(n):
            (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
            mask &= (bx - ax) * (wy - ay) - (by - ay) * (wx - ax) >= 0
        return mask

    def draw(self, pose):
        x, y, psi = pose
        length, width, nose = self.robot
        c, s = np.cos(psi), np.sin(psi)
        # Body frame of each pixel: forward u, left w, from the axle midpoint P.
        dx, dy = self.wx - x, self.wy - y
        u = c * dx + s * dy
        w = -s * dx + c * dy
        body = (u <= nose) & (u >= nose - length) & (np.abs(w) <= width / 2)
        img = self.background.copy()
        img[body] = (230, 120, 30)
        # The heading: a dark strip from P to the nose.
        img[(u >= 0) & (u <= nose) & (np.abs(w) <= max(width / 12, 1.5 / self.scale))] = (60, 30, 0)
        return img
