//! One experiment from start to summary: simulate a scenario on a plant,
//! time it and summarise it. The command line, validation and sweeps share it.

use std::time::Instant;

use crate::sim::controller::Controller;
use crate::sim::metrics::{self, Summary};
use crate::sim::scenario::Scenario;
use crate::sim::{self, PlantKind, RunOptions, SimError, Trace};

/// The result of one `run`, before it is printed.
pub struct RunReport {
    pub summary: Summary,
    pub real_time_factor: f64,
    pub trace: Trace,
}

impl RunReport {
    /// A report of `simulated` seconds run in `wall` seconds: the real-time
    /// factor is their ratio (infinite for a run too fast to time).
    pub fn new(summary: Summary, simulated: f64, wall: f64, trace: Trace) -> Self {
        RunReport {
            summary,
            real_time_factor: if wall > 0.0 {
                simulated / wall
            } else {
                f64::INFINITY
            },
            trace,
        }
    }
}

/// Run a loaded scenario and summarise it.
pub fn execute(
    sc: &Scenario,
    plant: PlantKind,
    opts: RunOptions<'_>,
    settle_tol: f64,
    extra: Option<&mut dyn sim::Observer>,
) -> (RunReport, Result<(), SimError>) {
    execute_by(sc, plant, settle_tol, extra, &mut |obs| {
        sim::run(sc, plant, opts, obs)
    })
}

/// Run a loaded scenario closed by `controller` instead of its own law
/// ([`sim::run_controller`]) and summarise it.
pub fn execute_controller(
    sc: &Scenario,
    plant: PlantKind,
    controller: &mut dyn Controller,
    opts: RunOptions<'_>,
    settle_tol: f64,
    extra: Option<&mut dyn sim::Observer>,
) -> (RunReport, Result<(), SimError>) {
    execute_by(sc, plant, settle_tol, extra, &mut |obs| {
        sim::run_controller(sc, plant, controller, opts, obs)
    })
}

/// The summary `run --json` prints: the run's metrics with the scenario's
/// name, the real-time factor and the recording's file.
pub fn summary_json(
    sc: &Scenario,
    r: &RunReport,
    recording: Option<&std::path::Path>,
) -> serde_json::Value {
    let mut v = serde_json::to_value(&r.summary).expect("a summary is plain numbers and text");
    let o = v.as_object_mut().expect("a struct serialises to an object");
    o.insert("scenario".into(), sc.name.clone().into());
    o.insert(
        "real_time_factor".into(),
        serde_json::json!(r.real_time_factor),
    );
    o.insert(
        "recording".into(),
        recording.map_or(serde_json::Value::Null, |p| p.display().to_string().into()),
    );
    v
}

fn execute_by(
    sc: &Scenario,
    plant: PlantKind,
    settle_tol: f64,
    extra: Option<&mut dyn sim::Observer>,
    run: &mut dyn FnMut(&mut dyn sim::Observer) -> Result<sim::RunEnd, SimError>,
) -> (RunReport, Result<(), SimError>) {
    let mut trace = Trace::default();
    let t0 = Instant::now();
    let res = match extra {
        Some(o) => run(&mut sim::Tee(&mut trace, o)),
        None => run(&mut trace),
    };
    let wall = t0.elapsed().as_secs_f64();
    let (dynamic, res) = match res {
        Ok(end) => (end.dynamic, Ok(())),
        Err(e) => (None, Err(e)),
    };
    let summary = metrics::summarize(
        plant.name(),
        sc.path.as_ref(),
        &sc.speed,
        &trace.samples,
        settle_tol,
        dynamic,
    );
    let simulated = trace.samples.last().map_or(0.0, |s| s.t());
    let report = RunReport::new(summary, simulated, wall, trace);
    (report, res)
}
