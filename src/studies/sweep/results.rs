//! Sweep results in Parquet: one row per run, streamed in row groups.
//!
//! Columns: `run`, one typed column per axis (named by its key), `model`,
//! `seed`, `status`, `error`, every numeric key of `run --json` (the twin's
//! included) and `wall_s`. The metric columns are derived from the serialised
//! [`Summary`], not listed here: a key added to the summary becomes a column.
//! Files are written under a temporary name ([`crate::io::atomic_file`]) and
//! renamed once their footer is written; the footer's key-value metadata
//! (`garcia_twin.*`) says which sweep, which shard and whether it is complete,
//! so every file describes itself.

use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, bail};
use arrow_array::builder::{
    BooleanBuilder, Float64Builder, Int64Builder, StringBuilder, UInt64Builder,
};
use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray, UInt64Array,
};
use arrow_schema::{DataType, Field};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::{ParquetRecordBatchReader, ParquetRecordBatchReaderBuilder};
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use serde_json::Value;

use super::plan::Plan;
use super::run::Row;
use crate::io::atomic_file::AtomicFile;
use crate::sim::metrics::Summary;
use crate::sim::plant::DynamicSummary;

/// Rows per row group of a file of `rows` rows. The group being built costs
/// about b = 1 kB a row until it is written (builders, the batch, its
/// encoding), and the writer keeps m ≈ 25 kB of bookkeeping per written
/// group until the footer: R = √(m·rows/b) ≈ 5√rows minimises R·b + m·rows/R,
/// so memory grows only as √rows (≈ 1 MB at 10⁴ runs, 10 MB at 10⁶).
pub fn row_group_rows(rows: u64) -> usize {
    ((5.0 * (rows as f64).sqrt()) as usize).clamp(512, 65_536)
}

/// The Arrow type of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnType {
    UInt64,
    Int64,
    Float64,
    Boolean,
    Utf8,
}

impl ColumnType {
    fn arrow(self) -> DataType {
        match self {
            ColumnType::UInt64 => DataType::UInt64,
            ColumnType::Int64 => DataType::Int64,
            ColumnType::Float64 => DataType::Float64,
            ColumnType::Boolean => DataType::Boolean,
            ColumnType::Utf8 => DataType::Utf8,
        }
    }

    fn from_arrow(t: &DataType) -> Option<Self> {
        Some(match t {
            DataType::UInt64 => ColumnType::UInt64,
            DataType::Int64 => ColumnType::Int64,
            DataType::Float64 => ColumnType::Float64,
            DataType::Boolean => ColumnType::Boolean,
            DataType::Utf8 => ColumnType::Utf8,
            _ => return None,
        })
    }
}

/// One value of a row.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Null,
    U64(u64),
    I64(i64),
    F64(f64),
    Bool(bool),
    Str(String),
}

impl Cell {
    /// The value as a number, if it is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Cell::U64(v) => Some(*v as f64),
            Cell::I64(v) => Some(*v as f64),
            Cell::F64(v) => Some(*v),
            _ => None,
        }
    }

    pub fn as_str(&self) -> Option<&str> {
        match self {
            Cell::Str(s) => Some(s),
            _ => None,
        }
    }

    /// Equal bit for bit (NaN equals NaN, −0 differs from +0).
    pub fn same_bits(&self, other: &Cell) -> bool {
        match (self, other) {
            (Cell::F64(a), Cell::F64(b)) => a.to_bits() == b.to_bits(),
            (a, b) => a == b,
        }
    }
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cell::Null => write!(f, "null"),
            Cell::U64(v) => write!(f, "{v}"),
            Cell::I64(v) => write!(f, "{v}"),
            Cell::F64(v) => write!(f, "{v}"),
            Cell::Bool(v) => write!(f, "{v}"),
            Cell::Str(v) => write!(f, "{v}"),
        }
    }
}

/// A row as cells, in the order of its [`Schema`].
pub type Record = Vec<Cell>;

/// The columns of a results file.
#[derive(Debug, Clone, PartialEq)]
pub struct Schema {
    pub columns: Vec<(String, ColumnType)>,
    /// How many of the columns after `run` are axes.
    pub axes: usize,
}

/// Columns that measure the machine, not the model: they differ between
/// otherwise identical runs.
pub const TIMING_COLUMNS: &[&str] = &["real_time_factor", "wall_s"];

