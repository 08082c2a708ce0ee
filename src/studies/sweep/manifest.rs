//! `manifest.json` beside a results file: what ran, by which build, when, and
//! how it ended. Written when a sweep starts and again when it ends (both
//! atomically), so a job that is still running or was killed says so.

use serde::Serialize;

use super::plan::Plan;
use super::results::Schema;
use super::shard::Shard;

/// The manifest of one results file.
#[derive(Debug, Clone, Serialize)]
pub struct Manifest {
    /// The resolved sweep (defaults filled in).
    pub sweep: super::Spec,
    pub spec_hash: String,
    pub garcia_twin_version: String,
    pub total_runs: u64,
    pub variants: usize,
    pub shard: Shard,
    /// Runs that belong to this shard.
    pub shard_runs: u64,
    /// `running`, `complete` or `interrupted`.
    pub status: String,
    /// Rows in the results file, and how they ended.
    pub rows: u64,
    pub ok: u64,
    pub not_settled: u64,
    pub errors: u64,
    pub results: String,
    pub columns: Vec<String>,
    pub threads: usize,
    /// UTC, RFC 3339.
    pub started: String,
    pub ended: Option<String>,
    pub host: Option<String>,
    /// The scheduler's identifiers of this task, when run by one.
    pub scheduler: std::collections::BTreeMap<String, String>,
}

impl Manifest {
    pub fn new(plan: &Plan, shard: Shard, schema: &Schema, results: &str, threads: usize) -> Self {
        let scheduler = [
            "SLURM_JOB_ID",
            "SLURM_ARRAY_JOB_ID",
            "SLURM_ARRAY_TASK_ID",
            "SLURM_CLUSTER_NAME",
            "JOB_COMPLETION_INDEX",
            "HOSTNAME",
        ]
        .into_iter()
        .filter_map(|k| std::env::var(k).ok().map(|v| (k.to_string(), v)))
        .collect();
        Self {
            sweep: plan.spec.clone(),
            spec_hash: plan.hash(),
            garcia_twin_version: env!("CARGO_PKG_VERSION").into(),
            total_runs: plan.run_count(),
            variants: plan.variant_count(),
            shard,
            shard_runs: shard.len(plan.run_count()),
            status: "running".into(),
            rows: 0,
            ok: 0,
            not_settled: 0,
            errors: 0,
            results: results.into(),
            columns: schema.names().into_iter().map(String::from).collect(),
            threads,
            started: utc_now(),
            ended: None,
            host: std::fs::read_to_string("/etc/hostname")
                .ok()
                .map(|h| h.trim().to_string())
                .filter(|h| !h.is_empty()),
            scheduler,
        }
    }
}

/// Now, UTC, as RFC 3339 (`2025-01-31T12:00:00Z`).
pub fn utc_now() -> String {
    crate::io::date::rfc3339(crate::io::date::unix_now())
}
