//! `sweep merge DIR`: the shards of a sweep into one `results.parquet`.
//!
//! Every shard must come from the same sweep (the same spec hash: the same
//! sweep file, scenarios and robot), have been written by this version of
//! garcia-twin and have the same columns; every run
//! index must be present exactly once. Shards are merged as sorted streams
//! (each file is in index order), one record batch per shard in memory.

use std::cmp::Reverse;
use std::collections::{BTreeSet, BinaryHeap};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use super::manifest::utc_now;
use super::results::{Record, ResultsReader, ResultsWriter, meta, run_of};
use super::run::Status;
use super::shard::Shard;

/// What a merge wrote.
#[derive(Debug, Clone)]
pub struct MergeReport {
    pub output: PathBuf,
    pub rows: u64,
    pub shards: Vec<PathBuf>,
}

/// The shard files (complete and partial) in `dir`, sorted.
fn shard_files(dir: &Path) -> anyhow::Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    let mut complete = Vec::new();
    let mut partial = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))? {
        let p = e?.path();
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if let Some(stem) = name.strip_suffix(".partial.parquet") {
            if Shard::from_stem(stem).is_some() {
                partial.push(p);
            }
        } else if let Some(stem) = name.strip_suffix(".parquet")
            && Shard::from_stem(stem).is_some()
        {
            complete.push(p);
        }
    }
    complete.sort();
    partial.sort();
    Ok((complete, partial))
}

