//! The studies layer: what is built from many runs. Validation of the
//! kinematic plant against the twin (`validate`), controller comparisons
//! (`compare`), parameter sweeps (`sweep`), replays of recorded runs
//! (`replay`), calibration of the asset from them (`calibrate`) and the
//! benchmark suite (`bench`), and the coordination θ-loop against its
//! delay margins (`coordination`). It imports
//! every layer below it and never the command line.

pub mod bench;
pub mod calibrate;
pub mod compare;
pub mod coordination;
pub mod replay;
pub mod sweep;
pub mod validate;
