//! A force process described as data: the `[disturbance]` section of a scenario file.

use std::path::{Path, PathBuf};

use crate::{Error, ForceProcess, Increment};
pub use spacemanip_settings::InvalidConfig;

/// Which force process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum ForceKind {
    /// (24) with Brownian `η` ([`ForceProcess::Brownian`]). The default.
    #[default]
    Brownian,
    /// A constant force `f0` ([`ForceProcess::Constant`]).
    Constant,
    /// Replay of a recorded series from a CSV file ([`ForceProcess::Replay`]; the caller
    /// reads the file).
    Replay,
}

/// A force process as configured: every field has a default (the paper's Brownian force
/// (24) around `(0.3, 0.5)` N on a 1 ms grid); the fields a kind does not use are ignored.
///
/// With the `serde` feature this is the `[disturbance]` section of a scenario file.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct ForceConfig {
    /// `"brownian"`, `"constant"` or `"replay"`.
    pub kind: ForceKind,
    /// Brownian increments (docs/interpretation.md). By default `"paper"`.
    pub increment: Increment,
    /// Mean force of (24) `[N]`, one number per component of the plant's force. By default
    /// `(0.3, 0.5)`.
    pub mean: Vec<f64>,
    /// Force grid step `h_F` `[s]`. By default 1e-3.
    pub h_f: f64,
    /// Constant force `[N]` (`kind = "constant"`). By default `(0.3, 0.5)`.
    pub f0: Vec<f64>,
    /// Replay file (CSV with a header `t,F1,F2[,F3]`) (`kind = "replay"`); the caller
    /// resolves and reads it.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub file: Option<PathBuf>,
    /// The frame the force acts on, for URDF robots (a link or joint name; by default the
    /// frame of the task's first position). The paper's robot: its end-effector.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub frame: Option<String>,
}

impl Default for ForceConfig {
    fn default() -> Self {
        Self {
            kind: ForceKind::Brownian,
            increment: Increment::Paper,
            mean: vec![0.3, 0.5],
            h_f: 1e-3,
            f0: vec![0.3, 0.5],
            file: None,
            frame: None,
        }
    }
}

impl ForceConfig {
    /// Checks every field for a plant whose force has `dim` components: `h_F` finite and
    /// positive, `mean` and `f0` finite numbers — `dim` of them for the one the kind uses (`mean`
    /// for a Brownian force, `f0` for a constant one), so that a 3-D robot's Brownian force
    /// needs no `f0` — and a non-empty `file` for a replay.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming the first offending field.
    pub fn validate(&self, dim: usize) -> Result<(), InvalidConfig> {
        let bad = |key: String, value: String, expected: String| {
            Err(InvalidConfig::new(&key, value, expected))
        };
        if !(self.h_f.is_finite() && self.h_f > 0.0) {
            return bad(
                "h_f".into(),
                format!("{:?}", self.h_f),
                "a finite grid step > 0 [s]".into(),
            );
        }
        for (key, values, used) in [
            ("mean", &self.mean, self.kind == ForceKind::Brownian),
            ("f0", &self.f0, self.kind == ForceKind::Constant),
        ] {
            if used && values.len() != dim {
                return bad(
                    key.into(),
                    format!("{} numbers", values.len()),
                    format!("{dim} numbers: the plant's force has {dim} components [N]"),
                );
            }
            if let Some(k) = values.iter().position(|x| !x.is_finite()) {
                return bad(
                    format!("{key}[{k}]"),
                    format!("{:?}", values[k]),
                    "finite force components [N]".into(),
                );
            }
        }
        match &self.file {
            None if self.kind == ForceKind::Replay => bad(
                "file".into(),
                "(absent)".into(),
                "a CSV file of t,F1,F2 when kind = \"replay\"".into(),
            ),
            Some(f) if f.as_os_str().is_empty() => {
                bad("file".into(), "\"\"".into(), "a CSV file of t,F1,F2".into())
            }
            _ => Ok(()),
        }
    }

