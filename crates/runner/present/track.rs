//! The recorded quantities the figures, the report and the animation need, read either from
//! the rows of a run or back from its `timeseries.csv`.

use std::path::Path;

use crate::config::PaperEval;
use spacemanip_model::Vec6;

/// One recorded instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time `[s]`.
    pub t: f64,
    /// Generalised coordinates `q` `[m, m, rad, rad, rad, rad]`.
    pub q: Vec6,
    /// Task error `e = f(q) − p_d(t)`.
    pub e: Vec6,
    /// `‖e‖`.
    pub e_norm: f64,
    /// Applied input `v1..v11` `[N, N·m]`.
    pub v: [f64; 11],
    /// End-effector force `(F1, F2)` `[N]` (world frame).
    pub force: [f64; 2],
}

impl From<&PaperEval> for Sample {
    fn from(ev: &PaperEval) -> Self {
        Self {
            t: ev.t,
            q: ev.q,
            e: ev.e,
            e_norm: ev.e_norm(),
            v: std::array::from_fn(|k| ev.v_applied[k]),
            force: [ev.force[0], ev.force[1]],
        }
    }
}

/// Reads `timeseries.csv` (the header of [`crate::present::output::timeseries_header`]).
///
/// # Errors
/// A message naming the file, and the row or the missing column.
pub fn read_csv(path: &Path) -> Result<Vec<Sample>, String> {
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
    let cols = |p: &str, n: usize| {
        (1..=n)
            .map(|k| col(&format!("{p}{k}")))
            .collect::<Result<Vec<_>, _>>()
    };
    let (t, e_norm) = (col("t")?, col("e_norm")?);
    let (q, e, v, f) = (cols("q", 6)?, cols("e", 6)?, cols("v", 11)?, cols("F", 2)?);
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
            q: Vec6::from_column_slice(&many(&q)?),
            e: Vec6::from_column_slice(&many(&e)?),
            e_norm: num(e_norm)?,
            v: many(&v)?.try_into().expect("11 columns"),
            force: many(&f)?.try_into().expect("2 columns"),
        });
    }
    Ok(out)
}
