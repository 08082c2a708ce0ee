//! Figures of a results file with `plotters`: a metric against one axis (a
//! line per model), or against two (a heatmap with a colour bar), or, with
//! no axis, its histogram per model (a Monte Carlo's spread). Runs that
//! did not settle or failed are marked, never painted as numbers: a point or
//! cell is drawn from the settled runs (status `ok`) only, and one without any
//! is marked ✕. `settled_fraction` (settled runs / runs) is a metric of its own.
//!
//! SVG is written as text; PNG is drawn into a buffer with plotters'
//! `BitMapBackend` and encoded with the `png` crate. Text is set in the
//! embedded DejaVu Sans ([`crate::io::figure::ensure_font`]).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, bail};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::results::{Cell, ColumnType, Record, ResultsReader, Schema, meta};
use crate::text::{did_you_mean, quoted};

/// The metric computed from the statuses rather than read from a column.
pub const SETTLED_FRACTION: &str = "settled_fraction";

/// What to draw.
#[derive(Debug, Clone)]
pub struct PlotOptions {
    /// The axis along x; without one, a histogram of the metric per model.
    pub x: Option<String>,
    pub y: Option<String>,
    pub metric: String,
    /// The model of a heatmap (default: the first in the file).
    pub model: Option<String>,
}

/// An axis of a figure: distinct values in order, numeric or text.
#[derive(Debug, Clone)]
struct Levels {
    labels: Vec<String>,
    /// The values if the column is numeric.
    numbers: Option<Vec<f64>>,
}

impl Levels {
    fn of(rows: &[Record], col: usize, ty: ColumnType) -> Self {
        if matches!(
            ty,
            ColumnType::Float64 | ColumnType::Int64 | ColumnType::UInt64
        ) {
            let mut v: Vec<f64> = rows.iter().filter_map(|r| r[col].as_f64()).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            Self {
                labels: v.iter().map(|&x| short(x)).collect(),
                numbers: Some(v),
            }
        } else {
            let mut labels: Vec<String> = Vec::new();
            for r in rows {
                let l = r[col].to_string();
                if !labels.contains(&l) {
                    labels.push(l);
                }
            }
            Self {
                labels,
                numbers: None,
            }
        }
    }

    fn index(&self, c: &Cell) -> Option<usize> {
        match &self.numbers {
            Some(v) => {
                let x = c.as_f64()?;
                v.binary_search_by(|p| p.total_cmp(&x)).ok()
            }
            None => {
                let s = c.to_string();
                self.labels.iter().position(|l| *l == s)
            }
        }
    }

    /// Position of level `i` on the figure's axis.
    fn pos(&self, i: usize) -> f64 {
        self.numbers.as_ref().map_or(i as f64, |v| v[i])
    }
}

/// A number in few characters.
fn short(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{x:.2e}");
    }
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// The runs behind one point or cell.
#[derive(Debug, Clone, Default)]
struct Bin {
    runs: usize,
    ok: usize,
    errors: usize,
    /// The metric of the settled runs.
    values: Vec<f64>,
}

impl Bin {
    fn add(&mut self, status: &str, value: Option<f64>) {
        self.runs += 1;
        match status {
            "ok" => {
                self.ok += 1;
                if let Some(v) = value.filter(|v| v.is_finite()) {
                    self.values.push(v);
                }
            }
            "error" => self.errors += 1,
            _ => {}
        }
    }

    /// The value drawn, or `None` (marked) when no run settled.
    fn value(&self, metric: &str) -> Option<f64> {
        if metric == SETTLED_FRACTION {
            return (self.runs > 0).then(|| self.ok as f64 / self.runs as f64);
        }
        (!self.values.is_empty())
            .then(|| self.values.iter().sum::<f64>() / self.values.len() as f64)
    }

    fn range(&self) -> Option<(f64, f64)> {
        let lo = self.values.iter().copied().reduce(f64::min)?;
        let hi = self.values.iter().copied().reduce(f64::max)?;
        Some((lo, hi))
    }
}