impl Schema {
    /// The columns of `plan`'s results.
    pub fn for_plan(plan: &Plan) -> Self {
        let mut columns = vec![("run".to_string(), ColumnType::UInt64)];
        for (a, key) in plan.axis_keys().into_iter().enumerate() {
            columns.push((key.to_string(), axis_type(&plan.axis_type_values(a))));
        }
        let axes = columns.len() - 1;
        columns.extend([
            ("model".to_string(), ColumnType::Utf8),
            ("seed".to_string(), ColumnType::UInt64),
            ("status".to_string(), ColumnType::Utf8),
            ("error".to_string(), ColumnType::Utf8),
        ]);
        columns.extend(metric_columns());
        columns.push(("real_time_factor".to_string(), ColumnType::Float64));
        columns.push(("wall_s".to_string(), ColumnType::Float64));
        Self { columns, axes }
    }

    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.0 == name)
    }

    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|c| c.0.as_str()).collect()
    }

    /// The metric columns (everything after `error` but the timings).
    pub fn metric_names(&self) -> Vec<&str> {
        let start = self.index("error").map_or(0, |i| i + 1);
        self.columns[start..]
            .iter()
            .map(|c| c.0.as_str())
            .filter(|n| !TIMING_COLUMNS.contains(n))
            .collect()
    }

    fn arrow(&self) -> Arc<arrow_schema::Schema> {
        Arc::new(arrow_schema::Schema::new(
            self.columns
                .iter()
                .map(|(n, t)| Field::new(n, t.arrow(), n != "run"))
                .collect::<Vec<_>>(),
        ))
    }

    fn from_arrow(s: &arrow_schema::Schema, file: &Path) -> anyhow::Result<Self> {
        let columns = s
            .fields()
            .iter()
            .map(|f| {
                ColumnType::from_arrow(f.data_type())
                    .map(|t| (f.name().clone(), t))
                    .ok_or_else(|| {
                        anyhow::anyhow!(
                            "{}: column `{}` has type {}, not one garcia-twin writes",
                            file.display(),
                            f.name(),
                            f.data_type()
                        )
                    })
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        if columns.first().map(|c| c.0.as_str()) != Some("run") {
            bail!(
                "{}: not a garcia-twin results file (no `run` column first)",
                file.display()
            );
        }
        let axes = columns
            .iter()
            .position(|c| c.0 == "model")
            .map_or(0, |i| i - 1);
        Ok(Self { columns, axes })
    }

    /// The cells of `row`.
    pub fn record(&self, row: &Row) -> Record {
        let mut rec = Vec::with_capacity(self.columns.len());
        rec.push(Cell::U64(row.run));
        for (v, (_, ty)) in row.values.iter().zip(&self.columns[1..=self.axes]) {
            rec.push(axis_cell(v, *ty));
        }
        rec.push(Cell::Str(row.model.name().into()));
        rec.push(Cell::U64(row.seed));
        rec.push(Cell::Str(row.status.as_str().into()));
        rec.push(row.error.clone().map_or(Cell::Null, Cell::Str));
        let flat = row.summary.as_ref().map(flat_summary).unwrap_or_default();
        for (name, ty) in &self.columns[rec.len()..] {
            rec.push(match name.as_str() {
                "real_time_factor" => row.real_time_factor.map_or(Cell::Null, Cell::F64),
                "wall_s" => Cell::F64(row.wall_s),
                _ => match (flat.get(name), ty) {
                    (Some(Value::Number(n)), ColumnType::Int64) => {
                        n.as_i64().map_or(Cell::Null, Cell::I64)
                    }
                    (Some(Value::Number(n)), _) => n.as_f64().map_or(Cell::Null, Cell::F64),
                    _ => Cell::Null,
                },
            });
        }
        rec
    }
}

/// The metric columns: every numeric key of a summary with every optional
/// part present (nested objects flattened as `a.b`); integers as Int64,
/// everything else (including keys that are `null` in the probe, i.e.
/// `Option<f64>`) as Float64.
pub fn metric_columns() -> Vec<(String, ColumnType)> {
    let probe = Summary {
        dynamic: Some(DynamicSummary::default()),
        ..Default::default()
    };
    let mut out = Vec::new();
    let v = serde_json::to_value(&probe).expect("a summary serialises");
    collect_numeric("", &v, &mut out);
    out
}

fn collect_numeric(prefix: &str, v: &Value, out: &mut Vec<(String, ColumnType)>) {
    let Value::Object(map) = v else { return };
    for (k, v) in map {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Number(n) if n.is_i64() || n.is_u64() => out.push((name, ColumnType::Int64)),
            Value::Number(_) | Value::Null => out.push((name, ColumnType::Float64)),
            Value::Object(_) => collect_numeric(&name, v, out),
            _ => {}
        }
    }
}

