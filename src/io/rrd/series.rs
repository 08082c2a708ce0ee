//! The table of scalar series: entity path (below the plots prefix), display
//! name with unit, colour and how to read the value from a [`Sample`].
//!
//! One table drives the writer, the blueprint and the tests, so a series can
//! never be written without being styled or shown.

use crate::sim::trace::Sample;

/// One plotted signal.
pub(crate) struct Series {
    /// Path below the plots prefix, e.g. `errors/x_e`.
    pub path: &'static str,
    /// Legend name, with unit.
    pub name: &'static str,
    pub color: [u8; 3],
    pub value: fn(&Sample) -> f64,
}

/// A per-wheel signal, written only for samples that carry [`crate::sim::trace::WheelSignals`].
pub(crate) struct WheelSeries {
    /// Path below the plots prefix, e.g. `wheels/left/torque`.
    pub path: &'static str,
    pub name: &'static str,
    pub color: [u8; 3],
    pub value: fn(&crate::sim::trace::WheelSignals) -> f64,
}

// Tableau-10 palette.
const BLUE: [u8; 3] = [31, 119, 180];
const ORANGE: [u8; 3] = [255, 127, 14];
const GREEN: [u8; 3] = [44, 160, 44];
const RED: [u8; 3] = [214, 39, 40];
const PURPLE: [u8; 3] = [148, 103, 189];
const BROWN: [u8; 3] = [140, 86, 75];
const PINK: [u8; 3] = [227, 119, 194];
const OLIVE: [u8; 3] = [188, 189, 34];
const CYAN: [u8; 3] = [23, 190, 207];

/// The series that a run without a path-following controller still has
/// (`ros2 shadow`: the robot's commands and the twin's speed); the others are
/// the controller's (errors, speed assignment, v_d, W).
pub(crate) const PLANT_SERIES: [&str; 3] = ["control/v", "control/omega", "path_speed/speed"];

/// Signals of every run, grouped like the paper's figures.
pub(crate) const SERIES: &[Series] = &[
    // Fig. 4: path-following errors (eq. 17).
    Series {
        path: "errors/x_e",
        name: "x_e [m]",
        color: BLUE,
        value: |s| s.control.x_e,
    },
    Series {
        path: "errors/y_e",
        name: "y_e [m]",
        color: ORANGE,
        value: |s| s.control.y_e,
    },
    Series {
        path: "errors/psi_e",
        name: "ψ_e [rad]",
        color: GREEN,
        value: |s| s.control.psi_e,
    },
    // Fig. 5: speed assignment.
    Series {
        path: "speed_assignment/omega_s",
        name: "ω_s [1/s]",
        color: RED,
        value: |s| s.control.omega_s,
    },
    Series {
        path: "speed_assignment/theta",
        name: "θ [-]",
        color: PURPLE,
        value: |s| s.control.theta,
    },
    // Fig. 6: control inputs (eq. 26/27).
    Series {
        path: "control/v",
        name: "v [m/s]",
        color: BLUE,
        value: |s| s.control.v,
    },
    Series {
        path: "control/omega",
        name: "ω [rad/s]",
        color: ORANGE,
        value: |s| s.control.omega,
    },
    // Fig. 7: speed of P against the desired path speed.
    Series {
        path: "path_speed/speed",
        name: "|ṗ| [m/s]",
        color: GREEN,
        value: Sample::speed,
    },
    Series {
        path: "path_speed/v_d",
        name: "v_d [m/s]",
        color: BROWN,
        value: |s| s.control.v_d,
    },
    // Lyapunov function (eq. 23).
    Series {
        path: "lyapunov/W",
        name: "W [-]",
        color: PINK,
        value: |s| s.control.w,
    },
];

macro_rules! wheel {
    ($path:literal, $name:literal, $color:expr, $field:ident, $i:literal) => {
        WheelSeries {
            path: $path,
            name: $name,
            color: $color,
            value: |w| w.$field[$i],
        }
    };
}

/// Wheel and slip signals of the physics twin.
pub(crate) const WHEEL_SERIES: &[WheelSeries] = &[
    wheel!("wheels/left/command", "ω_cmd,L [rad/s]", CYAN, command, 0),
    wheel!("wheels/right/command", "ω_cmd,R [rad/s]", OLIVE, command, 1),
    wheel!("wheels/left/speed", "ω_L [rad/s]", BLUE, speed, 0),
    wheel!("wheels/right/speed", "ω_R [rad/s]", ORANGE, speed, 1),
    wheel!("wheels/left/torque", "τ_L [N m]", BLUE, torque, 0),
    wheel!("wheels/right/torque", "τ_R [N m]", ORANGE, torque, 1),
    wheel!("wheels/left/voltage", "u_L [V]", BLUE, voltage, 0),
    wheel!("wheels/right/voltage", "u_R [V]", ORANGE, voltage, 1),
    wheel!(
        "slip/left/longitudinal",
        "slip_long,L [m/s]",
        BLUE,
        slip_longitudinal,
        0
    ),
    wheel!(
        "slip/right/longitudinal",
        "slip_long,R [m/s]",
        ORANGE,
        slip_longitudinal,
        1
    ),
    wheel!(
        "slip/left/lateral",
        "slip_lat,L [m/s]",
        GREEN,
        slip_lateral,
        0
    ),
    wheel!(
        "slip/right/lateral",
        "slip_lat,R [m/s]",
        RED,
        slip_lateral,
        1
    ),
    wheel!("loads/left", "N_L [N]", BLUE, normal_load, 0),
    wheel!("loads/right", "N_R [N]", ORANGE, normal_load, 1),
    WheelSeries {
        path: "loads/caster",
        name: "N_caster [N]",
        color: PURPLE,
        value: |w| w.caster_load,
    },
];
