//! `--csv`: one row per controller update (per integration step in continuous mode).

use std::io::Write;
use std::path::Path;

use crate::sim::trace::Sample;

pub const HEADER: &str = "t,x,y,psi,theta,omega_s,v,omega,x_e,y_e,psi_e,zeta,W";

/// Write the rows to `path` (written under a temporary name, renamed when complete).
pub fn write(path: &Path, samples: &[Sample]) -> anyhow::Result<()> {
    let mut w = crate::io::atomic_file::AtomicFile::create(path)?;
    writeln!(w, "{HEADER}")?;
    for s in samples {
        let c = &s.control;
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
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
            c.w
        )?;
    }
    w.commit()
}