/// A summary as `name → value`, nested objects flattened.
fn flat_summary(s: &Summary) -> HashMap<String, Value> {
    fn walk(prefix: &str, v: Value, out: &mut HashMap<String, Value>) {
        if let Value::Object(map) = v {
            for (k, v) in map {
                let name = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                if v.is_object() {
                    walk(&name, v, out);
                } else {
                    out.insert(name, v);
                }
            }
        }
    }
    let mut out = HashMap::new();
    walk(
        "",
        serde_json::to_value(s).expect("a summary serialises"),
        &mut out,
    );
    out
}

/// The column type of an axis with these values: integers, numbers,
/// booleans, or text (strings as they are, anything else as TOML).
fn axis_type(values: &[toml::Value]) -> ColumnType {
    use toml::Value as V;
    if values.iter().all(|v| matches!(v, V::Integer(_))) {
        ColumnType::Int64
    } else if values
        .iter()
        .all(|v| matches!(v, V::Integer(_) | V::Float(_)))
    {
        ColumnType::Float64
    } else if values.iter().all(|v| matches!(v, V::Boolean(_))) {
        ColumnType::Boolean
    } else {
        ColumnType::Utf8
    }
}

fn axis_cell(v: &toml::Value, ty: ColumnType) -> Cell {
    use toml::Value as V;
    match (ty, v) {
        (ColumnType::Int64, V::Integer(i)) => Cell::I64(*i),
        (ColumnType::Float64, V::Integer(i)) => Cell::F64(*i as f64),
        (ColumnType::Float64, V::Float(f)) => Cell::F64(*f),
        (ColumnType::Boolean, V::Boolean(b)) => Cell::Bool(*b),
        (_, V::String(s)) => Cell::Str(s.clone()),
        (_, other) => Cell::Str(other.to_string()),
    }
}

/// Key-value metadata of a results file.
pub mod meta {
    pub const SPEC_HASH: &str = "garcia_twin.spec_hash";
    pub const TOTAL_RUNS: &str = "garcia_twin.total_runs";
    /// `I/N`.
    pub const SHARD: &str = "garcia_twin.shard";
    pub const SWEEP_FILE: &str = "garcia_twin.sweep_file";
    pub const SWEEP_NAME: &str = "garcia_twin.sweep_name";
    pub const VERSION: &str = "garcia_twin.version";
    /// `true` when every run of the shard is in the file.
    pub const COMPLETE: &str = "garcia_twin.complete";
}

/// A results file being written: rows in increasing `run` order, a row
/// group every [`row_group_rows`] rows, appended straight into Arrow column
/// builders (about 8 bytes a cell until the group is written).
pub struct ResultsWriter {
    schema: Schema,
    arrow_schema: Arc<arrow_schema::Schema>,
    writer: ArrowWriter<AtomicFile>,
    builders: Vec<Builder>,
    in_group: usize,
    group_rows: usize,
    rows: u64,
    last_run: Option<u64>,
    target: PathBuf,
}

enum Builder {
    U64(UInt64Builder),
    I64(Int64Builder),
    F64(Float64Builder),
    Bool(BooleanBuilder),
    Str(StringBuilder),
}

impl Builder {
    fn new(ty: ColumnType, n: usize) -> Self {
        match ty {
            ColumnType::UInt64 => Builder::U64(UInt64Builder::with_capacity(n)),
            ColumnType::Int64 => Builder::I64(Int64Builder::with_capacity(n)),
            ColumnType::Float64 => Builder::F64(Float64Builder::with_capacity(n)),
            ColumnType::Boolean => Builder::Bool(BooleanBuilder::with_capacity(n)),
            ColumnType::Utf8 => Builder::Str(StringBuilder::with_capacity(n, 8 * n)),
        }
    }

