//! Generated tables between marker comments in a Markdown file (the
//! validation table of docs/validation.md, the comparison table of
//! docs/controllers.md and the registry's table of ranges in
//! docs/scenarios.md, [`registry_table`]).

use crate::error::fmt_value;
use crate::model::registry::{Home, PARAMS};

/// Byte range of what lies between `begin` and `end` in `text`.
fn range(text: &str, begin: &str, end: &str) -> anyhow::Result<std::ops::Range<usize>> {
    let a = text
        .find(begin)
        .ok_or_else(|| anyhow::anyhow!("no `{begin}` marker"))?
        + begin.len();
    let b = text[a..]
        .find(end)
        .ok_or_else(|| anyhow::anyhow!("no `{end}` marker"))?
        + a;
    Ok(a..b)
}

/// What lies between the markers, trimmed.
pub fn between<'t>(text: &'t str, begin: &str, end: &str) -> anyhow::Result<&'t str> {
    Ok(text[range(text, begin, end)?].trim())
}

/// `text` with what lies between the markers replaced by `table`.
pub fn replace_between(text: &str, begin: &str, end: &str, table: &str) -> anyhow::Result<String> {
    let r = range(text, begin, end)?;
    Ok(format!(
        "{}\n\n{}\n\n{}",
        &text[..r.start],
        table.trim(),
        &text[r.end..]
    ))
}

/// Marker lines around the generated table of ranges in `docs/scenarios.md`.
pub const REGISTRY_TABLE_BEGIN: &str =
    "<!-- registry-table:begin (generated: garcia_twin::io::markdown::registry_table) -->";
/// See [`REGISTRY_TABLE_BEGIN`].
pub const REGISTRY_TABLE_END: &str = "<!-- registry-table:end -->";

/// The parameter registry as the docs print it: one row per key, with the range outside
/// which a value is refused and the one outside which it is warned about.
pub fn registry_table() -> String {
    let mut out = String::from(
        "| key | file | unit | error outside | warning outside | meaning |\n|---|---|---|---|---|---|\n",
    );
    for p in PARAMS {
        let warn = match p.plausible {
            Some((lo, hi, _)) => format!("[{}, {}]", fmt_value(lo), fmt_value(hi)),
            None => "–".into(),
        };
        let whole = if p.integer { ", whole" } else { "" };
        out += &format!(
            "| `{}` | {} | {} | {}{whole} | {warn} | {} |\n",
            p.key,
            match p.home {
                Home::Asset => "asset",
                Home::Scenario => "scenario",
            },
            if p.unit.is_empty() { "–" } else { p.unit },
            p.range_text(),
            p.doc
        );
    }
    out
}

/// Marker lines around the generated table of the shipped assets' values in `docs/scenarios.md`.
pub const ASSET_TABLE_BEGIN: &str =
    "<!-- asset-table:begin (generated: garcia_twin::io::markdown::asset_table) -->";
/// See [`ASSET_TABLE_BEGIN`].
pub const ASSET_TABLE_END: &str = "<!-- asset-table:end -->";

/// The assets' numeric values as the docs print them: one row per asset
/// key of the registry that one of `robots` sets, one column per robot,
/// each cell `value ± σ` (the σ its provenance states, `± ?` where it
/// states none; `–` where the robot leaves the key unset).
pub fn asset_table(robots: &[crate::model::robot::Robot]) -> String {
    let mut out = String::from("| key | unit |");
    for r in robots {
        out += &format!(" {} |", r.name);
    }
    out += &format!("\n|---|---|{}\n", "---|".repeat(robots.len()));
    for p in PARAMS.iter().filter(|p| p.home == Home::Asset) {
        if robots.iter().all(|r| r.value(p.key).is_none()) {
            continue;
        }
        let unit = if p.unit.is_empty() { "–" } else { p.unit };
        out += &format!("| `{}` | {unit} |", p.key);
        for r in robots {
            let set = r.values().iter().any(|(k, _)| *k == p.key);
            out += &match (set, r.value(p.key), r.uncertainty(p.key)) {
                (true, Some(v), Some(s)) => format!(" {} ± {} |", fmt_value(v), fmt_value(s)),
                (true, Some(v), None) => format!(" {} ± ? |", fmt_value(v)),
                _ => " – |".to_string(),
            };
        }
        out += "\n";
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_only_between_the_markers() {
        let text = "intro\n<!-- a -->\nold\n<!-- b -->\nrest\n";
        let new = replace_between(text, "<!-- a -->", "<!-- b -->", "| new |").unwrap();
        assert_eq!(new, "intro\n<!-- a -->\n\n| new |\n\n<!-- b -->\nrest\n");
        assert_eq!(
            between(&new, "<!-- a -->", "<!-- b -->").unwrap(),
            "| new |"
        );
        assert!(between(text, "<!-- x -->", "<!-- b -->").is_err());
    }
}
