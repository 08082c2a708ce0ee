//! Errors that name where bad input came from.

use std::path::{Path, PathBuf};

/// A configuration problem: which file, which key, and why.
///
/// Every user-facing input (scenario, robot asset, command-line override) is
/// validated into one of these rather than panicking or running silently
/// wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: `{key}`: {reason}", file.display())]
pub struct ConfigError {
    /// The file the value came from (or a pseudo-name such as `<command line>`).
    pub file: PathBuf,
    /// The dotted key, e.g. `controller.gains.k1`.
    pub key: String,
    /// What is wrong with it.
    pub reason: String,
}

impl ConfigError {
    /// The error; numbers in `reason` printed with hundreds of digits are
    /// rewritten in scientific notation (see [`readable_numbers`]).
    pub fn new(file: impl AsRef<Path>, key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            file: file.as_ref().to_path_buf(),
            key: key.into(),
            reason: readable_numbers(&reason.into()),
        }
    }
}

/// A value that is valid but implausible for a small robot (a typo, or the
/// wrong unit): the run goes on, and the command line prints the warning.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigWarning {
    pub file: PathBuf,
    pub key: String,
    pub reason: String,
}

impl std::fmt::Display for ConfigWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: `{}`: {}",
            self.file.display(),
            self.key,
            readable_numbers(&self.reason)
        )
    }
}

/// `text` with every decimal number of more than 15 digits (what `{}` makes
/// of 1e300 or 1e-300) rewritten by [`fmt_value`]: one place for every
/// message, whichever format string produced it.
pub fn readable_numbers(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let mut copied = 0;
    while i < b.len() {
        if b[i].is_ascii_digit()
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'))
        {
            let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            let mut digits = 0;
            let mut dot = false;
            while j < b.len()
                && (b[j].is_ascii_digit()
                    || (b[j] == b'.' && !dot && j + 1 < b.len() && b[j + 1].is_ascii_digit()))
            {
                if b[j] == b'.' {
                    dot = true;
                } else {
                    digits += 1;
                }
                j += 1;
            }
            let next_is_word = j < b.len() && (b[j].is_ascii_alphabetic() || b[j] == b'_');
            if digits > 15
                && !next_is_word
                && let Ok(v) = text[start..j].parse::<f64>()
            {
                out.push_str(&text[copied..start]);
                out.push_str(&fmt_value(v));
                copied = j;
            }
            i = j;
        } else {
            i += 1;
        }
    }
    out.push_str(&text[copied..]);
    out
}

/// Field-level validation helpers that produce [`ConfigError`]s for one file.
#[derive(Debug, Clone)]
pub struct Checker<'a> {
    pub file: &'a Path,
}

impl<'a> Checker<'a> {
    pub fn new(file: &'a Path) -> Self {
        Self { file }
    }

    pub fn err(&self, key: &str, reason: impl Into<String>) -> ConfigError {
        ConfigError::new(self.file, key, reason)
    }

    /// Push a warning if `v` is above `limit` (in `unit`): "{v} {unit} is {what} (above {limit} {unit})".
    pub fn above(
        &self,
        out: &mut Vec<ConfigWarning>,
        key: &str,
        v: f64,
        limit: f64,
        unit: &str,
        what: &str,
    ) {
        if v > limit {
            let u = if unit.is_empty() {
                String::new()
            } else {
                format!(" {unit}")
            };
            out.push(ConfigWarning {
                file: self.file.to_path_buf(),
                key: key.to_string(),
                reason: format!(
                    "{}{u} is {what} (above {}{u}); the run goes on with it",
                    fmt_value(v),
                    fmt_value(limit)
                ),
            });
        }
    }

    pub fn finite(&self, key: &str, v: f64) -> Result<f64, ConfigError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(
                key,
                format!("must be a finite number, got {}", fmt_value(v)),
            ))
        }
    }

    pub fn positive(&self, key: &str, v: f64) -> Result<f64, ConfigError> {
        self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be > 0, got {}", fmt_value(v))))
        }
    }

    pub fn non_negative(&self, key: &str, v: f64) -> Result<f64, ConfigError> {
        self.finite(key, v)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be >= 0, got {}", fmt_value(v))))
        }
    }
}

/// Parse a TOML document into `T`, turning serde's message into a
/// [`ConfigError`] that names the file and the offending key.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    file: &Path,
    text: &str,
) -> Result<T, ConfigError> {
    let text = checked_text(file, text)?;
    toml::from_str(text).map_err(|e| {
        let key = toml_error_key(text, &e);
        ConfigError::new(file, key, plain_words(e.message().trim()))
    })
}

