//! One experiment from start to summary: simulate a scenario on a plant,
//! time it and summarise it. The command line, validation and sweeps share it.

use std::time::Instant;

use crate::sim::metrics::{self, Summary};
use crate::sim::scenario::Scenario;
use crate::sim::{self, Model, RunOptions, SimError, Trace};

/// The result of one `run`, before it is printed.
pub struct RunReport {
    pub summary: Summary,
    pub real_time_factor: f64,
    pub trace: Trace,
}

/// Run a loaded scenario and summarise it.
pub fn execute(
    sc: &Scenario,
    model: Model,
    opts: RunOptions<'_>,
    settle_tol: f64,
    extra: Option<&mut dyn sim::Observer>,
) -> (RunReport, Result<(), SimError>) {
    let mut trace = Trace::default();
    let t0 = Instant::now();
    let res = match extra {
        Some(o) => sim::run(sc, model, opts, &mut sim::Tee(&mut trace, o)),
        None => sim::run(sc, model, opts, &mut trace),
    };
    let wall = t0.elapsed().as_secs_f64();
    let (dynamic, res) = match res {
        Ok(end) => (end.dynamic, Ok(())),
        Err(e) => (None, Err(e)),
    };
    let summary = metrics::summarize(
        model.name(),
        sc.path.as_ref(),
        &sc.speed,
        &trace.samples,
        settle_tol,
        dynamic,
    );
    let simulated = trace.samples.last().map_or(0.0, |s| s.t());
    let report = RunReport {
        summary,
        real_time_factor: if wall > 0.0 {
            simulated / wall
        } else {
            f64::INFINITY
        },
        trace,
    };
    (report, res)
}