/// Which option of [`PlotOptions`] asked for a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// [`PlotOptions::x`].
    X,
    /// [`PlotOptions::y`].
    Y,
    /// [`PlotOptions::metric`].
    Metric,
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Role::X => "x",
            Role::Y => "y",
            Role::Metric => "metric",
        })
    }
}

/// A figure that cannot be drawn as asked, in the words of [`PlotOptions`]
/// (a caller words them its own way: the command line names its flags).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlotError {
    /// No column `name`; `hint` names the nearest ones, or what the role takes.
    #[error("`{role}`: no column `{name}` in the results; {hint}")]
    NoColumn {
        role: Role,
        name: String,
        hint: String,
    },
    /// The metric `name` is not a numeric column; `choices` lists those that are.
    #[error("`metric`: `{name}` is not a numeric column; it takes one of {choices}")]
    NotNumeric { name: String, choices: String },
    /// `settled_fraction` without an axis along x.
    #[error("`{SETTLED_FRACTION}` needs an axis along x to be a fraction of")]
    FractionWithoutX,
    /// An axis along y without one along x.
    #[error("an axis along y needs one along x")]
    YWithoutX,
}

/// The column `name` that `role` asks for, or an error naming the role and
/// the column and suggesting the nearest of `candidates` (the "did you mean"
/// of the sweep axes, [`super::close_to`]); when none is near, the error
/// lists `fallback` (what the role usually takes) rather than every column.
fn column_for(
    schema: &Schema,
    name: &str,
    role: Role,
    candidates: &[&str],
    fallback: &[&str],
) -> Result<usize, PlotError> {
    if let Some(c) = schema.index(name) {
        return Ok(c);
    }
    let hint = match did_you_mean(&super::close_to(name, candidates)) {
        Some(h) => h,
        None if fallback.is_empty() => format!("the columns are {}", quoted(candidates)),
        None => format!("it takes one of {}", quoted(fallback)),
    };
    Err(PlotError::NoColumn {
        role,
        name: name.into(),
        hint,
    })
}

/// The column of `x` or `y`: any column, usually an axis.
fn axis_column(schema: &Schema, name: &str, role: Role) -> Result<usize, PlotError> {
    let names = schema.names();
    let axes = &names[1..=schema.axes.min(names.len() - 1)];
    column_for(schema, name, role, &names, axes)
}

/// The column of the metric (not `settled_fraction`), which must be numeric.
fn metric_column(schema: &Schema, name: &str) -> Result<usize, PlotError> {
    let metrics: Vec<&str> = schema
        .metric_names()
        .into_iter()
        .filter(|n| {
            schema.index(n).is_some_and(|c| {
                matches!(schema.columns[c].1, ColumnType::Float64 | ColumnType::Int64)
            })
        })
        .collect();
    let mut candidates = metrics;
    candidates.push(SETTLED_FRACTION);
    let c = column_for(schema, name, Role::Metric, &candidates, &candidates)?;
    if !matches!(schema.columns[c].1, ColumnType::Float64 | ColumnType::Int64) {
        return Err(PlotError::NotNumeric {
            name: name.into(),
            choices: quoted(&candidates),
        });
    }
    Ok(c)
}

/// `a`, `b`, `c` (each name in backquotes).
/// A column every results file has.
fn column(schema: &Schema, name: &str) -> anyhow::Result<usize> {
    schema
        .index(name)
        .with_context(|| format!("no `{name}` column: not a results file of `garcia-twin sweep`"))
}

