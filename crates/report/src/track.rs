//! The recorded quantities the time series, the figures, the report and the animation need,
//! for any robot: a [`Sample`] per recorded instant and the [`Names`] of its entries, made
//! from the rows of a run or read back from its `timeseries.csv`.

use std::path::Path;

use nalgebra::{DefaultAllocator, DimMul, U3};
use spacemanip_model::{Description, Input, Numbering, Plant};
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
    /// Each input's unit (`N`, `N m`).
    pub units: Vec<&'static str>,
    /// The first `thrusters` inputs are thrusters; the rest motors.
    pub thrusters: usize,
    /// How the plant numbers its inputs and figures.
    pub numbering: Numbering,
}

fn numbered(prefix: &str, n: usize) -> Vec<String> {
    (1..=n).map(|k| format!("{prefix}{k}")).collect()
}

impl Names {
    /// The names of a plant's runs ([`Plant::describe`]): `q1…q_nq`, `qd1…qd_nv`,
    /// `e1…e_nv` and `F1…`; the inputs' columns `v1…`, `vcmd1…` where the plant numbers them
    /// as the paper does (the paper's robot: `v1…v11`), else `v_NAME`, `vcmd_NAME`.
    ///
    /// [`Plant::describe`]: spacemanip_model::Plant::describe
    pub fn of(d: &Description) -> Self {
        let nv = d.velocity.len();
        let (v, v_cmd) = match d.numbering {
            Numbering::Paper => (
                numbered("v", d.inputs.len()),
                numbered("vcmd", d.inputs.len()),
            ),
            Numbering::ByName => (
                d.inputs.iter().map(|i| format!("v_{}", i.name)).collect(),
                d.inputs
                    .iter()
                    .map(|i| format!("vcmd_{}", i.name))
                    .collect(),
            ),
        };
        Self {
            q: numbered("q", d.nq),
            qd: numbered("qd", nv),
            e: numbered("e", nv),
            task: d.task.clone(),
            velocity: d.velocity.clone(),
            v,
            v_cmd,
            force: numbered("F", d.force_dim),
            inputs: d.inputs.iter().map(Input::label).collect(),
            units: d.inputs.iter().map(|i| i.unit).collect(),
            thrusters: d.thrusters(),
            numbering: d.numbering,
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

/// Reads `timeseries.csv` back, the rows of a run whose columns are `names`
/// ([`Names::header`], the names of the run's plant), followed by any others (a flight
/// computer's, not read here).
///
/// # Errors
/// A message naming the file: a header that is not `names`' (the file is not of this plant,
/// or the scenario or URDF changed since the run), or the row and column of a bad number.
pub fn read_csv(path: &Path, names: &Names) -> Result<Vec<Sample>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header = r
        .headers()
        .map_err(|e| format!("{}: {e}", path.display()))?
        .clone();
    // The plant's columns first; a flight computer's follow them.
    let expected = names.header();
    if header.len() < expected.len() || !header.iter().zip(&expected).all(|(h, e)| h == e) {
        return Err(format!(
            "{}: its columns are not those of the run's plant (inputs {}): was the scenario or \
             its URDF changed since the run?",
            path.display(),
            names.v.join(", ")
        ));
    }
    // The columns in the order of `Names::header`.
    let mut next = 1;
    let mut take = |n: usize| {
        let range: Vec<usize> = (next..next + n).collect();
        next += n;
        range
    };
    let t = 0;
    let (q, qd, e) = (
        take(names.q.len()),
        take(names.qd.len()),
        take(names.e.len()),
    );
    let [e_norm, s_norm, w] = [take(1)[0], take(1)[0], take(1)[0]];
    let (v, v_cmd, f) = (
        take(names.v.len()),
        take(names.v_cmd.len()),
        take(names.force.len()),
    );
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
            v: many(&v)?,
            v_cmd: many(&v_cmd)?,
            force: many(&f)?,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::{timeseries_csv, timeseries_csv_with};
    use spacemanip_model::paper_description;

    fn sample(t: f64, names: &Names) -> Sample {
        let n = |len: usize, k: f64| (0..len).map(|i| t + k + i as f64 * 0.125).collect();
        Sample {
            t,
            q: n(names.q.len(), 1.0),
            qd: n(names.qd.len(), 2.0),
            e: n(names.e.len(), 3.0),
            e_norm: t + 0.5,
            s_norm: t + 0.25,
            w: -t,
            v: n(names.v.len(), 4.0),
            v_cmd: n(names.v_cmd.len(), 5.0),
            force: n(names.force.len(), 6.0),
        }
    }

    /// The paper robot's columns are those its runs have always had; a URDF robot's are
    /// named by its inputs.
    #[test]
    fn names_are_the_plants_description() {
        let paper = Names::of(&paper_description());
        let numbered = |p: &'static str, n: usize| (1..=n).map(move |k| format!("{p}{k}"));
        let want: Vec<String> = std::iter::once("t".to_string())
            .chain(numbered("q", 6))
            .chain(numbered("qd", 6))
            .chain(numbered("e", 6))
            .chain(["e_norm", "s_norm", "W"].map(String::from))
            .chain(numbered("v", 11))
            .chain(numbered("vcmd", 11))
            .chain(numbered("F", 2))
            .collect();
        assert_eq!(paper.header(), want);
        assert_eq!(paper.thrusters, 8);
        assert_eq!(paper.inputs[0], "thruster 1");
        assert_eq!(paper.inputs[10], "joint 3");
        assert_eq!(paper.units[10], "N m");

        let mut d = paper_description();
        d.numbering = Numbering::ByName;
        d.inputs[3].name = "yaw-".into();
        let named = Names::of(&d);
        assert_eq!(named.v[3], "v_yaw-");
        assert_eq!(named.v_cmd[9], "vcmd_2");
        assert_eq!(named.inputs[3], "thruster yaw-");
    }

    /// `timeseries.csv` reads back bit for bit, with a flight computer's columns after the
    /// plant's; a file of another plant is refused, naming the file.
    #[test]
    fn timeseries_read_back_is_the_written_rows() {
        let dir = tempfile::tempdir().unwrap();
        let names = Names::of(&paper_description());
        let rows: Vec<Sample> = [0.0, 0.01, 1.0 / 3.0]
            .iter()
            .map(|&t| sample(t, &names))
            .collect();
        let path = dir.path().join("timeseries.csv");
        std::fs::write(&path, timeseries_csv(&rows, &names)).unwrap();
        assert_eq!(read_csv(&path, &names).unwrap(), rows);

        let extra: Vec<Vec<f64>> = rows.iter().map(|r| vec![r.t * 7.0]).collect();
        let flight = timeseries_csv_with(&rows, &names, &["thrust_1".to_string()], &extra);
        std::fs::write(&path, flight).unwrap();
        assert_eq!(read_csv(&path, &names).unwrap(), rows);

        let mut other = paper_description();
        other.numbering = Numbering::ByName;
        let err = read_csv(&path, &Names::of(&other)).unwrap_err();
        assert!(
            err.contains("timeseries.csv") && err.contains("not those of the run's plant"),
            "{err}"
        );
    }
}