    /// Where the run's force comes from: the process of a `brownian` or `constant` kind, or
    /// the file a `replay` reads (relative to the scenario).
    ///
    /// # Errors
    /// [`InvalidConfig`] (keys as [`ForceConfig::validate`]'s) for a process its
    /// constructors refuse or a replay without a file.
    pub fn source(&self) -> Result<ForceSource<'_>, InvalidConfig> {
        let refused = |e: Error| match e {
            Error::InvalidSetting(e) => e,
            Error::InvalidSeries { row, reason } => {
                InvalidConfig::new("file", format!("row {row}"), reason)
            }
        };
        match self.kind {
            ForceKind::Brownian => ForceProcess::brownian(&self.mean, self.increment, self.h_f)
                .map(ForceSource::Process)
                .map_err(refused),
            ForceKind::Constant => ForceProcess::constant(&self.f0)
                .map(ForceSource::Process)
                .map_err(refused),
            ForceKind::Replay => match &self.file {
                Some(file) if !file.as_os_str().is_empty() => Ok(ForceSource::Replay(file)),
                _ => Err(InvalidConfig::new(
                    "file",
                    "(absent)",
                    "a CSV file of t,F1,F2 when kind = \"replay\"",
                )),
            },
        }
    }
}

/// Where a run's force comes from ([`ForceConfig::source`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ForceSource<'a> {
    /// A process to realise over the run.
    Process(ForceProcess),
    /// A recorded series to read: the CSV file, relative to the scenario.
    Replay(&'a Path),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_is_checked_with_its_key() {
        assert_eq!(ForceConfig::default().validate(2), Ok(()));
        let key = |c: ForceConfig, dim| c.validate(dim).unwrap_err().key;
        assert_eq!(key(ForceConfig::default(), 3), "mean");
        // The field the kind does not use keeps its 2-component default on a 3-D plant.
        let c = ForceConfig {
            mean: vec![0.3, 0.5, -0.2],
            ..ForceConfig::default()
        };
        assert_eq!(c.validate(3), Ok(()));
        let c = ForceConfig {
            kind: ForceKind::Constant,
            mean: vec![0.0; 3],
            ..ForceConfig::default()
        };
        assert_eq!(key(c, 3), "f0");
        let c = ForceConfig {
            mean: vec![0.3, f64::NAN],
            ..ForceConfig::default()
        };
        assert_eq!(c.validate(2).unwrap_err().value, "NaN");
        assert_eq!(key(c, 2), "mean[1]");
        let c = ForceConfig {
            h_f: 0.0,
            ..ForceConfig::default()
        };
        assert_eq!(key(c, 2), "h_f");
        let c = ForceConfig {
            kind: ForceKind::Replay,
            ..ForceConfig::default()
        };
        assert_eq!(c.validate(2).unwrap_err().value, "(absent)");
        assert_eq!(c.source().unwrap_err().key, "file");
        // An empty file name is refused by any kind (it would name the scenario's directory).
        let c = ForceConfig {
            file: Some(std::path::PathBuf::new()),
            ..ForceConfig::default()
        };
        assert_eq!(key(c.clone(), 2), "file");
        assert_eq!(c.validate(2).unwrap_err().value, "\"\"");
        let c = ForceConfig {
            kind: ForceKind::Replay,
            file: Some("force.csv".into()),
            ..ForceConfig::default()
        };
        assert_eq!(c.validate(2), Ok(()));
        assert_eq!(c.source(), Ok(ForceSource::Replay(Path::new("force.csv"))));
        let c = ForceConfig {
            f0: vec![1.0, 2.0, 3.0],
            mean: vec![0.0; 3],
            kind: ForceKind::Constant,
            ..ForceConfig::default()
        };
        assert_eq!(c.validate(3), Ok(()));
        // Only the field the kind uses must have the plant's dimension.
        let brownian_3d = ForceConfig {
            mean: vec![0.1, 0.2, 0.3],
            ..ForceConfig::default()
        };
        assert_eq!(brownian_3d.validate(3), Ok(()));
        assert_eq!(key(brownian_3d.clone(), 2), "mean");
        let constant_2 = ForceConfig {
            kind: ForceKind::Constant,
            ..brownian_3d
        };
        assert_eq!(key(constant_2, 3), "f0");
        assert_eq!(
            c.source(),
            Ok(ForceSource::Process(ForceProcess::Constant([
                1.0, 2.0, 3.0
            ])))
        );
        // What the process constructors refuse comes back at the key they name.
        let wide = ForceConfig {
            f0: vec![0.0; 4],
            ..c
        };
        assert_eq!(wide.source().unwrap_err().key, "f0");
        let coarse = ForceConfig {
            h_f: -1.0,
            ..ForceConfig::default()
        };
        assert_eq!(coarse.source().unwrap_err().key, "h_f");
    }
}
