//! The simulation layer: the plants (kinematic unicycle and the rapier twin),
//! the controllers, the pose sensor, the plant driven live (`live`), the scenario that composes their
//! configurations, the closed and open loops that run them, the trace a run
//! produces and the metrics computed from it. It imports the model and base
//! layers only.
//!
//! [`run`] runs a scenario on a plant, open or closed loop as the scenario
//! says. The closed loop's types and entry points, and the trace's observers,
//! are re-exported here (`sim::RunOptions`, `sim::Observer`, …) for the
//! layers above and for users of the library; the modules inside `sim`
//! import them from `sim::closed_loop` and `sim::trace`, where they are
//! defined, so that the module graph has no cycle through this file.

pub mod closed_loop;
pub mod controller;
pub mod coordination;
pub mod document;
pub mod experiment;
pub mod fleet;
pub mod fleet_task;
pub mod gym_task;
pub mod live;
pub mod live_control;
pub mod metrics;
pub mod open_loop;
pub mod plant;
pub mod scenario;
pub mod sensor;
pub mod shadow;
pub mod trace;

pub use closed_loop::{
    AnyPlant, CommandShaper, CommandSource, LoopState, PlantKind, RunEnd, RunOptions, SimError,
    Update, control_error, control_input, run_continuous, run_controller, run_driven, run_sampled,
};
pub use trace::{Observer, Tee, Trace};

use scenario::{ControlRate, Scenario};

// The entry point sits above both loops: a scenario with `[commands]` runs
// open loop (`open_loop` drives `closed_loop::run_driven` with its schedule),
// any other closes the loop, so neither loop module imports the other's caller.
/// Run `scenario` on the plant `kind` names, feeding `obs`.
pub fn run(
    scenario: &Scenario,
    kind: PlantKind,
    opts: RunOptions<'_>,
    obs: &mut dyn Observer,
) -> Result<RunEnd, SimError> {
    if let Some(schedule) = &scenario.commands {
        let mut plant = AnyPlant::new(scenario, kind)?;
        let name = plant.name();
        return open_loop::run_scenario(scenario, schedule, plant.as_plant_mut(), name, opts, obs);
    }
    let hz = match (kind, scenario.control_rate) {
        (PlantKind::Kinematic, ControlRate::Continuous) => {
            return run_continuous(scenario, scenario.clock(), opts, obs);
        }
        (PlantKind::Twin, ControlRate::Continuous) => {
            return Err(SimError::Setup(
                "continuous control runs only on the kinematic plant; give the twin a rate in Hz"
                    .into(),
            ));
        }
        (_, ControlRate::Hz(hz)) => hz,
    };
    let mut plant = AnyPlant::new(scenario, kind)?;
    let name = plant.name();
    run_sampled(scenario, plant.as_plant_mut(), name, hz, opts, obs)
}