/// Read `results` and draw `o` into `out` (.svg or .png).
pub fn plot_file(results: &Path, o: &PlotOptions, out: &Path) -> anyhow::Result<()> {
    let reader = ResultsReader::open(results)?;
    let title = reader
        .meta
        .get(meta::SWEEP_NAME)
        .cloned()
        .unwrap_or_else(|| results.display().to_string());
    let schema = reader.schema.clone();
    let rows = reader.collect::<anyhow::Result<Vec<Record>>>()?;
    if rows.is_empty() {
        bail!("{} has no rows", results.display());
    }
    let fig =
        Figure::new(&schema, &rows, o, &title).with_context(|| results.display().to_string())?;
    let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("");
    let (w, h) = (960u32, 640u32);
    match ext {
        "svg" => {
            let mut s = String::new();
            {
                let root = SVGBackend::with_string(&mut s, (w, h)).into_drawing_area();
                fig.draw(&root)?;
                root.present()
                    .map_err(|e| anyhow::anyhow!("cannot draw: {e}"))?;
            }
            crate::io::atomic_file::write(out, s)
        }
        "png" => {
            let mut buf = vec![0u8; (w * h * 3) as usize];
            {
                let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                fig.draw(&root)?;
                root.present()
                    .map_err(|e| anyhow::anyhow!("cannot draw: {e}"))?;
            }
            let mut f = crate::io::atomic_file::AtomicFile::create(out)?;
            {
                let mut enc = png::Encoder::new(f.writer(), w, h);
                enc.set_color(png::ColorType::Rgb);
                enc.set_depth(png::BitDepth::Eight);
                let mut wr = enc.write_header().context("cannot encode the PNG")?;
                wr.write_image_data(&buf).context("cannot encode the PNG")?;
                wr.finish().context("cannot encode the PNG")?;
            }
            f.commit()
        }
        _ => bail!(
            "{}: the figure is written as .svg or .png, not `.{ext}`",
            out.display()
        ),
    }
}

/// Everything a figure shows, computed from the rows (no drawing).
struct Figure {
    title: String,
    x_name: String,
    metric: String,
    x: Levels,
    kind: Kind,
}

enum Kind {
    /// One line per model: the bins along x.
    Lines(Vec<(String, Vec<Bin>)>),
    /// The metric of each model's settled runs, and how many runs it had.
    Hist(Vec<(String, Vec<f64>, usize)>),
    /// bins[ix][iy] of one model.
    Heat {
        y_name: String,
        y: Levels,
        model: String,
        bins: Vec<Vec<Bin>>,
    },
}

/// The columns a figure along axes reads.
struct Columns {
    x: usize,
    /// None for `settled_fraction`, which is computed from the statuses.
    metric: Option<usize>,
    status: usize,
    model: usize,
}

impl Columns {
    fn value(&self, r: &Record) -> Option<f64> {
        self.metric.and_then(|c| r[c].as_f64())
    }

    fn status(&self, r: &Record) -> String {
        r[self.status].as_str().unwrap_or("error").to_string()
    }

    /// The models in the order they first appear.
    fn models(&self, rows: &[Record]) -> Vec<String> {
        let mut models: Vec<String> = Vec::new();
        for r in rows {
            let m = r[self.model].to_string();
            if !models.contains(&m) {
                models.push(m);
            }
        }
        models
    }

    /// One line per model (in the order of `models`): the bins along `x`.
    fn lines(&self, rows: &[Record], models: &[String], x: &Levels) -> Vec<(String, Vec<Bin>)> {
        let mut lines: BTreeMap<usize, (String, Vec<Bin>)> = BTreeMap::new();
        for r in rows {
            let m = r[self.model].to_string();
            let k = models.iter().position(|x| *x == m).expect("listed");
            let e = lines
                .entry(k)
                .or_insert_with(|| (m, vec![Bin::default(); x.labels.len()]));
            if let Some(i) = x.index(&r[self.x]) {
                e.1[i].add(&self.status(r), self.value(r));
            }
        }
        lines.into_values().collect()
    }

    /// bins\[ix\]\[iy\] of `rows` (one model's), `yc` the column along y.
    fn heat(&self, rows: &[Record], yc: usize, x: &Levels, y: &Levels) -> Vec<Vec<Bin>> {
        let mut bins = vec![vec![Bin::default(); y.labels.len()]; x.labels.len()];
        for r in rows {
            if let (Some(i), Some(j)) = (x.index(&r[self.x]), y.index(&r[yc])) {
                bins[i][j].add(&self.status(r), self.value(r));
            }
        }
        bins
    }
}

