//! The simulation layer: the plants (kinematic unicycle and the rapier twin),
//! the controllers, the pose sensor, the scenario that composes their
//! configurations, the closed and open loops that run them, the trace a run
//! produces and the metrics computed from it. It imports the model and base
//! layers only.
//!
//! The closed loop's types and entry points are re-exported here
//! (`sim::run`, `sim::RunOptions`, `sim::Observer`, …).

pub mod closed_loop;
pub mod controller;
pub mod experiment;
pub mod metrics;
pub mod open_loop;
pub mod path_follow;
pub mod plant;
pub mod scenario;
pub mod sensor;
pub mod trace;

pub use closed_loop::{
    AnyPlant, CommandShaper, CommandSource, LoopState, Model, Observer, RunEnd, RunOptions,
    SimError, Tee, Trace, Update, control_error, control_input, run, run_continuous,
    run_controller, run_driven, run_sampled,
};
