//! The studies layer: what is built from many runs. Validation of the
//! kinematic plant against the twin (`validate`), controller comparisons
//! (`compare`), parameter sweeps (`sweep`), replays of recorded runs
//! (`replay`), calibration of the asset from them (`calibrate`), how well
//! the twin predicts real robots (`fidelity`), the coordination θ-loop
//! against its delay margins (`coordination`), the benchmark suite (`bench`)
//! and the twin as a ROS 2 robot (`ros2_sim`). It imports
//! every layer below it and never the command line.

pub mod bench;
pub mod calibrate;
pub mod compare;
pub mod coordination;
pub mod fidelity;
pub mod fleet_heatmap;
pub mod fleet_plants;
pub mod fleet_sweep;
pub mod replay;
#[cfg(feature = "ros2")]
pub mod ros2_control;
pub mod ros2_shadow;
#[cfg(feature = "ros2")]
pub mod ros2_sim;
pub mod sweep;
pub mod validate;
