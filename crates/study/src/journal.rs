//! A crash-safe journal of finished runs, so that a long sweep (`mc`, `tune`) killed by a
//! signal, the OOM killer or a preempted node loses only the runs in flight.
//!
//! `journal.jsonl` in the output directory is one line per record, each
//! `<CRC-32 of the JSON, 8 hex digits> <JSON>\n`. The first record is the header: the
//! command, the program that wrote it and the sweep's identity (the resolved scenario, run
//! count, shard, …) with its hash. Every further record is one finished run, written to the
//! operating system as soon as it finishes (a `kill -9` cannot lose it) and synced to disk at
//! least once a second and at the end (a power cut loses at most a second).
//!
//! Reading it back ([`Journal::resume`]) checks the header against the sweep the command
//! line describes and names the first field that differs; a torn or garbled *last* line (a
//! write the kill interrupted) is dropped and truncated away, while damage before the last
//! line, or a file that is not a journal, is an error: it is never silently mixed in.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use serde_json::{Map, Value, json};

use spacemanip_scenario::error::InputError;

/// The journal's file name in the output directory (the output policy's, which clears it
/// under `--force`).
pub const FILE_NAME: &str = spacemanip_report::output::JOURNAL_FILE;

/// The journal format this program writes and reads.
const FORMAT: u64 = 1;

/// The longest line a journal may hold (a Monte Carlo row with its ‖e‖ grid is ~12 kB).
const MAX_LINE: u64 = 16 << 20;

/// How often a journal with new records is synced to disk.
const SYNC_INTERVAL: Duration = Duration::from_secs(1);

/// The program that writes a journal: the package version and the build's source revision
/// (`build.rs`), since another program may compute other numbers.
pub fn program() -> String {
    format!(
        "spacemanip {} ({})",
        env!("CARGO_PKG_VERSION"),
        env!("SPACEMANIP_SOURCE_REVISION")
    )
}

/// What a sweep is: the fields that must all agree for a journal to be continued, in the
/// order a mismatch is reported. The program is always the last field.
#[derive(Debug, Clone)]
pub struct Identity {
    /// The command (`"mc"`, `"tune"`).
    pub command: &'static str,
    /// `(name, value)`: e.g. `("scenario", …)`, `("--runs", 200)`.
    pub fields: Vec<(&'static str, Value)>,
}

impl Identity {
    /// The identity of a sweep of `command` with `fields`, written by this program.
    pub fn new(command: &'static str, mut fields: Vec<(&'static str, Value)>) -> Self {
        fields.push(("program", json!(program())));
        Self { command, fields }
    }

    fn object(&self) -> Map<String, Value> {
        self.fields
            .iter()
            .map(|(k, v)| ((*k).to_string(), v.clone()))
            .collect()
    }

    /// FNV-1a (64 bit) of the identity's JSON: what the header stores to name the sweep.
    fn hash(&self) -> String {
        let text = Value::Object(self.object()).to_string();
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in text.bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        format!("{h:016x}")
    }

    fn header(&self) -> Value {
        json!({
            "journal": "spacemanip",
            "format": FORMAT,
            "command": self.command,
            "identity": Value::Object(self.object()),
            "hash": self.hash(),
        })
    }
}

/// One record as a journal line.
fn line(record: &Value) -> Vec<u8> {
    let text = record.to_string();
    let mut out = format!("{:08x} ", crc32fast::hash(text.as_bytes())).into_bytes();
    out.extend_from_slice(text.as_bytes());
    out.push(b'\n');
    out
}

/// The record of a line (without its `\n`), if its checksum and JSON are sound.
fn parse_line(bytes: &[u8]) -> Option<Value> {
    let text = std::str::from_utf8(bytes).ok()?;
    let (crc, json) = text.split_once(' ')?;
    if crc.len() != 8 || u32::from_str_radix(crc, 16).ok()? != crc32fast::hash(json.as_bytes()) {
        return None;
    }
    serde_json::from_str(json).ok()
}