impl Figure {
    fn new(schema: &Schema, rows: &[Record], o: &PlotOptions, sweep: &str) -> anyhow::Result<Self> {
        let Some(x_key) = &o.x else {
            return Self::histogram(schema, rows, o, sweep);
        };
        let xc = axis_column(schema, x_key, Role::X)?;
        let metric = if o.metric == SETTLED_FRACTION {
            None
        } else {
            Some(metric_column(schema, &o.metric)?)
        };
        let cols = Columns {
            x: xc,
            metric,
            status: column(schema, "status")?,
            model: column(schema, "model")?,
        };
        let models = cols.models(rows);
        let (x, kind) = match &o.y {
            None => {
                let x = Levels::of(rows, xc, schema.columns[xc].1);
                let lines = cols.lines(rows, &models, &x);
                (x, Kind::Lines(lines))
            }
            Some(yk) => {
                let yc = axis_column(schema, yk, Role::Y)?;
                let model = match &o.model {
                    Some(m) if models.contains(m) => m.clone(),
                    Some(m) => bail!(
                        "no runs of model `{m}` (the file has {})",
                        models.join(", ")
                    ),
                    None => models[0].clone(),
                };
                let owned: Vec<Record> = rows
                    .iter()
                    .filter(|r| r[cols.model].to_string() == model)
                    .cloned()
                    .collect();
                let x = Levels::of(&owned, xc, schema.columns[xc].1);
                let y = Levels::of(&owned, yc, schema.columns[yc].1);
                let bins = cols.heat(&owned, yc, &x, &y);
                let y_name = yk.clone();
                (
                    x,
                    Kind::Heat {
                        y_name,
                        y,
                        model,
                        bins,
                    },
                )
            }
        };
        Ok(Self {
            title: format!("{} — sweep {sweep}", o.metric),
            x_name: x_key.clone(),
            metric: o.metric.clone(),
            x,
            kind,
        })
    }

    fn histogram(
        schema: &Schema,
        rows: &[Record],
        o: &PlotOptions,
        sweep: &str,
    ) -> anyhow::Result<Self> {
        if o.metric == SETTLED_FRACTION {
            return Err(PlotError::FractionWithoutX.into());
        }
        if o.y.is_some() {
            return Err(PlotError::YWithoutX.into());
        }
        let c = metric_column(schema, &o.metric)?;
        let status = column(schema, "status")?;
        let model_col = column(schema, "model")?;
        let mut per: Vec<(String, Vec<f64>, usize)> = Vec::new();
        for r in rows {
            let m = r[model_col].to_string();
            let k = match per.iter().position(|p| p.0 == m) {
                Some(k) => k,
                None => {
                    per.push((m, Vec::new(), 0));
                    per.len() - 1
                }
            };
            per[k].2 += 1;
            if r[status].as_str() == Some("ok")
                && let Some(v) = r[c].as_f64().filter(|v| v.is_finite())
            {
                per[k].1.push(v);
            }
        }
        Ok(Self {
            title: format!("{} — sweep {sweep}", o.metric),
            x_name: o.metric.clone(),
            metric: o.metric.clone(),
            x: Levels {
                labels: Vec::new(),
                numbers: Some(Vec::new()),
            },
            kind: Kind::Hist(per),
        })
    }

