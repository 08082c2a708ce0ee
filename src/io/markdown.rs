//! Generated tables between marker comments in a Markdown file (the
//! validation table of docs/validation.md and the comparison table of
//! docs/controllers.md).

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