/// The first place two JSON values differ, as a dotted key path with both values
/// (`integrator.t_end: 5 here, 25 in the journal`), or `None` if they are equal.
fn first_difference(here: &Value, there: &Value, path: &str) -> Option<String> {
    let at = |p: &str| {
        if p.is_empty() {
            "(the value)".to_string()
        } else {
            p.to_string()
        }
    };
    match (here, there) {
        (Value::Object(a), Value::Object(b)) => {
            let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            keys.into_iter().find_map(|k| {
                let sub = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match (a.get(k), b.get(k)) {
                    (Some(x), Some(y)) => first_difference(x, y, &sub),
                    (Some(x), None) => Some(format!("{sub}: {x} here, absent in the journal")),
                    (None, Some(y)) => Some(format!("{sub}: absent here, {y} in the journal")),
                    (None, None) => None,
                }
            })
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => a
            .iter()
            .zip(b)
            .enumerate()
            .find_map(|(i, (x, y))| first_difference(x, y, &format!("{path}[{i}]"))),
        _ if here == there => None,
        _ => Some(format!("{}: {here} here, {there} in the journal", at(path))),
    }
}

/// What a resumed journal held.
#[derive(Debug)]
pub struct Resumed {
    /// The run records, in the order they were written.
    pub records: Vec<Value>,
    /// The line dropped at the end (a write the kill interrupted), if any: its 1-based number.
    pub dropped_line: Option<usize>,
}

impl Resumed {
    /// What the user is told when a line was dropped from the journal in `dir` (said even
    /// under `--quiet`: the file was changed).
    pub fn dropped_note(&self, dir: &Path) -> Option<String> {
        self.dropped_line.map(|line| {
            format!(
                "{}: dropped line {line}, a record the interruption cut short",
                dir.join(FILE_NAME).display()
            )
        })
    }
}

struct State {
    file: File,
    unsynced: bool,
    error: Option<String>,
}

/// An open journal, appended to by any number of threads.
pub struct Journal {
    path: PathBuf,
    state: Arc<Mutex<State>>,
    stop: Option<mpsc::Sender<()>>,
    syncer: Option<JoinHandle<()>>,
}

impl Journal {
    /// Starts a new journal for `identity` in `dir` (replacing any).
    ///
    /// # Errors
    /// I/O, as a message with the path.
    pub fn create(dir: &Path, identity: &Identity) -> Result<Self, String> {
        let path = dir.join(FILE_NAME);
        let io = |e: std::io::Error| format!("{}: {e}", path.display());
        let mut file = File::create(&path).map_err(io)?;
        file.write_all(&line(&identity.header())).map_err(io)?;
        file.sync_data().map_err(io)?;
        Ok(Self::start(path, file))
    }

    /// Opens the journal in `dir` to continue the sweep `identity`: checks its header, reads
    /// its records, truncates a torn last line away and appends after the last sound one.
    /// `Ok(None)` if `dir` holds no journal.
    ///
    /// # Errors
    /// [`InputError::Output`] naming the journal for a file that is not a journal of this
    /// command, a journal of another sweep (naming the first field that differs, with both
    /// values), or damage before the last line; I/O errors.
    pub fn resume(dir: &Path, identity: &Identity) -> Result<Option<(Self, Resumed)>, InputError> {
        let path = dir.join(FILE_NAME);
        if !path.exists() {
            return Ok(None);
        }
        let bad = |message: String| InputError::Output {
            path: path.clone(),
            message,
        };
        let file = File::open(&path).map_err(|e| InputError::io(&path, &e))?;
        let mut reader = BufReader::new(file);
        let mut buf = Vec::new();
        let mut offset: u64 = 0;
        let mut records = Vec::new();
        let mut number = 0usize;
        let mut dropped_line = None;
        loop {
            buf.clear();
            let n = (&mut reader)
                .take(MAX_LINE + 1)
                .read_until(b'\n', &mut buf)
                .map_err(|e| InputError::io(&path, &e))?;
            if n == 0 {
                break;
            }
            number += 1;
            let complete = buf.last() == Some(&b'\n');
            let record = if complete {
                parse_line(&buf[..buf.len() - 1])
            } else {
                None
            };
            let at_end = reader
                .fill_buf()
                .map_err(|e| InputError::io(&path, &e))?
                .is_empty();
            let Some(record) = record else {
                if at_end && number > 1 && (buf.len() as u64) <= MAX_LINE {
                    dropped_line = Some(number);
                    break;
                }
                return Err(bad(if number == 1 {
                    "is not a spacemanip journal (its first line is not a sound header); \
                     remove it or pass --force to start afresh"
                        .into()
                } else {
                    format!(
                        "line {number} is damaged (bad checksum or JSON) and is not the last \
                         line: the journal is corrupt; pass --force to start afresh"
                    )
                }));
            };
            if number == 1 {
                check_header(&record, identity).map_err(&bad)?;
            } else {
                records.push(record);
            }
            offset += n as u64;
        }
        if number == 0 {
            return Err(bad(
                "is empty: not a spacemanip journal; pass --force to start afresh".into(),
            ));
        }
        let file = OpenOptions::new()
            .write(true)
            .open(&path)
            .map_err(|e| InputError::io(&path, &e))?;
        file.set_len(offset)
            .and_then(|()| file.sync_data())
            .map_err(|e| InputError::io(&path, &e))?;
        let mut file = file;
        std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0))
            .map_err(|e| InputError::io(&path, &e))?;
        Ok(Some((
            Self::start(path, file),
            Resumed {
                records,
                dropped_line,
            },
        )))
    }

    fn start(path: PathBuf, file: File) -> Self {
        let state = Arc::new(Mutex::new(State {
            file,
            unsynced: false,
            error: None,
        }));
        let (stop, stopped) = mpsc::channel::<()>();
        let shared = Arc::clone(&state);
        let syncer = std::thread::spawn(move || {
            while let Err(RecvTimeoutError::Timeout) = stopped.recv_timeout(SYNC_INTERVAL) {
                sync(&shared);
            }
        });
        Self {
            path,
            state,
            stop: Some(stop),
            syncer: Some(syncer),
        }
    }

    /// Appends one run's record (written to the operating system at once).
    pub fn append(&self, record: &Value) {
        let bytes = line(record);
        let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        if s.error.is_some() {
            return;
        }
        match s.file.write_all(&bytes) {
            Ok(()) => s.unsynced = true,
            Err(e) => s.error = Some(format!("{}: {e}", self.path.display())),
        }
    }

    /// Syncs the journal and closes it.
    ///
    /// # Errors
    /// The first write or sync error since it was opened.
    pub fn finish(mut self) -> Result<(), String> {
        self.stop_syncer();
        sync(&self.state);
        let s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        match &s.error {
            Some(e) => Err(format!("journal: {e}")),
            None => Ok(()),
        }
    }

    fn stop_syncer(&mut self) {
        drop(self.stop.take());
        if let Some(h) = self.syncer.take() {
            let _ = h.join();
        }
    }
}