    fn draw_hist<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        per: &[(String, Vec<f64>, usize)],
    ) -> anyhow::Result<String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("cannot draw: {e:?}");
        let h = self.hist_bins(per)?;
        let fmt = |v: &f64| short(*v);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(h.lo - h.width..h.hi + h.width, 0.0..h.top)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(format!("{} (settled runs)", self.metric))
            .y_desc("runs")
            .x_label_formatter(&fmt)
            .y_label_formatter(&fmt)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(e)?;
        for (k, (p, c)) in per.iter().zip(&h.counts).enumerate() {
            draw_bars(&mut chart, k, p, c, &h)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(e)?;
        Ok("bars: settled runs only; vertical line: each model's 95th percentile".into())
    }

    /// 40 bins over the settled values of every model, and each model's counts.
    fn hist_bins(&self, per: &[(String, Vec<f64>, usize)]) -> anyhow::Result<HistBins> {
        let all: Vec<f64> = per.iter().flat_map(|p| p.1.iter().copied()).collect();
        if all.is_empty() {
            bail!("no run settled: there is no `{}` to draw", self.metric);
        }
        let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
        let mut hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi <= lo {
            hi = lo + lo.abs().max(1e-9) * 1e-3;
        }
        let nb = 40;
        let width = (hi - lo) / nb as f64;
        let counts: Vec<Vec<usize>> = per
            .iter()
            .map(|p| {
                let mut c = vec![0; nb];
                for &v in &p.1 {
                    c[(((v - lo) / width) as usize).min(nb - 1)] += 1;
                }
                c
            })
            .collect();
        let top = counts.iter().flatten().copied().max().unwrap_or(1) as f64 * 1.12;
        Ok(HistBins {
            lo,
            hi,
            width,
            counts,
            top,
        })
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        crate::io::figure::ensure_font();
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("cannot draw: {e:?}");
        root.fill(&WHITE).map_err(e)?;
        // A strip at the bottom explains the marks.
        let h = root.dim_in_pixel().1 as i32;
        let (fig, strip) = root.split_vertically(h - 26);
        let note = match &self.kind {
            Kind::Lines(lines) => self.draw_lines(&fig, lines)?,
            Kind::Hist(per) => self.draw_hist(&fig, per)?,
            Kind::Heat {
                y_name,
                y,
                model,
                bins,
            } => self.draw_heat(&fig, y_name, y, model, bins)?,
        };
        if !note.is_empty() {
            let style = ("sans-serif", 14).into_text_style(&strip);
            strip.draw_text(&note, &style, (100, 4)).map_err(e)?;
        }
        Ok(())
    }

    fn draw_lines<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        lines: &[(String, Vec<Bin>)],
    ) -> anyhow::Result<String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("cannot draw: {e:?}");
        let n = self.x.labels.len();
        let (x0, x1) = (self.x.pos(0), self.x.pos(n - 1));
        let pad = if x1 > x0 { 0.04 * (x1 - x0) } else { 0.5 };
        let (lo, hi) = self.lines_range(lines);
        let span = if hi > lo { hi - lo } else { lo.abs().max(1.0) };
        // Room at the bottom for the ✕ of points without a settled run.
        let (ylo, yhi) = (lo - 0.12 * span, hi + 0.06 * span);
        let labels = &self.x.labels;
        let numeric = self.x.numbers.is_some();
        let fmt_x = |v: &f64| {
            if numeric {
                short(*v)
            } else {
                let i = v.round();
                if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                    labels[i as usize].clone()
                } else {
                    String::new()
                }
            }
        };
        let fmt_y = |v: &f64| short(*v);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((x0 - pad)..(x1 + pad), ylo..yhi)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_name)
            .y_desc(self.y_desc())
            .x_labels(if numeric { 10 } else { n.min(12) })
            .x_label_formatter(&fmt_x)
            .y_label_formatter(&fmt_y)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(e)?;
        let mut any_marked = false;
        for (k, (model, bins)) in lines.iter().enumerate() {
            // The ✕ sit at lo − 0.06·span, in the room below the lowest value.
            any_marked |= self.draw_line(&mut chart, k, model, bins, lo - 0.06 * span)?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(e)?;
        Ok(if any_marked {
            "✕ at the bottom: no run settled there (not settled or failed)".into()
        } else {
            String::new()
        })
    }

    /// The range of the values drawn (the points and the spread behind them);
    /// 0 to 1 for a fraction, or when nothing settled.
    fn lines_range(&self, lines: &[(String, Vec<Bin>)]) -> (f64, f64) {
        let mut vals: Vec<f64> = Vec::new();
        for (_, bins) in lines {
            for b in bins {
                vals.extend(b.value(&self.metric));
                if self.metric != SETTLED_FRACTION
                    && let Some((lo, hi)) = b.range()
                {
                    vals.extend([lo, hi]);
                }
            }
        }
        let (mut lo, mut hi) = vals
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        if self.metric == SETTLED_FRACTION {
            (lo, hi) = (0.0, 1.0);
        }
        (lo, hi)
    }

    /// Model `k`'s line: its points, the spread of the settled runs behind
    /// each, and a ✕ at height `cross_y` where no run settled (true if any).
    fn draw_line<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        k: usize,
        model: &str,
        bins: &[Bin],
        cross_y: f64,
    ) -> anyhow::Result<bool> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("cannot draw: {e:?}");
        let color = Palette99::pick(k).to_rgba();
        let pts: Vec<(f64, f64)> = bins
            .iter()
            .enumerate()
            .filter_map(|(i, b)| b.value(&self.metric).map(|v| (self.x.pos(i), v)))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(e)?
            .label(model.to_string())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(e)?;
        // The spread of the settled runs behind each point.
        if self.metric != SETTLED_FRACTION {
            chart
                .draw_series(bins.iter().enumerate().filter_map(|(i, b)| {
                    let (a, c) = b.range()?;
                    (c > a).then(|| {
                        PathElement::new(
                            [(self.x.pos(i), a), (self.x.pos(i), c)],
                            color.mix(0.5).stroke_width(1),
                        )
                    })
                }))
                .map_err(e)?;
        }
        let marked: Vec<f64> = bins
            .iter()
            .enumerate()
            .filter(|(_, b)| b.runs > 0 && b.value(&self.metric).is_none())
            .map(|(i, _)| self.x.pos(i))
            .collect();
        let any = !marked.is_empty();
        chart
            .draw_series(
                marked
                    .into_iter()
                    .map(|x| Cross::new((x, cross_y), 6, color.stroke_width(2))),
            )
            .map_err(e)?;
        Ok(any)
    }

    fn y_desc(&self) -> String {
        if self.metric == SETTLED_FRACTION {
            "fraction of runs that settled".into()
        } else {
            format!("{} (mean of settled runs)", self.metric)
        }
    }

    fn draw_heat<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        y_name: &str,
        y: &Levels,
        model: &str,
        bins: &[Vec<Bin>],
    ) -> anyhow::Result<String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("cannot draw: {e:?}");
        let (w, _) = root.dim_in_pixel();
        let (main, bar) = root.split_horizontally(w as i32 - 130);
        let (nx, ny) = (self.x.labels.len(), y.labels.len());
        let (lo, hi) = self.heat_range(bins);
        let lab = |levels: &Levels, v: f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < levels.labels.len() {
                levels.labels[i as usize].clone()
            } else {
                String::new()
            }
        };
        let fx = |v: &f64| lab(&self.x, *v);
        let fy = |v: &f64| lab(y, *v);
        let caption = format!("{} (model {model})", self.title);
        let mut chart = ChartBuilder::on(&main)
            .caption(&caption, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..(nx as f64 - 0.5), -0.5..(ny as f64 - 0.5))
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&self.x_name)
            .y_desc(y_name)
            .x_labels(nx.min(12))
            .y_labels(ny.min(12))
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(e)?;
        let (mut marked, mut partial) = (0, 0);
        for (i, col) in bins.iter().enumerate() {
            for (j, b) in col.iter().enumerate() {
                let (m, p) = self.draw_cell(&mut chart, (i as f64, j as f64), b, (lo, hi))?;
                marked += m;
                partial += p;
            }
        }
        draw_colour_bar(&bar, lo, hi)?;
        let mut note = String::new();
        if marked > 0 {
            note += "grey ✕: no run settled (not settled or failed)";
        }
        if partial > 0 {
            if !note.is_empty() {
                note += ";  ";
            }
            note += "○: some runs did not settle, colour from the settled ones";
        }
        Ok(note)
    }

    /// The range of the colour scale: the cells' values (0 to 1 for a
    /// fraction or when none settled), never empty.
    fn heat_range(&self, bins: &[Vec<Bin>]) -> (f64, f64) {
        let vals: Vec<f64> = bins
            .iter()
            .flatten()
            .filter_map(|b| b.value(&self.metric))
            .collect();
        let (mut lo, mut hi) = vals
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if self.metric == SETTLED_FRACTION {
            (lo, hi) = (0.0, 1.0);
        }
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        if hi <= lo {
            hi = lo + lo.abs().max(1e-12) * 1e-3 + 1e-12;
        }
        (lo, hi)
    }

    /// The cell at `(x, y)`: its colour on `lo..hi` (a ○ if some runs did not
    /// settle), or grey with a ✕ if none settled. Counts (marked, partial).
    fn draw_cell<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        (x, yy): (f64, f64),
        b: &Bin,
        (lo, hi): (f64, f64),
    ) -> anyhow::Result<(usize, usize)> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("cannot draw: {e:?}");
        let rect = [(x - 0.5, yy - 0.5), (x + 0.5, yy + 0.5)];
        if b.runs == 0 {
            return Ok((0, 0));
        }
        match b.value(&self.metric) {
            Some(v) => {
                let c = viridis((v - lo) / (hi - lo));
                chart
                    .draw_series(std::iter::once(Rectangle::new(rect, c.filled())))
                    .map_err(e)?;
                if self.metric != SETTLED_FRACTION && b.ok < b.runs {
                    chart
                        .draw_series(std::iter::once(Circle::new(
                            (x + 0.3, yy + 0.3),
                            3,
                            WHITE.stroke_width(1),
                        )))
                        .map_err(e)?;
                    return Ok((0, 1));
                }
                Ok((0, 0))
            }
            None => {
                let grey = RGBColor(205, 205, 205);
                let dark = RGBColor(90, 90, 90);
                chart
                    .draw_series(std::iter::once(Rectangle::new(rect, grey.filled())))
                    .map_err(e)?;
                let d = 0.3;
                chart
                    .draw_series([
                        PathElement::new([(x - d, yy - d), (x + d, yy + d)], dark.stroke_width(2)),
                        PathElement::new([(x - d, yy + d), (x + d, yy - d)], dark.stroke_width(2)),
                    ])
                    .map_err(e)?;
                Ok((1, 0))
            }
        }
    }
}