/// Deserialize `T` from a parsed TOML table (a document's, no text round
/// trip). A type error is placed on its key as [`parse_toml`] places it: by
/// the file's `text` when the table is the file as read, else by the table
/// written out again. Both readings take the same values, so only the
/// error's key depends on which is used.
pub fn from_table<T: serde::de::DeserializeOwned>(
    file: &Path,
    table: &toml::Table,
    text: Option<&str>,
) -> Result<T, ConfigError> {
    match T::deserialize(toml::Value::Table(table.clone())) {
        Ok(v) => Ok(v),
        Err(e) => {
            let written;
            let text = match text {
                Some(t) => t,
                None => {
                    written = toml::to_string(table).unwrap_or_default();
                    &written
                }
            };
            // The text fails the same way; it places the error on its line.
            match parse_toml::<T>(file, text) {
                Err(placed) => Err(placed),
                Ok(_) => Err(ConfigError::new(
                    file,
                    "<document>",
                    plain_words(e.message().trim()),
                )),
            }
        }
    }
}

/// Text as a reader sees it: a leading UTF-8 byte-order mark (which editors
/// on Windows write, and which shows as nothing) dropped, and a NUL byte (a
/// binary or truncated file) refused by its line.
pub fn checked_text<'t>(file: &Path, text: &'t str) -> Result<&'t str, ConfigError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if let Some(at) = text.find('\0') {
        let line = text[..at].matches('\n').count() + 1;
        return Err(ConfigError::new(
            file,
            "<file>",
            format!("line {line} contains a NUL byte (\\0): not a text file"),
        ));
    }
    Ok(text)
}

/// A number as a person reads it: plain digits in the everyday range, and
/// scientific notation past 1e6 or below 1e-4, where `{}` would print
/// hundreds of digits (`1e300`, not a 301-digit integer).
pub fn fmt_value(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// serde's messages in a roboticist's words: `invalid type: integer `-1`,
/// expected u64` becomes "must be a whole number ≥ 0, got -1", and no Rust
/// type name (u32, f64, struct …) is left. Other messages pass unchanged.
pub fn plain_words(message: &str) -> String {
    let (rest, _kind) = if let Some(r) = message.strip_prefix("invalid type: ") {
        (r, "type")
    } else if let Some(r) = message.strip_prefix("invalid value: ") {
        (r, "value")
    } else if let Some(r) = message.strip_prefix("invalid length ") {
        // `invalid length 4, expected an array of length 2`
        let (n, exp) = r.split_once(", expected ").unwrap_or((r, ""));
        let n = n.trim();
        let plural = if n == "1" { "" } else { "s" };
        return format!("must be {}, got {n} value{plural}", expected_words(exp));
    } else {
        return rename_types(message);
    };
    let Some((got, exp)) = rest.rsplit_once(", expected ") else {
        return rename_types(message);
    };
    format!("must be {}, got {}", expected_words(exp), got_words(got))
}

/// What serde expected, in words.
fn expected_words(exp: &str) -> String {
    let exp = exp.trim();
    let whole = |sign: &str| format!("a whole number{sign}");
    match exp {
        "u8" | "u16" | "u32" | "u64" | "u128" | "usize" => whole(" ≥ 0"),
        "i8" | "i16" | "i32" | "i64" | "i128" | "isize" => whole(""),
        "f32" | "f64" => "a number".into(),
        "a boolean" => "true or false".into(),
        "a string" | "a borrowed string" => "text in quotes".into(),
        "a sequence" => "a list".into(),
        "a map" => "a table".into(),
        "a character" | "char" => "a single character".into(),
        _ => {
            if let Some(n) = exp
                .strip_prefix("an array of length ")
                .or_else(|| exp.strip_prefix("a tuple of size "))
            {
                return format!("a list of {n} values");
            }
            if exp.starts_with("struct ") || exp.starts_with("a struct") {
                return "a table".into();
            }
            if let Some(v) = exp.strip_prefix("enum ") {
                return format!("one of the names of {}", v.to_lowercase());
            }
            if exp.starts_with("option") || exp == "unit" {
                return "a value".into();
            }
            rename_types(exp)
        }
    }
}

/// The value serde got, in words: `integer `-1`` → `-1`, `sequence` → `a list`.
fn got_words(got: &str) -> String {
    let got = got.trim();
    let quoted = |s: &str| {
        s.split_once('`')
            .and_then(|(_, r)| r.rsplit_once('`'))
            .map(|(v, _)| v.to_string())
    };
    if let Some(r) = got.strip_prefix("floating point ") {
        let v = quoted(r).unwrap_or_else(|| r.to_string());
        return match v.parse::<f64>() {
            Ok(x) => fmt_value(x),
            Err(_) => v,
        };
    }
    if let Some(r) = got
        .strip_prefix("integer ")
        .or_else(|| got.strip_prefix("boolean "))
    {
        return quoted(r).unwrap_or_else(|| r.to_string());
    }
    if let Some(r) = got.strip_prefix("string ") {
        return r.to_string();
    }
    match got {
        "sequence" => "a list".into(),
        "map" => "a table".into(),
        "unit value" => "nothing".into(),
        "option" => "a value".into(),
        other => rename_types(other),
    }
}

/// Rust type names anywhere in a message, replaced by words.
fn rename_types(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        let w = match word.as_str() {
            "u8" | "u16" | "u32" | "u64" | "u128" | "usize" => "a whole number ≥ 0",
            "i8" | "i16" | "i32" | "i64" | "i128" | "isize" => "a whole number",
            "f32" | "f64" => "a number",
            "struct" => "table",
            other => other,
        };
        out.push_str(w);
        word.clear();
    };
    for ch in message.chars() {
        if ch.is_ascii_alphanumeric() || ch == '_' {
            word.push(ch);
        } else {
            flush(&mut word, &mut out);
            out.push(ch);
        }
    }
    flush(&mut word, &mut out);
    out
}