    fn append(&mut self, c: &Cell) {
        match (self, c) {
            (Builder::U64(b), Cell::U64(v)) => b.append_value(*v),
            (Builder::I64(b), Cell::I64(v)) => b.append_value(*v),
            (Builder::F64(b), c) if c.as_f64().is_some() => {
                b.append_value(c.as_f64().expect("checked"))
            }
            (Builder::Bool(b), Cell::Bool(v)) => b.append_value(*v),
            (Builder::Str(b), Cell::Str(v)) => b.append_value(v),
            (Builder::U64(b), _) => b.append_null(),
            (Builder::I64(b), _) => b.append_null(),
            (Builder::F64(b), _) => b.append_null(),
            (Builder::Bool(b), _) => b.append_null(),
            (Builder::Str(b), _) => b.append_null(),
        }
    }

    /// The column so far; the builder starts over, keeping its capacity.
    fn finish(&mut self) -> ArrayRef {
        match self {
            Builder::U64(b) => Arc::new(b.finish()),
            Builder::I64(b) => Arc::new(b.finish()),
            Builder::F64(b) => Arc::new(b.finish()),
            Builder::Bool(b) => Arc::new(b.finish()),
            Builder::Str(b) => Arc::new(b.finish()),
        }
    }
}

impl ResultsWriter {
    /// Start writing `target` (under a temporary name until
    /// [`ResultsWriter::finish`]), a file of about `rows` rows.
    pub fn create(
        target: &Path,
        schema: Schema,
        meta: &[(&str, String)],
        rows: u64,
    ) -> anyhow::Result<Self> {
        let group_rows = row_group_rows(rows);
        let file = AtomicFile::create(target)?;
        let mut props = WriterProperties::builder().set_dictionary_enabled(false);
        for (name, ty) in &schema.columns {
            if *ty == ColumnType::Utf8 {
                props = props.set_column_dictionary_enabled(name.as_str().into(), true);
            }
        }
        let props = props
            // Dictionary-encoded, not compressed: zstd made a 10,000-run file
            // 12 % smaller, but parquet creates a compressor context (~1 MB)
            // for every page and the heap fragmented: the peak memory of a
            // sweep grew with its length (1.32× from 1,000 to 10,000 runs).
            .set_compression(Compression::UNCOMPRESSED)
            .set_max_row_group_row_count(Some(group_rows))
            // Min/max per column chunk (for readers' predicate push-down), no
            // page index: a column chunk has one or a few pages.
            .set_statistics_enabled(EnabledStatistics::Chunk)
            .set_offset_index_disabled(true)
            .set_created_by(format!("garcia-twin {}", env!("CARGO_PKG_VERSION")))
            .set_key_value_metadata(Some(
                meta.iter()
                    .map(|(k, v)| KeyValue::new(k.to_string(), v.clone()))
                    .collect(),
            ))
            .build();
        let arrow_schema = schema.arrow();
        let writer = ArrowWriter::try_new(file, arrow_schema.clone(), Some(props))
            .with_context(|| format!("cannot start {}", target.display()))?;
        let builders = schema
            .columns
            .iter()
            .map(|c| Builder::new(c.1, group_rows))
            .collect();
        Ok(Self {
            schema,
            arrow_schema,
            writer,
            builders,
            in_group: 0,
            group_rows,
            rows: 0,
            last_run: None,
            target: target.to_path_buf(),
        })
    }

    pub fn schema(&self) -> &Schema {
        &self.schema
    }

    /// Rows pushed so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Append a row; its `run` must exceed the previous row's.
    pub fn push(&mut self, rec: Record) -> anyhow::Result<()> {
        let Cell::U64(run) = rec[0] else {
            bail!("a record starts with its run index")
        };
        if let Some(l) = self.last_run.filter(|&l| run <= l) {
            bail!("run {run} after run {l}: rows must be in increasing order");
        }
        if rec.len() != self.builders.len() {
            bail!(
                "a record of {} cells for {} columns",
                rec.len(),
                self.builders.len()
            );
        }
        self.last_run = Some(run);
        for (b, c) in self.builders.iter_mut().zip(&rec) {
            b.append(c);
        }
        self.in_group += 1;
        self.rows += 1;
        if self.in_group >= self.group_rows {
            self.flush_group()?;
        }
        Ok(())
    }

    fn flush_group(&mut self) -> anyhow::Result<()> {
        if self.in_group == 0 {
            return Ok(());
        }
        let columns: Vec<ArrayRef> = self.builders.iter_mut().map(Builder::finish).collect();
        self.in_group = 0;
        let batch = RecordBatch::try_new(self.arrow_schema.clone(), columns)?;
        self.writer
            .write(&batch)
            .and_then(|_| self.writer.flush())
            .with_context(|| format!("cannot write {}", self.target.display()))
    }