fn name(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Merge the shards in `dir` into `dir/results.parquet` and `dir/manifest.json`.
pub fn merge(dir: &Path) -> anyhow::Result<MergeReport> {
    let (files, partial) = shard_files(dir)?;
    if files.is_empty() {
        bail!(
            "no shard results (shard-IIII-of-NNNN.parquet) in {}{}",
            dir.display(),
            if partial.is_empty() {
                String::new()
            } else {
                format!(
                    "; only interrupted ones: {}",
                    partial
                        .iter()
                        .map(|p| name(p))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }
        );
    }
    let mut readers = files
        .iter()
        .map(|f| ResultsReader::open(f))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let first = &readers[0];
    let hash = first.meta(meta::SPEC_HASH)?.to_string();
    let total: u64 = first
        .meta(meta::TOTAL_RUNS)?
        .parse()
        .with_context(|| format!("{}: bad {}", first.path.display(), meta::TOTAL_RUNS))?;
    let sweep_file = first
        .meta
        .get(meta::SWEEP_FILE)
        .cloned()
        .unwrap_or_else(|| "SWEEP.toml".into());
    let schema = first.schema.clone();
    let ours = env!("CARGO_PKG_VERSION");
    let mut counts = BTreeSet::new();
    for r in &readers {
        let h = r.meta(meta::SPEC_HASH)?;
        if h != hash {
            bail!(
                "spec mismatch: {} is from sweep {hash} but {} is from sweep {h}; \
                 shards of different sweeps (or of an edited sweep, scenario or robot) cannot be merged",
                name(&readers[0].path),
                name(&r.path)
            );
        }
        // The merged file is stamped with this build's version: rows computed
        // by another version (other physics, other metrics) would be
        // mislabelled, or mixed with rows of this one.
        let theirs = r.meta(meta::VERSION)?;
        if theirs != ours {
            bail!(
                "version mismatch: {} was written by garcia-twin {theirs}, and this is garcia-twin {ours}; \
                 merge with the build that wrote the shards, or rerun them with this one",
                name(&r.path)
            );
        }
        if r.schema != schema {
            bail!(
                "{} and {} have different columns (written by different builds of garcia-twin?)",
                name(&readers[0].path),
                name(&r.path)
            );
        }
        if let Some(s) = Shard::from_stem(name(&r.path).trim_end_matches(".parquet")) {
            counts.insert(s.count);
        }
    }

    let output = dir.join("results.parquet");
    let kv = [
        (meta::SPEC_HASH, hash.clone()),
        (meta::TOTAL_RUNS, total.to_string()),
        (meta::SHARD, Shard::default().to_string()),
        (meta::SWEEP_FILE, sweep_file.clone()),
        (
            meta::SWEEP_NAME,
            first
                .meta
                .get(meta::SWEEP_NAME)
                .cloned()
                .unwrap_or_default(),
        ),
        (meta::VERSION, env!("CARGO_PKG_VERSION").to_string()),
    ];
    let mut writer = ResultsWriter::create(&output, schema.clone(), &kv, total)?;
    // A k-way merge on the run index.
    let mut heads: Vec<Option<Record>> = Vec::with_capacity(readers.len());
    let mut heap = BinaryHeap::new();
    for (i, r) in readers.iter_mut().enumerate() {
        let head = r.next().transpose()?;
        if let Some(rec) = &head {
            heap.push(Reverse((run_of(rec), i)));
        }
        heads.push(head);
    }
    let status_col = schema.index("status").context("no `status` column")?;
    let mut statuses = [0u64; 3];
    let mut next = 0u64;
    let mut last: Option<(u64, usize)> = None;
    let mut missing = 0u64;
    let mut missing_runs: Vec<u64> = Vec::new();
    let mut note_missing = |from: u64, to: u64, missing: &mut u64| {
        *missing += to - from;
        for r in from..to.min(from + 16) {
            if missing_runs.len() < 16 {
                missing_runs.push(r);
            }
        }
    };
    let mut missing_shards: BTreeSet<u64> = BTreeSet::new();
    let single_count = (counts.len() == 1).then(|| *counts.iter().next().expect("one"));
    while let Some(Reverse((run, i))) = heap.pop() {
        let rec = heads[i].take().expect("a head for every heap entry");
        if let Some((prev, j)) = last
            && prev == run
        {
            bail!(
                "run {run} appears twice: in {} and in {}",
                name(&readers[j].path),
                name(&readers[i].path)
            );
        }
        if run >= total {
            bail!(
                "{}: run {run} is beyond the sweep's {total} runs",
                name(&readers[i].path)
            );
        }
        if run > next {
            if let Some(n) = single_count {
                for r in next..run.min(next + n as u64) {
                    missing_shards.insert(r % n as u64);
                }
            }
            note_missing(next, run, &mut missing);
        }
        next = run + 1;
        last = Some((run, i));
        let st = rec[status_col].as_str().and_then(Status::parse);
        statuses[st.map_or(2, |s| s as usize)] += 1;
        writer.push(rec)?;
        heads[i] = readers[i].next().transpose()?;
        if let Some(h) = &heads[i] {
            heap.push(Reverse((run_of(h), i)));
        }
    }
    if next < total {
        if let Some(n) = single_count {
            for r in next..total.min(next + n as u64) {
                missing_shards.insert(r % n as u64);
            }
        }
        note_missing(next, total, &mut missing);
    }
    if missing > 0 {
        drop(writer); // the temporary file goes with it
        let mut msg = format!(
            "{} of {total} runs are missing (runs {}{})",
            missing,
            missing_runs
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", "),
            if missing > missing_runs.len() as u64 {
                ", …"
            } else {
                ""
            }
        );
        match single_count {
            Some(n) => {
                let list: Vec<String> = missing_shards.iter().map(u64::to_string).collect();
                msg += &format!(
                    "\nmissing shards of {n}: {}\nresubmit only them with\n  sbatch --array={} deploy/slurm/sweep.sbatch {sweep_file} {} --shards {n}\nor run one here with\n  garcia-twin sweep {sweep_file} --out {} --shard {}/{n} --resume",
                    list.join(", "),
                    list.join(","),
                    dir.display(),
                    dir.display(),
                    list[0],
                );
            }
            None => {
                msg += &format!(
                    "\nthe shards were cut {} ways: {}",
                    counts.len(),
                    counts
                        .iter()
                        .map(u32::to_string)
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
        if !partial.is_empty() {
            msg += &format!(
                "\ninterrupted shards (finish them with --resume): {}",
                partial
                    .iter()
                    .map(|p| name(p))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        bail!("{msg}");
    }
    let rows = writer.finish(&[(meta::COMPLETE, "true".into())])?;
    write_manifest(dir, &files, rows, statuses)?;
    Ok(MergeReport {
        output,
        rows,
        shards: files,
    })
}

/// `manifest.json` of the merged results: a shard's manifest with the whole sweep's figures.
fn write_manifest(
    dir: &Path,
    shards: &[PathBuf],
    rows: u64,
    totals: [u64; 3],
) -> anyhow::Result<()> {
    use serde_json::{Value, json};
    let mut m: Value = shards
        .iter()
        .find_map(|s| {
            let f = s.with_extension("").with_extension("manifest.json");
            std::fs::read_to_string(f)
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
        })
        .unwrap_or_else(|| json!({}));
    let o = m.as_object_mut().context("a manifest is an object")?;
    o.insert("shard".into(), json!(Shard::default()));
    o.insert("shard_runs".into(), json!(rows));
    o.insert("rows".into(), json!(rows));
    o.insert("status".into(), json!("complete"));
    o.insert("results".into(), json!("results.parquet"));
    o.insert("ok".into(), json!(totals[0]));
    o.insert("not_settled".into(), json!(totals[1]));
    o.insert("errors".into(), json!(totals[2]));
    o.insert(
        "merged_from".into(),
        json!(shards.iter().map(|s| name(s)).collect::<Vec<_>>()),
    );
    o.insert("merged".into(), json!(utc_now()));
    crate::io::atomic_file::write(
        &dir.join("manifest.json"),
        serde_json::to_string_pretty(&m)?,
    )
}
