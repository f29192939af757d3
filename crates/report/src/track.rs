//! The recorded quantities the time series, the figures, the report and the animation need,
//! for any robot: a [`Sample`] per recorded instant and the [`Names`] of its entries, made
//! from the rows of a run or read back from its `timeseries.csv`.

use std::path::Path;

use nalgebra::{DefaultAllocator, DimMul, U3};
use spacemanip_model::Plant;
use spacemanip_model::robot::Robot;
use spacemanip_sim::{Eval, LoopStorage};

/// One recorded instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time `[s]`.
    pub t: f64,
    /// The configuration `q` (nq).
    pub q: Vec<f64>,
    /// The generalised velocity `v` (nv).
    pub qd: Vec<f64>,
    /// Task error `e` (nv).
    pub e: Vec<f64>,
    /// `‖e‖`.
    pub e_norm: f64,
    /// `‖s‖` (12).
    pub s_norm: f64,
    /// The bound `W` (14).
    pub w: f64,
    /// Applied inputs `[N, N·m]`.
    pub v: Vec<f64>,
    /// Commanded inputs.
    pub v_cmd: Vec<f64>,
    /// Disturbance force (world frame) `[N]`.
    pub force: Vec<f64>,
}

impl Sample {
    /// The sample of an observation, with the plant's force dimension.
    pub fn of<P: Plant>(ev: &Eval<P>, force_dim: usize) -> Self
    where
        P::Nv: DimMul<U3>,
        DefaultAllocator: LoopStorage<P::Nq, P::Nv, P::Nu>,
    {
        let nv = ev.e.len();
        Self {
            t: ev.t,
            q: ev.q.as_slice().to_vec(),
            qd: ev.x.as_slice()[nv..2 * nv].to_vec(),
            e: ev.e.as_slice().to_vec(),
            e_norm: ev.e_norm(),
            s_norm: ev.s_norm(),
            w: ev.w_bound,
            v: ev.v_applied.as_slice().to_vec(),
            v_cmd: ev.v_cmd.as_slice().to_vec(),
            force: ev.force[..force_dim].to_vec(),
        }
    }
}

/// What a run's entries are called: the columns of `timeseries.csv`, the figures' labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Names {
    /// `q` columns.
    pub q: Vec<String>,
    /// `v` columns (`qd…`).
    pub qd: Vec<String>,
    /// `e` columns.
    pub e: Vec<String>,
    /// What each task entry is (`x_e`, `position(tool0).z`), for messages.
    pub task: Vec<String>,
    /// What each velocity coordinate is (`base vx`, `joint(elbow)`), for messages.
    pub velocity: Vec<String>,
    /// Applied input columns.
    pub v: Vec<String>,
    /// Commanded input columns.
    pub v_cmd: Vec<String>,
    /// Force columns.
    pub force: Vec<String>,
    /// What each input is, for figure titles (`thruster 1`, `joint elbow`).
    pub inputs: Vec<String>,
    /// The first `thrusters` inputs are thrusters `[N]`; the rest motors.
    pub thrusters: usize,
}

fn numbered(prefix: &str, n: usize) -> Vec<String> {
    (1..=n).map(|k| format!("{prefix}{k}")).collect()
}

impl Names {
    /// The paper's robot: `q1…q6`, `qd1…qd6`, `e1…e6`, `v1…v11`, `vcmd1…vcmd11`, `F1, F2`.
    pub fn paper() -> Self {
        Self {
            q: numbered("q", 6),
            qd: numbered("qd", 6),
            e: numbered("e", 6),
            task: ["x_e", "y_e", "φ_3", "x_c", "y_c", "θ"]
                .map(String::from)
                .to_vec(),
            velocity: ["x_c", "y_c", "θ", "joint 1", "joint 2", "joint 3"]
                .map(String::from)
                .to_vec(),
            v: numbered("v", 11),
            v_cmd: numbered("vcmd", 11),
            force: numbered("F", 2),
            inputs: (1..=8)
                .map(|k| format!("thruster {k}"))
                .chain((1..=3).map(|k| format!("joint {k}")))
                .collect(),
            thrusters: 8,
        }
    }

