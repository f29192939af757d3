//! Errors of the runner, with the exit codes documented in `--help` and the README:
//! 0 success, 2 bad input, 3 numerical failure, 1 anything else.

use std::path::{Path, PathBuf};

/// Exit code for bad input (scenario, arguments, output directory).
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code for a numerical failure of the simulation.
pub const EXIT_NUMERICAL: i32 = 3;
/// Exit code for anything else (I/O while writing, interrupted).
pub const EXIT_OTHER: i32 = 1;

/// Bad input: every variant names the file, the key and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    /// A file could not be read.
    #[error("{path}: cannot read: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        message: String,
    },
    /// TOML syntax.
    #[error("{path}:{line}:{column}: TOML syntax error: {message}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the parser says.
        message: String,
    },
    /// Unknown key or wrong type.
    #[error("{path}{}: `{key}`: {message}", line_suffix(*line))]
    Schema {
        /// The file.
        path: PathBuf,
        /// Dotted key path.
        key: String,
        /// 1-based line, when the key is in the file.
        line: Option<usize>,
        /// What is wrong (with a suggestion for unknown keys).
        message: String,
    },
    /// A value out of range.
    #[error("{path}{}: `{key}` = {value} is invalid: expected {expected}", line_suffix(*line))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Dotted key path.
        key: String,
        /// 1-based line, when the key is in the file.
        line: Option<usize>,
        /// The bad value.
        value: String,
        /// What is admissible.
        expected: String,
    },
    /// A problem with what a key names (the replay file, the output directory).
    #[error("{path}{}: `{key}`: {source}", line_suffix(*line))]
    Key {
        /// The scenario file.
        path: PathBuf,
        /// Dotted key path, e.g. `disturbance.file`.
        key: String,
        /// 1-based line, when the key is in the file.
        line: Option<usize>,
        /// What is wrong with the named file or directory.
        source: Box<InputError>,
    },
    /// An error in a key whose value came from `--set` (the file's line does not apply).
    #[error("--set {arg}: {source}")]
    FromSet {
        /// The `--set` argument, `KEY=VALUE`.
        arg: String,
        /// The error, without a line.
        source: Box<InputError>,
    },
    /// A `--set` argument.
    #[error("--set {arg}: {message}")]
    Override {
        /// The argument.
        arg: String,
        /// What is wrong.
        message: String,
    },
    /// A command-line argument.
    #[error("{name} = {value} is invalid: expected {expected}")]
    Argument {
        /// The argument's name.
        name: String,
        /// Its value.
        value: String,
        /// What is admissible.
        expected: String,
    },
    /// A file a key names is not what it should be (a URDF, a trajectory table).
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong (element, line, value).
        message: String,
    },
    /// The output directory.
    #[error("output directory {path}: {message}")]
    Output {
        /// The directory.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// A number as errors show it: shortest round-trip form, with an exponent for large and
/// small magnitudes (`5e-6`, `1e300`, `NaN`, `inf`), never 300 digits.
pub fn fmt_num(x: f64) -> String {
    format!("{x:?}")
}

fn line_suffix(line: Option<usize>) -> String {
    line.map(|l| format!(":{l}")).unwrap_or_default()
}

impl InputError {
    /// A read error.
    pub fn io(path: &Path, e: &std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }

    /// A TOML syntax error, located.
    pub fn syntax(path: &Path, text: &str, e: &toml::de::Error) -> Self {
        let offset = e.span().map_or(0, |s| s.start);
        let (line, column) = line_col(text, offset);
        Self::Syntax {
            path: path.to_path_buf(),
            line,
            column,
            message: e.message().trim().to_string(),
        }
    }

    /// A deserialisation error (unknown key, wrong type) in the section `section` (`""`: at
    /// the top of the file), with its key path and line. In `[controller]`, `kind` is among
    /// the known keys (the loader reads it before the rest).
    pub fn schema(
        path: &Path,
        text: &str,
        section: &str,
        e: serde_path_to_error::Error<toml::de::Error>,
    ) -> Self {
        let mut key = prefixed(section, &e.path().to_string());
        let inner = e.into_inner();
        let mut message = inner.message().trim().to_string();
        if let Some((unknown, mut expected)) = parse_unknown(&message, "unknown field `") {
            if section == "controller" {
                expected.insert(0, "kind".to_string());
            }
            if key == "." || key.is_empty() {
                key = unknown.clone();
            } else if !key.ends_with(&unknown) {
                key = format!("{key}.{unknown}");
            }
            if let Some(best) = nearest(&unknown, &expected) {
                message = format!(
                    "unknown key `{unknown}`; did you mean `{best}`? (known keys: {})",
                    expected.join(", ")
                );
            } else {
                message = format!(
                    "unknown key `{unknown}` (known keys: {})",
                    expected.join(", ")
                );
            }
        }
        if let Some((unknown, expected)) = parse_unknown(&message, "unknown variant `")
            && let Some(best) = nearest(&unknown, &expected)
        {
            message = format!("{message}; did you mean `{best}`?");
        }
        Self::Schema {
            path: path.to_path_buf(),
            line: find_key_line(text, &key),
            key,
            message,
        }
    }

    /// A range error on `key`.
    pub fn invalid(path: &Path, text: &str, key: &str, value: &str, expected: &str) -> Self {
        Self::Invalid {
            path: path.to_path_buf(),
            key: key.to_string(),
            line: find_key_line(text, key),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }
}

/// `(line, column)`, 1-based, of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Parses serde's "unknown field `x`, expected one of `a`, `b`" (or "expected `a`"), and
/// likewise "unknown variant `x`, …", given the prefix up to the first backquote.
fn parse_unknown(message: &str, prefix: &str) -> Option<(String, Vec<String>)> {
    let rest = message.strip_prefix(prefix)?;
    let (unknown, rest) = rest.split_once('`')?;
    let expected = rest
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    Some((unknown.to_string(), expected))
}

/// The key path `path` of a deserialisation inside the section `section` (`""`: the file),
/// from the file's top: `controller` + `eps` → `controller.eps`.
pub fn prefixed(section: &str, path: &str) -> String {
    match (section, path) {
        ("", p) => p.to_string(),
        (s, "." | "") => s.to_string(),
        (s, p) => format!("{s}.{p}"),
    }
}

/// The known key closest to `unknown` by edit distance, if it is plausibly a typo.
pub fn nearest(unknown: &str, known: &[String]) -> Option<String> {
    known
        .iter()
        .map(|k| (levenshtein(unknown, k), k))
        .filter(|(d, k)| *d <= 2.max(k.len() / 3))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k.clone())
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// One step of a key path: a table key or an array index.
enum Segment<'a> {
    Key(&'a str),
    Index(usize),
}

/// Splits `controller.eps` or `uncertainty.dB[2][5]` into its segments; `None` if the path
/// is not of that form (e.g. a quoted key containing `.` or `[`).
fn segments(key: &str) -> Option<Vec<Segment<'_>>> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        if !name.is_empty() {
            out.push(Segment::Key(name));
        }
        while let Some(r) = rest.strip_prefix('[') {
            let (idx, after) = r.split_once(']')?;
            out.push(Segment::Index(idx.parse().ok()?));
            rest = after;
        }
        if !rest.is_empty() {
            return None;
        }
    }
    Some(out)
}

