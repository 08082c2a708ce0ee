//! MRCLAM's file format, for tests that write synthetic robots in it
//! (tests/mrclam.rs, tests/fidelity.rs): never the dataset itself.

use std::f64::consts::PI;

/// A first stamp of dataset 6 [ms since the Unix epoch].
pub const EPOCH_MS: i64 = 1_248_444_175_103;

/// The head of the dataset's files.
pub const HEAD: &str = "# UTIAS Multi-Robot Cooperative Localization and Mapping Dataset\n\
# produced by Keith Leung (keith.leung@robotics.utias.utoronto.ca) 2009\n";

/// A stamp `ms` milliseconds after [`EPOCH_MS`], as the dataset prints it.
pub fn stamp(ms: i64) -> String {
    let t = EPOCH_MS + ms;
    format!("{}.{:03}", t / 1000, t % 1000)
}

/// Wrapped into (−π, π], as Vicon prints a heading.
pub fn wrapped(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}