/// The chart of every figure: f64 along both axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The bins of a histogram: 40 of `width` from `lo`, each model's counts, and the top of the y axis.
struct HistBins {
    lo: f64,
    hi: f64,
    width: f64,
    counts: Vec<Vec<usize>>,
    top: f64,
}

/// Model `k`'s bars (`counts` of its settled `values`, of `runs` runs), and a
/// line at its 95th percentile (the edge of the tube).
fn draw_bars<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    k: usize,
    (model, values, runs): &(String, Vec<f64>, usize),
    c: &[usize],
    h: &HistBins,
) -> anyhow::Result<()> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("cannot draw: {e:?}");
    let (lo, width, top) = (h.lo, h.width, h.top);
    let color = Palette99::pick(k).to_rgba();
    let q = |p: f64| crate::sim::metrics::percentile(values, p);
    let label = match (q(0.5), q(0.95)) {
        (Some(m), Some(p95)) => format!(
            "{model}: {} of {runs} settled; median {}, p95 {}",
            values.len(),
            short(m),
            short(p95)
        ),
        _ => format!("{model}: none of {runs} settled"),
    };
    chart
        .draw_series(
            c.iter()
                .enumerate()
                .filter(|(_, n)| **n > 0)
                .map(|(b, &n)| {
                    let x0 = lo + b as f64 * width;
                    Rectangle::new(
                        [(x0, 0.0), (x0 + width, n as f64)],
                        color.mix(0.45).filled(),
                    )
                }),
        )
        .map_err(e)?
        .label(label)
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], color.filled()));
    // The 95th percentile: the edge of the tube.
    if let Some(p95) = q(0.95) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                [(p95, 0.0), (p95, top)],
                color.stroke_width(2),
            )))
            .map_err(e)?;
    }
    Ok(())
}

