//! A fleet scenario file: the one-robot sections as every robot's defaults,
//! a `[[robots]]` array of what differs per robot, and `[coordination]`.
//!
//! Each robot compiles to a whole [`Scenario`] by the one-robot compiler: its
//! table is the file's, with the robot's `asset`, `initial`, `path` and `seed`
//! replacing the file's and its `controller` and `sensor` tables merged key
//! by key over the file's. A formation `slot` (lateral `offset`, along-path
//! `shift`) turns the shared `[path]` into the robot's own: a line moved
//! sideways and along itself, a circle of radius R − offset turned by
//! shift / R (docs/scenarios.md, "Fleets").

use std::path::Path as FsPath;

use toml::{Table, Value};

use crate::error::{Checker, ConfigError};
use crate::model::coordination::{
    DelayPlacement, GraphSpec, LinkSpec, MAX_ROBOTS, Outage, check_gain,
};

/// The keys a `[[robots]]` element may hold.
const ROBOT_KEYS: &str = "name, asset, initial, path, slot, controller, sensor, seed";

/// `[coordination]` as written, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct CoordinationSpec {
    /// The communication graph.
    pub graph: GraphSpec,
    /// k_c \[1/s\].
    pub k_c: f64,
    /// Where the delay sits.
    pub placement: DelayPlacement,
    /// The links.
    pub links: LinkSpec,
}

impl Default for CoordinationSpec {
    /// No `[coordination]`: a line graph, k_c = 0 (each robot on its own),
    /// ideal 50 Hz links.
    fn default() -> Self {
        Self {
            graph: GraphSpec::Line,
            k_c: 0.0,
            placement: DelayPlacement::NeighboursDelayed,
            links: LinkSpec::ideal(50.0, 0.0),
        }
    }
}

/// Whether a scenario table is a fleet's (it has `[[robots]]`).
pub fn is_fleet(table: &Table) -> bool {
    table.contains_key("robots")
}

/// The `[[robots]]` elements of `table`, counted against [`MAX_ROBOTS`]
/// before any is compiled.
pub fn robot_entries<'t>(c: &Checker<'_>, table: &'t Table) -> Result<Vec<&'t Table>, ConfigError> {
    let Some(Value::Array(list)) = table.get("robots") else {
        return Err(c.err(
            "robots",
            "must be an array of tables, one [[robots]] per robot",
        ));
    };
    if list.is_empty() {
        return Err(c.err("robots", "a fleet needs at least one robot, got 0"));
    }
    if list.len() > MAX_ROBOTS {
        return Err(c.err(
            "robots",
            format!(
                "at most {MAX_ROBOTS} robots in one world, got {}",
                list.len()
            ),
        ));
    }
    list.iter()
        .enumerate()
        .map(|(i, v)| {
            v.as_table().ok_or_else(|| {
                c.err(
                    &format!("robots[{i}]"),
                    "must be a table of the robot's keys",
                )
            })
        })
        .collect()
}

/// Robot `i`'s name: its `name`, else `robot<i>`.
pub fn robot_name(c: &Checker<'_>, i: usize, entry: &Table) -> Result<String, ConfigError> {
    match entry.get("name") {
        None => Ok(format!("robot{i}")),
        Some(Value::String(s)) if !s.trim().is_empty() && !s.contains(['/', '\\']) => Ok(s.clone()),
        Some(_) => Err(c.err(
            &format!("robots[{i}].name"),
            "must be a non-empty name without path separators",
        )),
    }
}