/// The 1-based line on which the dotted `key` (e.g. `controller.eps`, `uncertainty.dJ[2]`,
/// `uncertainty.dB[2][5]`) is set in `text`, from the spans of the TOML parser (so table
/// headers with comments, inline tables, dotted keys and multi-line arrays are all found).
/// If the key itself is absent, the line of its nearest enclosing table or array that is in
/// the file; `None` if not even the first segment is, or the text does not parse.
pub fn find_key_line(text: &str, key: &str) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text).ok()?;
    let root: &DeTable = doc.get_ref();
    let mut current: Option<&toml::Spanned<DeValue>> = None;
    let mut offset = None;
    for seg in segments(key)? {
        match seg {
            Segment::Key(k) => {
                let table = match current {
                    None => root,
                    Some(v) => match v.get_ref().as_table() {
                        Some(t) => t,
                        None => break,
                    },
                };
                let Some((name, value)) = table.get_key_value(k) else {
                    break;
                };
                offset = Some(name.span().start);
                current = Some(value);
            }
            Segment::Index(i) => {
                let Some(el) = current
                    .and_then(|v| v.get_ref().as_array())
                    .and_then(|a| a.get(i))
                else {
                    break;
                };
                offset = Some(el.span().start);
                current = Some(el);
            }
        }
    }
    offset.map(|o| line_col(text, o).0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_lines_are_found() {
        let text = "name = \"x\"\n[controller]\neps = 1\n\n[integrator]\ndt = 2\n";
        assert_eq!(find_key_line(text, "controller.eps"), Some(3));
        assert_eq!(find_key_line(text, "integrator.dt"), Some(6));
        assert_eq!(find_key_line(text, "name"), Some(1));
        // Absent: the enclosing table's header.
        assert_eq!(find_key_line(text, "integrator.t_end"), Some(5));
        assert_eq!(find_key_line(text, "output.dir"), None);
        let text = "controller = { eps = 2 }\n[plant]   # Section 4\nm0 = 1\n[uncertainty]\n\
                    dB = [\n  [1, 2],\n  [3, nan],\n]\n";
        assert_eq!(find_key_line(text, "controller.eps"), Some(1));
        assert_eq!(find_key_line(text, "plant.m0"), Some(3));
        assert_eq!(find_key_line(text, "uncertainty.dB"), Some(5));
        assert_eq!(find_key_line(text, "uncertainty.dB[1][1]"), Some(7));
        assert_eq!(find_key_line(text, "uncertainty.dB[7]"), Some(5));
        assert_eq!(find_key_line("a = [", "a"), None);
        assert_eq!(find_key_line(text, "a.\"b[x"), None);
    }

    #[test]
    fn typos_get_a_suggestion() {
        let known: Vec<String> = ["eps", "omega0", "c0"].map(String::from).to_vec();
        assert_eq!(nearest("epss", &known).as_deref(), Some("eps"));
        assert_eq!(nearest("zzzzzzzz", &known), None);
        let (u, e) = parse_unknown(
            "unknown field `epss`, expected one of `eps`, `c0`",
            "unknown field `",
        )
        .unwrap();
        assert_eq!(u, "epss");
        assert_eq!(e, vec!["eps", "c0"]);
    }
}

/// A failure of a command over a finished run directory (`report`, `animate`).
#[derive(Debug, Clone, PartialEq)]
pub enum RunDirError {
    /// Its files (or the options) are bad input.
    Read(String),
    /// Writing the result failed.
    Write(String),
}

impl RunDirError {
    /// The exit code: [`EXIT_BAD_INPUT`] for bad input, [`EXIT_OTHER`] for writing.
    pub fn code(&self) -> i32 {
        match self {
            Self::Read(_) => EXIT_BAD_INPUT,
            Self::Write(_) => EXIT_OTHER,
        }
    }

    /// The message.
    pub fn message(&self) -> &str {
        match self {
            Self::Read(m) | Self::Write(m) => m,
        }
    }
}