/// Best effort at the dotted key a TOML error points to: the `[table]` header
/// above the error span and the `key =` on the span's line.
fn toml_error_key(text: &str, e: &toml::de::Error) -> String {
    let Some(span) = e.span() else {
        return "<document>".into();
    };
    let before = &text[..span.start.min(text.len())];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    let line = text[line_start..line_end].trim();
    // An array of tables (`[[arena.obstacles]]`) is named with its element's
    // index, counting that header's occurrences up to the error.
    let header = |l: &str, upto: &str| {
        let name = l.trim_matches(|c| c == '[' || c == ']').trim().to_string();
        if l.starts_with("[[") {
            let n = upto
                .lines()
                .filter(|x| {
                    let x = x.trim();
                    x.starts_with("[[") && x.trim_matches(|c| c == '[' || c == ']').trim() == name
                })
                .count();
            format!("{name}[{}]", n.saturating_sub(1))
        } else {
            name
        }
    };
    let mut table = String::new();
    let head = &before[..line_start];
    for (i, l) in head
        .lines()
        .enumerate()
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
    {
        let l = l.trim();
        if l.starts_with('[') {
            let upto: String = head.lines().take(i + 1).collect::<Vec<_>>().join("\n");
            table = header(l, &upto);
            break;
        }
    }
    let key = if line.starts_with('[') {
        header(line, &text[..line_end])
    } else if let Some((k, _)) = line.split_once('=') {
        let k = k.trim().trim_matches('"').to_string();
        if table.is_empty() {
            k
        } else {
            format!("{table}.{k}")
        }
    } else {
        table.clone()
    };
    if key.is_empty() {
        "<document>".into()
    } else {
        key
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serde_type_messages_become_words() {
        assert_eq!(
            plain_words("invalid value: integer `-1`, expected u64"),
            "must be a whole number ≥ 0, got -1"
        );
        assert_eq!(
            plain_words("invalid type: floating point `1e300`, expected u32"),
            "must be a whole number ≥ 0, got 1e300"
        );
        assert_eq!(
            plain_words("invalid type: string \"x\", expected f64"),
            "must be a number, got \"x\""
        );
        assert_eq!(
            plain_words("invalid type: integer `3`, expected a boolean"),
            "must be true or false, got 3"
        );
        assert_eq!(
            plain_words("invalid type: integer `3`, expected struct Initial"),
            "must be a table, got 3"
        );
        assert_eq!(
            plain_words("invalid length 4, expected an array of length 2"),
            "must be a list of 2 values, got 4 values"
        );
        assert_eq!(plain_words("missing field `x`"), "missing field `x`");
    }

    #[test]
    fn long_numbers_are_printed_in_scientific_notation() {
        let huge = format!("{} s is more than a second", 1e308);
        assert_eq!(readable_numbers(&huge), "1e308 s is more than a second");
        let tiny = format!("t = {} s follows t = 0.2 s", -1e-300);
        assert_eq!(readable_numbers(&tiny), "t = -1e-300 s follows t = 0.2 s");
        // Short numbers, and digits inside words (u64, rate_hz2), stay.
        let plain = "0.16 m at line 12 of x86_64 9223372";
        assert_eq!(readable_numbers(plain), plain);
        assert_eq!(fmt_value(0.25), "0.25");
        assert_eq!(fmt_value(1e-5), "1e-5");
        assert_eq!(fmt_value(0.0), "0");
    }

    #[test]
    fn a_bom_is_dropped_and_a_nul_named_by_line() {
        let f = Path::new("x.toml");
        assert_eq!(checked_text(f, "\u{feff}a = 1").unwrap(), "a = 1");
        let e = checked_text(f, "a = 1\nb = \0").unwrap_err();
        assert!(e.reason.starts_with("line 2 contains a NUL byte"), "{e}");
    }
}