impl std::fmt::Debug for Journal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Journal").field("path", &self.path).finish()
    }
}

impl Drop for Journal {
    fn drop(&mut self) {
        self.stop_syncer();
        sync(&self.state);
    }
}

fn sync(state: &Mutex<State>) {
    let mut s = state.lock().unwrap_or_else(|p| p.into_inner());
    if s.unsynced && s.error.is_none() {
        match s.file.sync_data() {
            Ok(()) => s.unsynced = false,
            Err(e) => s.error = Some(e.to_string()),
        }
    }
}

/// Checks a journal's header against the sweep `identity`.
fn check_header(header: &Value, identity: &Identity) -> Result<(), String> {
    if header["journal"] != "spacemanip" {
        return Err(
            "is not a spacemanip journal; remove it or pass --force to start afresh".into(),
        );
    }
    if header["format"] != FORMAT {
        return Err(format!(
            "is a journal of format {}; this program reads format {FORMAT}",
            header["format"]
        ));
    }
    if header["command"] != identity.command {
        return Err(format!(
            "is a journal of `{}`, not of `{}`",
            header["command"].as_str().unwrap_or("?"),
            identity.command
        ));
    }
    let stored = &header["identity"];
    for (name, value) in &identity.fields {
        if let Some(what) = first_difference(value, &stored[*name], "") {
            return Err(format!(
                "belongs to another sweep: {name} differs ({}); resume with the same command \
                 line and program, or pass --force to start afresh",
                what.trim_start_matches("(the value): ")
            ));
        }
    }
    if header["hash"] != identity.hash() {
        return Err(format!(
            "belongs to another sweep (identity hash {} here, {} in the journal)",
            identity.hash(),
            header["hash"]
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn identity(runs: u64) -> Identity {
        Identity::new(
            "mc",
            vec![
                (
                    "scenario",
                    json!({"integrator": {"t_end": 25.0}, "seed": 1}),
                ),
                ("--runs", json!(runs)),
            ],
        )
    }

    #[test]
    fn lines_round_trip_and_damage_is_detected() {
        let r = json!({"run": 3, "values": ["1e-7", "NaN"]});
        let l = line(&r);
        assert_eq!(parse_line(&l[..l.len() - 1]), Some(r));
        // One flipped character anywhere: the checksum or the JSON catches it.
        for i in 0..l.len() - 1 {
            let mut bad = l[..l.len() - 1].to_vec();
            bad[i] ^= 0x01;
            assert_eq!(parse_line(&bad), None, "flip at byte {i} went unnoticed");
        }
    }

    #[test]
    fn resume_keeps_sound_records_and_drops_a_torn_tail() {
        let dir = tempfile::tempdir().unwrap();
        let j = Journal::create(dir.path(), &identity(10)).unwrap();
        for run in 0..4 {
            j.append(&json!({"run": run}));
        }
        j.finish().unwrap();
        let path = dir.path().join(FILE_NAME);
        let full = std::fs::read(&path).unwrap();
        // Cut the last record in the middle, as a kill during the write would.
        std::fs::write(&path, &full[..full.len() - 5]).unwrap();
        let (j, resumed) = Journal::resume(dir.path(), &identity(10)).unwrap().unwrap();
        assert_eq!(
            resumed.records,
            vec![json!({"run": 0}), json!({"run": 1}), json!({"run": 2})]
        );
        assert_eq!(resumed.dropped_line, Some(5));
        j.append(&json!({"run": 3}));
        j.finish().unwrap();
        assert_eq!(
            std::fs::read(&path).unwrap(),
            full,
            "the torn line is replaced, not kept"
        );
    }

    #[test]
    fn another_sweep_or_a_damaged_middle_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let j = Journal::create(dir.path(), &identity(10)).unwrap();
        j.append(&json!({"run": 0}));
        j.append(&json!({"run": 1}));
        j.finish().unwrap();
        let err = Journal::resume(dir.path(), &identity(20))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("--runs differs (20 here, 10 in the journal)"),
            "{err}"
        );
        let other = Identity::new(
            "mc",
            vec![
                ("scenario", json!({"integrator": {"t_end": 5.0}, "seed": 1})),
                ("--runs", json!(10)),
            ],
        );
        let err = Journal::resume(dir.path(), &other).unwrap_err().to_string();
        assert!(
            err.contains("scenario differs (integrator.t_end: 5.0 here, 25.0 in the journal)"),
            "{err}"
        );
        let tune = Identity {
            command: "tune",
            ..identity(10)
        };
        let err = Journal::resume(dir.path(), &tune).unwrap_err().to_string();
        assert!(err.contains("a journal of `mc`, not of `tune`"), "{err}");

        let path = dir.path().join(FILE_NAME);
        let mut text = std::fs::read(&path).unwrap();
        let second = text.iter().position(|&b| b == b'\n').unwrap() + 3;
        text[second] ^= 0x01;
        std::fs::write(&path, &text).unwrap();
        let err = Journal::resume(dir.path(), &identity(10))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line 2 is damaged") && err.contains("not the last line"),
            "{err}"
        );

        std::fs::write(&path, "run,status\n0,ok\n").unwrap();
        let err = Journal::resume(dir.path(), &identity(10))
            .unwrap_err()
            .to_string();
        assert!(err.contains("is not a spacemanip journal"), "{err}");
        assert!(
            Journal::resume(&dir.path().join("absent"), &identity(10))
                .unwrap()
                .is_none()
        );
    }
}
