//! The model layer: what the robot, its world and its reference are, before
//! anything moves. The robot asset, the arena's walls, planar geometry, the
//! θ-parametrised reference path, the speed profile along it, the parameter
//! registry (one dotted key per tunable value), the robot firmware's command
//! conversion, the multi-rate clock, the communication graph and links of a
//! coordinated fleet, the
//! open-loop commands a scenario or a log sends, how a log is read, a calibration's
//! posterior to draw robots from, and the check of a parsed file's numbers against the registry.
//! It imports only the base modules (`crate::error`, `crate::text`).

pub mod arena;
pub mod clock;
pub mod commands;
pub mod coordination;
pub mod firmware;
pub mod geometry;
pub mod posterior;
pub mod reference_path;
pub mod registry;
pub mod robot;
pub mod run_log_spec;
pub mod speed_profile;
pub mod toml_check;
