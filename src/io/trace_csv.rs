//! The trace as CSV (`run`'s trace file): one row per controller update (per integration step in continuous mode).

use std::io::Write;
use std::path::Path;

use crate::sim::trace::Sample;

/// The columns, in order: time \[s\], the true pose (x, y \[m\], ψ \[rad\]), the
/// controller's θ and ω_s, its command v [m/s] and ω [rad/s], the errors of
/// eq. 17, ζ (eq. 20) and the Lyapunov function W (eq. 23).
pub const COLUMNS: [&str; 13] = [
    "t", "x", "y", "psi", "theta", "omega_s", "v", "omega", "x_e", "y_e", "psi_e", "zeta", "W",
];

/// The header line: [`COLUMNS`] joined by commas.
pub const HEADER: &str = "t,x,y,psi,theta,omega_s,v,omega,x_e,y_e,psi_e,zeta,W";

/// One row's values, in the order of [`COLUMNS`].
pub fn row(s: &Sample) -> [f64; 13] {
    let c = &s.control;
    [
        s.t(),
        s.pose.x,
        s.pose.y,
        s.pose.psi,
        c.theta,
        c.omega_s,
        c.v,
        c.omega,
        c.x_e,
        c.y_e,
        c.psi_e,
        c.zeta,
        c.w,
    ]
}

/// Write the rows to `path` (written under a temporary name, renamed when complete).
pub fn write(path: &Path, samples: &[Sample]) -> anyhow::Result<()> {
    let mut w = crate::io::atomic_file::AtomicFile::create(path)?;
    writeln!(w, "{HEADER}")?;
    for s in samples {
        let r = row(s);
        let line: Vec<String> = r.iter().map(|x| x.to_string()).collect();
        writeln!(w, "{}", line.join(","))?;
    }
    w.commit()
}

/// The header of a fleet's trace: `robot`, [`COLUMNS`], then `eta`
/// (η = θ / ℓ, the normalised path parameter the robots exchange).
pub const FLEET_HEADER: &str = "robot,t,x,y,psi,theta,omega_s,v,omega,x_e,y_e,psi_e,zeta,W,eta";

/// One robot of a fleet's trace: its name, ℓ (θ / ℓ = η) and its rows.
#[derive(Debug, Clone, Copy)]
pub struct FleetRows<'a> {
    /// The robot's name (quoted in the file if it holds a comma or a quote).
    pub name: &'a str,
    /// ℓ: the period of a closed path, 1 on an open one.
    pub theta_scale: f64,
    /// Its samples.
    pub samples: &'a [Sample],
}

/// Write a fleet's trace to one file: [`FLEET_HEADER`], then every robot's
/// rows in turn (fleet order, then time), atomically.
pub fn write_fleet(path: &Path, robots: &[FleetRows<'_>]) -> anyhow::Result<()> {
    let mut w = crate::io::atomic_file::AtomicFile::create(path)?;
    writeln!(w, "{FLEET_HEADER}")?;
    for r in robots {
        let name = if r.name.contains([',', '"', '\n', '\r']) {
            format!("\"{}\"", r.name.replace('"', "\"\""))
        } else {
            r.name.to_owned()
        };
        for s in r.samples {
            let mut line = name.clone();
            for x in row(s)
                .iter()
                .chain(std::iter::once(&(s.control.theta / r.theta_scale)))
            {
                line.push(',');
                line.push_str(&x.to_string());
            }
            writeln!(w, "{line}")?;
        }
    }
    w.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_is_the_columns() {
        assert_eq!(HEADER, COLUMNS.join(","));
        assert_eq!(FLEET_HEADER, format!("robot,{HEADER},eta"));
    }
}
