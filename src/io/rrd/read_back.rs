//! Read an `.rrd` file back and summarise it, for tests of real runs.

use super::sdk as rerun;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::{Context as _, bail};
use rerun::external::re_log_encoding::StreamFooter;
use rerun::{ChunkStore, ChunkStoreConfig, StoreKind};

use super::writer::SIM_TIME;

/// What a recording file holds, per entity (paths without the leading slash).
#[derive(Debug, Clone, Default)]
pub struct RecordingSummary {
    pub application_id: String,
    pub recording_id: String,
    /// The file ends with a valid RRD footer (CRC checked): it was closed properly.
    pub has_footer: bool,
    /// A blueprint store travels with the recording.
    pub has_blueprint: bool,
    /// Every entity with data, static or temporal.
    pub entity_paths: BTreeSet<String>,
    /// Entities with static data.
    pub static_entities: BTreeSet<String>,
    /// Temporal rows on the `sim_time` timeline, per entity.
    pub rows: BTreeMap<String, usize>,
    /// Scalar (first instance) at the latest `sim_time`, per scalar entity.
    pub last_scalar: BTreeMap<String, f64>,
    /// Latest `sim_time` \[ns\], per entity.
    pub last_sim_time_ns: BTreeMap<String, i64>,
    /// Timelines that occur in the recording.
    pub timelines: BTreeSet<String>,
}

impl RecordingSummary {
    /// Temporal rows of one entity (0 if absent).
    pub fn rows_of(&self, entity: &str) -> usize {
        self.rows.get(entity).copied().unwrap_or(0)
    }

    /// Latest `sim_time` over all entities \[ns\].
    pub fn last_sim_time(&self) -> Option<i64> {
        self.last_sim_time_ns.values().copied().max()
    }

    pub fn has_entity(&self, entity: &str) -> bool {
        self.entity_paths.contains(entity)
    }
}

/// Does `bytes` end with a stream footer whose RRD footer payload passes its CRC?
pub fn has_valid_footer(bytes: &[u8]) -> bool {
    let n = StreamFooter::ENCODED_SIZE_BYTES;
    if bytes.len() < n {
        return false;
    }
    let f = &bytes[bytes.len() - n..];
    let u64_at = |i: usize| u64::from_le_bytes(f[i..i + 8].try_into().expect("8 bytes"));
    let (start, len) = (u64_at(0), u64_at(8));
    let crc = u32::from_le_bytes(f[16..20].try_into().expect("4 bytes"));
    let num = u32::from_le_bytes(f[28..32].try_into().expect("4 bytes"));
    if &f[20..24] != b"RRF2" || f[24..28] != StreamFooter::RRD_IDENTIFIER || num != 1 {
        return false;
    }
    let (Ok(start), Ok(len)) = (usize::try_from(start), usize::try_from(len)) else {
        return false;
    };
    match start.checked_add(len) {
        Some(end) if end <= bytes.len() - n => StreamFooter::compute_crc(&bytes[start..end]) == crc,
        _ => false,
    }
}

/// Decode a recording file completely and summarise its (single) recording store.
pub fn read_back(path: &Path) -> anyhow::Result<RecordingSummary> {
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read recording {}", path.display()))?;
    let stores = ChunkStore::from_rrd_reader(&ChunkStoreConfig::ALL_DISABLED, &mut &bytes[..])
        .with_context(|| format!("cannot decode recording {}", path.display()))?;

    let mut summary = RecordingSummary {
        has_footer: has_valid_footer(&bytes),
        has_blueprint: stores.keys().any(|id| id.kind() == StoreKind::Blueprint),
        ..Default::default()
    };
    let mut recordings = stores
        .iter()
        .filter(|(id, _)| id.kind() == StoreKind::Recording);
    let Some((id, store)) = recordings.next() else {
        bail!("{} holds no recording", path.display());
    };
    if recordings.next().is_some() {
        bail!("{} holds more than one recording", path.display());
    }
    summary.application_id = id.application_id().to_string();
    summary.recording_id = id.recording_id().to_string();

    let scalar = rerun::Scalars::descriptor_scalars().component;
    let sim_time = rerun::TimelineName::from(SIM_TIME);
    // Latest time seen per scalar entity, with its value.
    let mut latest: BTreeMap<String, (i64, f64)> = BTreeMap::new();
    for chunk in store.iter_physical_chunks() {
        let entity = chunk.entity_path().to_string();
        let entity = entity.trim_start_matches('/').to_owned();
        if entity.starts_with("__") {
            continue; // recording properties
        }
        summary.entity_paths.insert(entity.clone());
        if chunk.is_static() {
            summary.static_entities.insert(entity);
            continue;
        }
        for name in chunk.timelines().keys() {
            summary.timelines.insert(name.to_string());
        }
        let Some(times) = chunk.timelines().get(&sim_time) else {
            continue;
        };
        *summary.rows.entry(entity.clone()).or_default() += chunk.num_rows();
        let times = times.times_raw();
        if let Some(&t) = times.iter().max() {
            let e = summary.last_sim_time_ns.entry(entity.clone()).or_insert(t);
            *e = (*e).max(t);
        }
        if chunk.components().contains_component(scalar) {
            for (t, values) in times
                .iter()
                .zip(chunk.iter_component::<rerun::components::Scalar>(scalar))
            {
                if let Some(v) = values.as_slice().first() {
                    let slot = latest.entry(entity.clone()).or_insert((*t, v.0.0));
                    if *t >= slot.0 {
                        *slot = (*t, v.0.0);
                    }
                }
            }
        }
    }
    summary.last_scalar = latest.into_iter().map(|(k, (_, v))| (k, v)).collect();
    Ok(summary)
}

/// Every (sim_time \[ns\], scalar) row of the scalar entity `entity` (path
/// without the leading slash) in a recording file, in time order.
pub fn read_scalars(path: &Path, entity: &str) -> anyhow::Result<Vec<(i64, f64)>> {
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read recording {}", path.display()))?;
    let stores = ChunkStore::from_rrd_reader(&ChunkStoreConfig::ALL_DISABLED, &mut &bytes[..])
        .with_context(|| format!("cannot decode recording {}", path.display()))?;
    let scalar = rerun::Scalars::descriptor_scalars().component;
    let sim_time = rerun::TimelineName::from(SIM_TIME);
    let mut rows = Vec::new();
    for (_, store) in stores
        .iter()
        .filter(|(id, _)| id.kind() == StoreKind::Recording)
    {
        for chunk in store.iter_physical_chunks() {
            let name = chunk.entity_path().to_string();
            if name.trim_start_matches('/') != entity || chunk.is_static() {
                continue;
            }
            let Some(times) = chunk.timelines().get(&sim_time) else {
                continue;
            };
            for (t, values) in times
                .times_raw()
                .iter()
                .zip(chunk.iter_component::<rerun::components::Scalar>(scalar))
            {
                if let Some(v) = values.as_slice().first() {
                    rows.push((*t, v.0.0));
                }
            }
        }
    }
    rows.sort_by_key(|r| r.0);
    Ok(rows)
}
