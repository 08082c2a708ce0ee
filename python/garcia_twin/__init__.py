"""garcia_twin: the digital twin of the Acroname Garcia and its maneuvering controller, from Python.

The twin, its controllers and its metrics are the Rust library's (the same code as the
``garcia-twin`` command line); this package calls it.

- ``Scenario.load(path)``: a scenario file; ``get``/``set``/``keys``/``describe`` by the
  parameter registry's dotted keys (``physics.friction``, ``controller.gains.k1``, …).
- ``run(scenario, model="twin", controller=None, seed=None, record=None)``: one run,
  its ``summary`` (``garcia-twin run --json``), ``trace`` (the ``--csv`` columns as numpy
  arrays) and ``events``.
- ``Sim(scenario, model)``: the loop one control period per ``step((v, omega))``, with
  ``snapshot()``/``restore()``.
- ``Fleet.load(path)``: a fleet file (``[[robots]]``); ``run(fleet, model="kinematic")``
  gives its ``summary`` (``run --json`` on a fleet) and each robot's trace;
  ``Sim(fleet, model)`` (a ``FleetSim``) steps every robot's coordinated law.
- ``garcia_twin.multiagent``: the PettingZoo ``FleetParallelEnv``, one agent per robot.
- ``garcia_twin.gym``: the Gymnasium environments ``GarciaTwin/PathFollow-v0`` and
  ``VectorPathFollowEnv``.

Units are SI, angles in radians, frames ROS REP 103 (x forward, y left).
"""

from ._native import (
    Fleet,
    FleetRunResult,
    FleetSim,
    Path,
    RunResult,
    Scenario,
    SimulationError,
    Snapshot,
    Wheels,
    __version__,
    describe_key,
    inspect_recording,
    registry_keys,
    run,
)

from ._native import Sim as _Sim


class Sim(_Sim):
    __doc__ = _Sim.__doc__

    def __new__(cls, scenario, *args, **kwargs):
        # A fleet is stepped by FleetSim, every robot's law in lockstep.
        if isinstance(scenario, Fleet):
            return FleetSim(scenario, *args, **kwargs)
        return super().__new__(cls, scenario, *args, **kwargs)


__all__ = [
    "Fleet",
    "FleetRunResult",
    "FleetSim",
    "Path",
    "RunResult",
    "Scenario",
    "Sim",
    "SimulationError",
    "Snapshot",
    "Wheels",
    "__version__",
    "describe_key",
    "inspect_recording",
    "registry_keys",
    "run",
]


def _register_gym() -> None:
    """``GarciaTwin/PathFollow-v0`` for ``gymnasium.make`` and ``make_vec``, if gymnasium is here."""
    try:
        import gymnasium
    except ImportError:
        return
    if "GarciaTwin/PathFollow-v0" not in gymnasium.registry:
        gymnasium.register(
            id="GarciaTwin/PathFollow-v0",
            entry_point="garcia_twin.gym:PathFollowEnv",
            vector_entry_point="garcia_twin.gym:VectorPathFollowEnv",
        )


_register_gym()