    /// A URDF robot: `q1…q_nq`, `qd1…qd_nv`, `e1…e_nv`, the inputs by name (`v_<thruster>`,
    /// `v_<joint>` and `vcmd_…`), `F1…`.
    pub fn robot(robot: &Robot) -> Self {
        let m = robot.model();
        let inputs = robot.input_names();
        let n_thr = robot.thrusters().len();
        Self {
            q: numbered("q", m.nq()),
            qd: numbered("qd", m.nv()),
            e: numbered("e", m.nv()),
            task: robot
                .task_coordinates()
                .iter()
                .flat_map(|c| c.entry_labels(m.root()))
                .collect(),
            velocity: robot.velocity_labels(),
            v: inputs.iter().map(|n| format!("v_{n}")).collect(),
            v_cmd: inputs.iter().map(|n| format!("vcmd_{n}")).collect(),
            force: numbered("F", robot.force_dim()),
            inputs: inputs
                .iter()
                .enumerate()
                .map(|(k, n)| {
                    if k < n_thr {
                        format!("thruster {n}")
                    } else {
                        format!("joint {n}")
                    }
                })
                .collect(),
            thrusters: n_thr,
        }
    }

    /// The header of `timeseries.csv`.
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["t".to_string()];
        h.extend(self.q.iter().cloned());
        h.extend(self.qd.iter().cloned());
        h.extend(self.e.iter().cloned());
        h.extend(["e_norm", "s_norm", "W"].map(String::from));
        h.extend(self.v.iter().cloned());
        h.extend(self.v_cmd.iter().cloned());
        h.extend(self.force.iter().cloned());
        h
    }
}

/// Reads `timeseries.csv` back: its header ([`Names::header`]) gives the layout.
///
/// # Errors
/// A message naming the file, and the row or the missing column.
pub fn read_csv(path: &Path) -> Result<(Names, Vec<Sample>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header = r
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| format!("{}: no column `{name}`", path.display()))
    };
    let numbered_cols = |prefix: &str| -> Vec<usize> {
        header
            .iter()
            .enumerate()
            .filter(|(_, h)| {
                h.strip_prefix(prefix).is_some_and(|rest| {
                    !rest.is_empty() && rest.chars().all(|c| c.is_ascii_digit())
                })
            })
            .map(|(i, _)| i)
            .collect()
    };
    let (t, e_norm, s_norm, w) = (col("t")?, col("e_norm")?, col("s_norm")?, col("W")?);
    let (q, qd, e, f) = (
        numbered_cols("q"),
        numbered_cols("qd"),
        numbered_cols("e"),
        numbered_cols("F"),
    );
    // The inputs: after W, the applied ones up to the first commanded one.
    let after_w: Vec<usize> = (w + 1..header.len()).filter(|i| !f.contains(i)).collect();
    let first_cmd = after_w
        .iter()
        .position(|&i| header[i].starts_with("vcmd"))
        .ok_or_else(|| format!("{}: no `vcmd…` columns", path.display()))?;
    let (v, v_cmd) = after_w.split_at(first_cmd);
    if q.is_empty() || v.len() != v_cmd.len() {
        return Err(format!(
            "{}: not a timeseries.csv header: {:?}",
            path.display(),
            header.iter().collect::<Vec<_>>()
        ));
    }
    let names_of = |idx: &[usize]| {
        idx.iter()
            .map(|&i| header[i].to_string())
            .collect::<Vec<_>>()
    };
    let v_names = names_of(v);
    let paper = v_names.first().is_some_and(|n| n == "v1");
    let names = if paper && v.len() == 11 {
        Names::paper()
    } else {
        Names {
            q: names_of(&q),
            qd: names_of(&qd),
            e: names_of(&e),
            task: names_of(&e),
            velocity: names_of(&qd),
            inputs: v_names
                .iter()
                .map(|n| n.trim_start_matches("v_").to_string())
                .collect(),
            thrusters: 0,
            v: v_names,
            v_cmd: names_of(v_cmd),
            force: names_of(&f),
        }
    };
    let mut out = Vec::new();
    for (k, rec) in r.records().enumerate() {
        let bad = |m: String| format!("{}: row {}: {m}", path.display(), k + 2);
        let rec = rec.map_err(|e| bad(e.to_string()))?;
        let num = |i: usize| -> Result<f64, String> {
            let s = rec.get(i).unwrap_or("");
            s.parse::<f64>()
                .map_err(|e| bad(format!("{:?} in `{}`: {e}", s, &header[i])))
        };
        let many = |idx: &[usize]| idx.iter().map(|&i| num(i)).collect::<Result<Vec<_>, _>>();
        out.push(Sample {
            t: num(t)?,
            q: many(&q)?,
            qd: many(&qd)?,
            e: many(&e)?,
            e_norm: num(e_norm)?,
            s_norm: num(s_norm)?,
            w: num(w)?,
            v: many(v)?,
            v_cmd: many(v_cmd)?,
            force: many(&f)?,
        });
    }
    Ok((names, out))
}
