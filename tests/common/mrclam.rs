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

/// The command in force at `ms`: a new one every 2 s from `speeds` [m/s]
/// and a fixed turn-rate table within MRCLAM's range [rad/s]; `seed` picks
/// where in the tables a robot starts.
pub fn command_at(ms: i64, seed: i64, speeds: [f64; 5]) -> [f64; 2] {
    let k = ms / 2000 + seed * 7;
    let w = [0.3, -0.45, 0.5, 0.0, -0.2, 0.1][(k % 6) as usize];
    [speeds[(k % 5) as usize], w]
}

/// Wrapped into (−π, π], as Vicon prints a heading.
pub fn wrapped(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}
