//! The model layer: what the robot, its world and its reference are, before
//! anything moves. The robot asset, the arena's walls, planar geometry, the
//! θ-parametrised reference path, the speed profile along it, the parameter
//! registry (one dotted key per tunable value) and the multi-rate clock.
//! It imports only the base modules (`crate::error`).

pub mod arena;
pub mod clock;
pub mod geometry;
pub mod reference_path;
pub mod registry;
pub mod robot;
pub mod speed_profile;
