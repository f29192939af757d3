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
    /// The output directory.
    #[error("output directory {path}: {message}")]
    Output {
        /// The directory.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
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

    /// A deserialisation error (unknown key, wrong type), with its key path and line.
    pub fn schema(path: &Path, text: &str, e: serde_path_to_error::Error<toml::de::Error>) -> Self {
        let mut key = e.path().to_string();
        let inner = e.into_inner();
        let mut message = inner.message().trim().to_string();
        if let Some((unknown, expected)) = parse_unknown_field(&message) {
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

/// Parses serde's "unknown field `x`, expected one of `a`, `b`" (or "expected `a`").
fn parse_unknown_field(message: &str) -> Option<(String, Vec<String>)> {
    let rest = message.strip_prefix("unknown field `")?;
    let (unknown, rest) = rest.split_once('`')?;
    let expected = rest
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    Some((unknown.to_string(), expected))
}

/// The known key closest to `unknown` by edit distance, if it is plausibly a typo.
fn nearest(unknown: &str, known: &[String]) -> Option<String> {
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

/// The 1-based line on which the dotted `key` (e.g. `controller.eps`, `uncertainty.dJ[2]`)
/// is set in `text`, by scanning table headers and `key =` lines.
pub fn find_key_line(text: &str, key: &str) -> Option<usize> {
    let key = key.split('[').next().unwrap_or(key);
    let (table, leaf) = match key.rsplit_once('.') {
        Some((t, l)) => (t, l),
        None => ("", key),
    };
    let mut current = String::new();
    let mut header_line = None;
    for (n, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(h) = line.strip_prefix('[') {
            current = h.trim_end_matches(']').trim().to_string();
            if current == key {
                header_line = Some(n + 1);
            }
            continue;
        }
        let Some((k, _)) = line.split_once('=') else {
            continue;
        };
        let k = k.trim().trim_matches('"');
        if current == table && k == leaf {
            return Some(n + 1);
        }
        // Dotted keys at the top level: `controller.eps = 0.02`.
        if current.is_empty() && k == key {
            return Some(n + 1);
        }
    }
    header_line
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
        assert_eq!(find_key_line(text, "integrator.t_end"), None);
    }

    #[test]
    fn typos_get_a_suggestion() {
        let known: Vec<String> = ["eps", "omega0", "c0"].map(String::from).to_vec();
        assert_eq!(nearest("epss", &known).as_deref(), Some("eps"));
        assert_eq!(nearest("zzzzzzzz", &known), None);
        let (u, e) =
            parse_unknown_field("unknown field `epss`, expected one of `eps`, `c0`").unwrap();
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