/// `over` merged into `base` key by key (tables recursively).
fn merge(base: &mut Table, over: &Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(Value::Table(b)), Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Robot `i`'s own scenario table: the file's `base` (without `robots` and
/// `coordination`) with the element `entry` applied.
pub fn robot_table(
    c: &Checker<'_>,
    base: &Table,
    i: usize,
    entry: &Table,
) -> Result<Table, ConfigError> {
    let mut t = base.clone();
    t.remove("robots");
    t.remove("coordination");
    let key = |k: &str| format!("robots[{i}].{k}");
    for (k, v) in entry {
        match (k.as_str(), v) {
            ("name" | "slot", _) => {}
            ("asset", Value::String(_)) => {
                let robot = t
                    .entry("robot")
                    .or_insert_with(|| Value::Table(Table::new()));
                if let Value::Table(r) = robot {
                    r.insert("asset".into(), v.clone());
                }
            }
            ("initial" | "path", Value::Table(_)) | ("seed", Value::Integer(_)) => {
                t.insert(k.clone(), v.clone());
            }
            ("controller" | "sensor", Value::Table(o)) => {
                let b = t
                    .entry(k.clone())
                    .or_insert_with(|| Value::Table(Table::new()));
                if let Value::Table(b) = b {
                    merge(b, o);
                }
            }
            ("asset", _) => return Err(c.err(&key(k), "must be the asset file's path, a string")),
            ("seed", _) => return Err(c.err(&key(k), "must be a whole number >= 0")),
            ("initial" | "path" | "controller" | "sensor", _) => {
                return Err(c.err(&key(k), "must be a table"));
            }
            _ => {
                return Err(c.err(&key(k), format!("unknown key: a robot takes {ROBOT_KEYS}")));
            }
        }
    }
    if let Some(slot) = entry.get("slot") {
        if entry.contains_key("path") {
            return Err(c.err(
                &key("slot"),
                "a robot has its own [path] or a slot on the shared one, not both",
            ));
        }
        let shared = base.get("path").and_then(Value::as_table).ok_or_else(|| {
            c.err(
                &key("slot"),
                "a formation slot needs the shared [path] of the file",
            )
        })?;
        let own = slot_path(c, &key("slot"), shared, slot)?;
        t.insert("path".into(), Value::Table(own));
    }
    Ok(t)
}

/// A number of `t` under `k`, checked against the registry as `reg`.
fn number(c: &Checker<'_>, t: &Table, k: &str, shown: &str, reg: &str) -> Result<f64, ConfigError> {
    let v = match t.get(k) {
        None => 0.0,
        Some(Value::Float(x)) => *x,
        Some(Value::Integer(n)) => *n as f64,
        Some(_) => return Err(c.err(shown, "must be a number")),
    };
    c.param_as(shown, reg, v)
}

/// A pair `[x, y]` of `t` under `k` (missing: the origin).
fn pair(c: &Checker<'_>, t: &Table, k: &str, shown: &str) -> Result<[f64; 2], ConfigError> {
    let Some(v) = t.get(k) else {
        return Ok([0.0, 0.0]);
    };
    let xs: Option<Vec<f64>> = v.as_array().map(|a| {
        a.iter()
            .filter_map(|x| x.as_float().or(x.as_integer().map(|n| n as f64)))
            .collect()
    });
    match xs {
        Some(xs) if xs.len() == 2 && xs.iter().all(|x| x.is_finite()) => Ok([xs[0], xs[1]]),
        _ => Err(c.err(shown, "must be two finite numbers [x, y]")),
    }
}

/// The shared path moved to a formation slot (`key` names the slot).
fn slot_path(
    c: &Checker<'_>,
    key: &str,
    shared: &Table,
    slot: &Value,
) -> Result<Table, ConfigError> {
    let Some(slot) = slot.as_table() else {
        return Err(c.err(key, "must be a table { offset = …, shift = … } in metres"));
    };
    if let Some(k) = slot
        .keys()
        .find(|k| !["offset", "shift"].contains(&k.as_str()))
    {
        return Err(c.err(
            &format!("{key}.{k}"),
            "unknown key: a slot takes offset and shift",
        ));
    }
    let offset = number(
        c,
        slot,
        "offset",
        &format!("{key}.offset"),
        "robots.slot.offset",
    )?;
    let shift = number(
        c,
        slot,
        "shift",
        &format!("{key}.shift"),
        "robots.slot.shift",
    )?;
    let kind = shared.get("kind").and_then(Value::as_str).unwrap_or("");
    let mut own = Table::new();
    match kind {
        "line" => {
            let [x, y] = pair(c, shared, "start", "path.start")?;
            let h = number(c, shared, "heading", "path.heading", "path.heading")?;
            let (s, co) = h.sin_cos();
            // Ahead by `shift` along (cos h, sin h), left by `offset` along (−sin h, cos h).
            own.insert("kind".into(), "line".into());
            own.insert(
                "start".into(),
                Value::Array(vec![
                    (x + shift * co - offset * s).into(),
                    (y + shift * s + offset * co).into(),
                ]),
            );
            own.insert("heading".into(), h.into());
        }
        "circle" => {
            let r = number(c, shared, "radius", "path.radius", "path.radius")?;
            // Counter-clockwise: the left is the inside.
            let radius = r - offset;
            if radius <= 0.0 {
                return Err(c.err(
                    &format!("{key}.offset"),
                    format!("an offset of {offset} m to the left of a circle of radius {r} m leaves no circle (radius {radius} m)"),
                ));
            }
            let center = pair(c, shared, "center", "path.center")?;
            own.insert("kind".into(), "ellipse".into());
            own.insert("a".into(), radius.into());
            own.insert("b".into(), radius.into());
            own.insert(
                "center".into(),
                Value::Array(vec![center[0].into(), center[1].into()]),
            );
            own.insert("rotation".into(), (shift / r).into());
        }
        other => {
            return Err(c.err(
                key,
                format!("a formation slot needs a shared path of kind \"line\" or \"circle\", got \"{other}\"; give this robot its own [path]"),
            ));
        }
    }
    Ok(own)
}

/// `[coordination]` of `table`, checked (absent: [`CoordinationSpec::default`]).
pub fn coordination(c: &Checker<'_>, table: &Table) -> Result<CoordinationSpec, ConfigError> {
    let mut spec = CoordinationSpec::default();
    let Some(v) = table.get("coordination") else {
        return Ok(spec);
    };
    let Some(t) = v.as_table() else {
        return Err(c.err("coordination", "must be a table"));
    };
    for k in t.keys() {
        if !["graph", "k_c", "placement", "links"].contains(&k.as_str()) {
            return Err(c.err(
                &format!("coordination.{k}"),
                "unknown key: [coordination] takes graph, k_c, placement and [coordination.links]",
            ));
        }
    }
    if let Some(g) = t.get("graph") {
        spec.graph = graph(c, g)?;
    }
    spec.k_c = number(c, t, "k_c", "coordination.k_c", "coordination.k_c")?;
    check_gain(c, "coordination.k_c", spec.k_c)?;
    if let Some(p) = t.get("placement") {
        spec.placement = DelayPlacement::ALL
            .into_iter()
            .find(|d| Some(d.name()) == p.as_str())
            .ok_or_else(|| {
                c.err(
                    "coordination.placement",
                    "one of \"neighbours_delayed\", \"both_delayed\", \"predicted\"",
                )
            })?;
    }
    if let Some(l) = t.get("links") {
        spec.links = links(c, l)?;
    }
    spec.links.validate(c, "coordination.links")?;
    Ok(spec)
}

/// `coordination.graph`: a name, or one list of neighbours per robot.
fn graph(c: &Checker<'_>, v: &Value) -> Result<GraphSpec, ConfigError> {
    let key = "coordination.graph";
    let bad = || {
        c.err(
            key,
            "\"line\", \"ring\", \"complete\", or an adjacency list such as [[1], [0, 2], [1]] (robot indices from 0)",
        )
    };
    match v {
        Value::String(s) => match s.as_str() {
            "line" => Ok(GraphSpec::Line),
            "ring" => Ok(GraphSpec::Ring),
            "complete" => Ok(GraphSpec::Complete),
            _ => Err(bad()),
        },
        Value::Array(lists) => lists
            .iter()
            .map(|l| {
                l.as_array()
                    .ok_or_else(bad)?
                    .iter()
                    .map(|j| {
                        j.as_integer()
                            .and_then(|j| usize::try_from(j).ok())
                            .ok_or_else(bad)
                    })
                    .collect()
            })
            .collect::<Result<_, _>>()
            .map(GraphSpec::Adjacency),
        _ => Err(bad()),
    }
}

/// `[coordination.links]`.
fn links(c: &Checker<'_>, v: &Value) -> Result<LinkSpec, ConfigError> {
    let key = "coordination.links";
    let Some(t) = v.as_table() else {
        return Err(c.err(key, "must be a table"));
    };
    let known = ["rate", "delay", "drop_probability", "outages", "seed"];
    if let Some(k) = t.keys().find(|k| !known.contains(&k.as_str())) {
        return Err(c.err(
            &format!("{key}.{k}"),
            "unknown key: the links take rate, delay, drop_probability, outages and seed",
        ));
    }
    let num = |k: &str, default: f64| -> Result<f64, ConfigError> {
        let shown = format!("{key}.{k}");
        match t.get(k) {
            None => Ok(default),
            Some(Value::Float(x)) => c.param(&shown, *x),
            Some(Value::Integer(n)) => c.param(&shown, *n as f64),
            Some(_) => Err(c.err(&shown, "must be a number")),
        }
    };
    let seed = match t.get("seed") {
        None => 0,
        Some(Value::Integer(n)) if *n >= 0 => *n as u64,
        Some(_) => return Err(c.err(&format!("{key}.seed"), "must be a whole number >= 0")),
    };
    Ok(LinkSpec {
        rate_hz: num("rate", 50.0)?,
        delay_s: num("delay", 0.0)?,
        drop_probability: num("drop_probability", 0.0)?,
        outages: outages(c, t.get("outages"))?,
        seed,
    })
}

/// `coordination.links.outages`: a list of `[start, end]` in seconds.
fn outages(c: &Checker<'_>, v: Option<&Value>) -> Result<Vec<Outage>, ConfigError> {
    let key = "coordination.links.outages";
    let Some(v) = v else {
        return Ok(Vec::new());
    };
    let bad = || {
        c.err(
            key,
            "a list of windows [start, end] in seconds, e.g. [[3.0, 6.0]]",
        )
    };
    v.as_array()
        .ok_or_else(bad)?
        .iter()
        .map(|w| {
            let xs: Vec<f64> = w
                .as_array()
                .ok_or_else(bad)?
                .iter()
                .map(|x| {
                    x.as_float()
                        .or(x.as_integer().map(|n| n as f64))
                        .ok_or_else(bad)
                })
                .collect::<Result<_, _>>()?;
            match xs[..] {
                [start, end] => Ok(Outage { start, end }),
                _ => Err(bad()),
            }
        })
        .collect()
}

/// Whether `path` names a fleet file (its table has `[[robots]]`); a file
/// that cannot be read or parsed is not one (its loader then says why).
pub fn file_is_fleet(path: &FsPath) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| t.parse::<Table>().ok())
        .is_some_and(|t| is_fleet(&t))
}