    /// Write the last row group and the footer (with `extra` metadata), then
    /// rename the file into place. Returns the number of rows.
    pub fn finish(mut self, extra: &[(&str, String)]) -> anyhow::Result<u64> {
        self.flush_group()?;
        for (k, v) in extra {
            self.writer
                .append_key_value_metadata(KeyValue::new(k.to_string(), v.clone()));
        }
        let file = self
            .writer
            .into_inner()
            .with_context(|| format!("cannot finish {}", self.target.display()))?;
        file.commit()?;
        Ok(self.rows)
    }
}

/// A results file being read, row by row, one record batch in memory at a time.
pub struct ResultsReader {
    pub path: PathBuf,
    pub schema: Schema,
    pub meta: HashMap<String, String>,
    /// Rows in the file.
    pub rows: u64,
    reader: ParquetRecordBatchReader,
    batch: Option<RecordBatch>,
    pos: usize,
}

impl ResultsReader {
    pub fn open(path: &Path) -> anyhow::Result<Self> {
        let f = File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
        let builder = ParquetRecordBatchReaderBuilder::try_new(f)
            .with_context(|| format!("{} is not a readable Parquet file", path.display()))?;
        let md = builder.metadata().file_metadata();
        let meta = md
            .key_value_metadata()
            .map(|kv| {
                kv.iter()
                    .filter_map(|k| k.value.clone().map(|v| (k.key.clone(), v)))
                    .collect()
            })
            .unwrap_or_default();
        let rows = md.num_rows() as u64;
        let schema = Schema::from_arrow(builder.schema(), path)?;
        let reader = builder
            .with_batch_size(1024)
            .build()
            .with_context(|| format!("cannot read {}", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            schema,
            meta,
            rows,
            reader,
            batch: None,
            pos: 0,
        })
    }

    /// A metadata value, or an error naming the file.
    pub fn meta(&self, key: &str) -> anyhow::Result<&str> {
        self.meta.get(key).map(String::as_str).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: no `{key}` in its metadata (not written by `garcia-twin sweep`?)",
                self.path.display()
            )
        })
    }

    fn cell(col: &dyn Array, ty: ColumnType, i: usize) -> Cell {
        if col.is_null(i) {
            return Cell::Null;
        }
        let any = col.as_any();
        match ty {
            ColumnType::UInt64 => {
                Cell::U64(any.downcast_ref::<UInt64Array>().expect("typed").value(i))
            }
            ColumnType::Int64 => {
                Cell::I64(any.downcast_ref::<Int64Array>().expect("typed").value(i))
            }
            ColumnType::Float64 => {
                Cell::F64(any.downcast_ref::<Float64Array>().expect("typed").value(i))
            }
            ColumnType::Boolean => {
                Cell::Bool(any.downcast_ref::<BooleanArray>().expect("typed").value(i))
            }
            ColumnType::Utf8 => Cell::Str(
                any.downcast_ref::<StringArray>()
                    .expect("typed")
                    .value(i)
                    .to_string(),
            ),
        }
    }
}

impl Iterator for ResultsReader {
    type Item = anyhow::Result<Record>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(b) = &self.batch
                && self.pos < b.num_rows()
            {
                let i = self.pos;
                self.pos += 1;
                return Some(Ok(self
                    .schema
                    .columns
                    .iter()
                    .zip(b.columns())
                    .map(|((_, ty), col)| Self::cell(col.as_ref(), *ty, i))
                    .collect()));
            }
            match self.reader.next()? {
                Ok(b) => {
                    self.batch = Some(b);
                    self.pos = 0;
                }
                Err(e) => {
                    return Some(Err(anyhow::Error::new(e)
                        .context(format!("cannot read {}", self.path.display()))));
                }
            }
        }
    }
}

/// Every row of a results file (for tables and plots that fit in memory).
pub fn read_all(path: &Path) -> anyhow::Result<(Schema, Vec<Record>)> {
    let r = ResultsReader::open(path)?;
    let schema = r.schema.clone();
    let rows = r.collect::<anyhow::Result<Vec<_>>>()?;
    Ok((schema, rows))
}

/// The run index of a record.
pub fn run_of(rec: &Record) -> u64 {
    match rec[0] {
        Cell::U64(r) => r,
        _ => unreachable!("`run` is a non-null UInt64 column"),
    }
}