/// The colour bar beside a heatmap: viridis from `lo` to `hi` in 100 steps.
pub(crate) fn draw_colour_bar<DB: DrawingBackend>(
    bar: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
) -> anyhow::Result<()> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("cannot draw: {e:?}");
    let mut cb = ChartBuilder::on(bar)
        .margin_top(60)
        .margin_bottom(66)
        .margin_right(10)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(e)?;
    let fmt = |v: &f64| short(*v);
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(8)
        .y_label_formatter(&fmt)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    let steps = 100;
    cb.draw_series((0..steps).map(|k| {
        let a = lo + (hi - lo) * k as f64 / steps as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            viridis(k as f64 / (steps - 1) as f64).filled(),
        )
    }))
    .map_err(e)?;
    Ok(())
}

/// Viridis (matplotlib's perceptually uniform map), nine stops, linear in between.
pub(crate) fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = t * (STOPS.len() - 1) as f64;
    let i = (s.floor() as usize).min(STOPS.len() - 2);
    let f = s - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The columns of a sweep over friction and latency (no rows needed:
    /// the columns are checked before any row is read).
    fn schema() -> Schema {
        let mut columns = vec![
            ("run".to_string(), ColumnType::UInt64),
            ("physics.friction".to_string(), ColumnType::Float64),
            ("sensor.latency".to_string(), ColumnType::Float64),
            ("model".to_string(), ColumnType::Utf8),
            ("seed".to_string(), ColumnType::UInt64),
            ("status".to_string(), ColumnType::Utf8),
            ("error".to_string(), ColumnType::Utf8),
        ];
        columns.extend(super::super::results::metric_columns());
        columns.push(("real_time_factor".to_string(), ColumnType::Float64));
        columns.push(("wall_s".to_string(), ColumnType::Float64));
        Schema { columns, axes: 2 }
    }

    fn error(x: Option<&str>, y: Option<&str>, metric: &str) -> String {
        let o = PlotOptions {
            x: x.map(String::from),
            y: y.map(String::from),
            metric: metric.into(),
            model: None,
        };
        match Figure::new(&schema(), &[], &o, "t") {
            Ok(_) => panic!("{x:?} {y:?} {metric}: no error"),
            Err(e) => format!("{e:#}"),
        }
    }

    #[test]
    fn an_unknown_column_is_named_with_the_nearest_existing_ones() {
        // A misspelt metric, with an axis and without (a histogram).
        for x in [Some("physics.friction"), None] {
            let e = error(x, None, "setling_time_s");
            assert!(
                e.starts_with("`metric`: no column `setling_time_s` in the results"),
                "{e}"
            );
            assert!(e.ends_with("did you mean `settling_time_s`?"), "{e}");
        }
        // Several near ones, nearest first.
        let e = error(Some("physics.friction"), None, "max_cross_track");
        assert!(
            e.contains("did you mean one of `max_cross_track_m`, ")
                && e.contains("`rms_cross_track_m`"),
            "{e}"
        );
        // The computed metric is suggested too.
        let e = error(Some("physics.friction"), None, "settled_fractoin");
        assert!(e.ends_with("did you mean `settled_fraction`?"), "{e}");
        // A misspelt axis, along x and along y.
        let e = error(Some("physics.fricton"), None, "settling_time_s");
        assert!(
            e.starts_with("`x`: no column `physics.fricton`")
                && e.ends_with("did you mean `physics.friction`?"),
            "{e}"
        );
        let e = error(
            Some("physics.friction"),
            Some("sensor.latncy"),
            "settled_fraction",
        );
        assert!(
            e.starts_with("`y`: no column `sensor.latncy`")
                && e.ends_with("did you mean `sensor.latency`?"),
            "{e}"
        );
        // Nothing near: the axes (for x) or the metrics (for the metric), not every column.
        let e = error(Some("zzz"), None, "settling_time_s");
        assert!(
            e.ends_with("it takes one of `physics.friction`, `sensor.latency`"),
            "{e}"
        );
        let e = error(Some("physics.friction"), None, "qqqqqqqq");
        assert!(
            e.contains("`p95_cross_track_m`") && e.contains("`settled_fraction`"),
            "{e}"
        );
        assert!(!e.contains("`run`") && !e.contains("`wall_s`"), "{e}");
        // A column that is not a number is not a metric.
        for x in [Some("physics.friction"), None] {
            let e = error(x, None, "model");
            assert!(
                e.starts_with("`metric`: `model` is not a numeric column"),
                "{e}"
            );
        }
    }
}
