"""A PettingZoo ``ParallelEnv`` of a fleet: one agent per robot, path following in lockstep.

``FleetParallelEnv(fleet, model="twin", action="twist", residual=False, ...)`` runs a fleet
scenario (a file with ``[[robots]]``, or a ``garcia_twin.Fleet``) as ``garcia_twin.run``
does, every robot's sampled loop stepped in Rust with the GIL released, and the fleet's
coordination (the links, the θ synchronisation term) as in a fleet run. The task is the
library's ``garcia_twin::sim::fleet_task``: each agent's task is the one-robot
Gymnasium environment's (``garcia_twin.gym``) on its own robot and path.

Spaces, per agent (the robot's name)
------------------------------------
Action: ``Box(-1, 1, (2,), float64)``, scaled as in ``garcia_twin.gym``: ``action="twist"``
(v, ω) = (a₀ v_max, a₁ ω_max), ``action="wheels"`` (ω_l, ω_r) = (a₀ w_max, a₁ w_max).

- ``residual=False`` (default, as the one-robot environment): the action *is* the command;
  the robot's law only keeps its path parameter θ_i, which its neighbours hear.
- ``residual=True``: the scaled action is *added* to the command of the robot's
  coordinated maneuvering law; zero actions are the fleet run, row for row.

Observation: ``Box(float64)`` of length 8 + len(lookahead): the one-robot environment's
(x_e, y_e, ψ_e, κ at the look-aheads, v, ω, ω_l, ω_r), then δ_i = η_i − mean_j η_j, the
robot's normalised path parameter (η = θ/ℓ: metres on open paths, laps on closed ones)
less the fleet's mean.

Reward and termination are the one-robot environment's, per robot. A terminated agent is
removed from ``agents`` after the step that reports it (PettingZoo's rule); its robot
then gets the zero action (it stops; with ``residual=True`` its law drives on). At the
fleet's duration every remaining agent is truncated.

``reset(seed=s)`` starts again with every sensor seeded by ``s`` (without a seed: as
before; at first each robot's own ``seed``); the compiled fleet is kept, never re-read.
"""

from __future__ import annotations

import functools
import os

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _native
from .gym import TERMINATIONS

__all__ = ["FleetParallelEnv"]


def _fleet(scenario) -> _native.Fleet:
    if isinstance(scenario, _native.Fleet):
        return scenario
    return _native.Fleet.load(os.fspath(scenario))


class FleetParallelEnv(ParallelEnv):
    """The fleet path-following task as a PettingZoo ``ParallelEnv`` (see the module)."""

    metadata = {"name": "garcia_twin_fleet_v0", "render_modes": []}

    def __init__(self, fleet, model: str = "twin", action: str = "twist",
                 residual: bool = False, lookahead=None, off_path_limit: float = 0.5,
                 weights=None, seed=None, keep_trace: bool = False):
        self.fleet = _fleet(fleet)
        self._env = _native.FleetPathFollow(
            self.fleet, model=model, action=action, residual=residual, lookahead=lookahead,
            off_path_limit=off_path_limit, weights=weights, seed=seed, keep_trace=keep_trace)
        self.possible_agents = list(self._env.robots)
        self.agents = []
        n, m = len(self.possible_agents), self._env.obs_len
        self._obs = np.zeros((n, m), dtype=np.float64)
        self._rewards = np.zeros(n, dtype=np.float64)
        self._terminated = np.zeros(n, dtype=np.int8)
        self._active = np.zeros(n, dtype=bool)
        # Finite bounds no run reaches, as garcia_twin.gym's; δ_i within 10⁴.
        high = np.array([1e4, 1e4, np.pi] + [1e4] * (m - 8) + [100.0, 1e3, 1e4, 1e4, 1e4])
        self._obs_space = spaces.Box(-high, high, dtype=np.float64)
        self._act_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float64)
        self.render_mode = None

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        """Every agent's: ``Box(float64)`` of the module's observation."""
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        """Every agent's: ``Box(-1, 1, (2,), float64)``."""
        return self._act_space

    def _observations(self, agents):
        index = {a: i for i, a in enumerate(self.possible_agents)}
        return {a: self._obs[index[a]].copy() for a in agents}

    def reset(self, seed=None, options=None):
        """Every robot at t = 0; returns (observations, infos)."""
        self._env.reset(self._obs, seed=seed)
        self.agents = list(self.possible_agents)
        self._active[:] = True
        return self._observations(self.agents), {a: {"t": 0.0} for a in self.agents}

    def step(self, actions):
        """One control period with each live agent's action; returns the five dicts."""
        if not self.agents:
            raise RuntimeError("every agent is done; call reset()")
        acts = np.zeros((len(self.possible_agents), 2), dtype=np.float64)
        for i, a in enumerate(self.possible_agents):
            if self._active[i]:
                if a not in actions:
                    raise KeyError(f"no action for the live agent {a!r}")
                acts[i] = np.asarray(actions[a], dtype=np.float64).reshape(2)
        truncated = self._env.step(acts, self._active, self._obs, self._rewards,
                                   self._terminated)
        live = list(self.agents)
        t = self._env.time
        idx = {a: i for i, a in enumerate(self.possible_agents)}
        rewards = {a: float(self._rewards[idx[a]]) for a in live}
        terms = {a: bool(self._terminated[idx[a]] != 0) for a in live}
        truncs = {a: bool(truncated) and not terms[a] for a in live}
        infos = {a: {"t": t, "termination": TERMINATIONS[self._terminated[idx[a]]]} for a in live}
        obs = self._observations(live)
        for a in live:
            if terms[a] or truncs[a]:
                self._active[idx[a]] = False
        self.agents = [a for a in live if self._active[idx[a]]]
        return obs, rewards, terms, truncs, infos

    def traces(self):
        """Every robot's rows since the reset (needs ``keep_trace=True``)."""
        return self._env.traces

    def close(self):
        """Nothing to release."""
