//! Replayed force series: the CSV files of `disturbance.kind = "replay"`.

use std::path::Path;

use spacemanip_disturbance::{ForceProcess, ForceSignal};

use crate::error::{InputError, fmt_num};

/// Reads a replayed force series of `dim` components: CSV with a header `t,F1,…,F{dim}`,
/// then at least one row of `dim + 1` finite numbers, times strictly increasing.
///
/// # Errors
/// [`InputError::Invalid`] naming the file, the row and its line, or [`InputError::Io`].
pub fn read_force_csv(path: &Path, dim: usize) -> Result<ForceSignal, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError::io(path, &e))?;
    let names: Vec<String> = std::iter::once("t".to_string())
        .chain((1..=dim).map(|k| format!("F{k}")))
        .collect();
    let counts = ["one", "two", "three", "four"];
    let expected = format!(
        "a header `{}`, then rows of {} finite numbers t [s], {} [N] with strictly increasing t",
        names.join(","),
        counts.get(dim).copied().unwrap_or("enough"),
        names[1..].join(", ")
    );
    let bad = |key: String, line: u64, value: String| InputError::Invalid {
        path: path.to_path_buf(),
        key,
        line: Some(line as usize),
        value,
        expected: expected.clone(),
    };
    let mut r = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let header = r
        .headers()
        .map_err(|e| bad("header".into(), 1, e.to_string()))?
        .clone();
    if header.len() != names.len() || !header.iter().zip(&names).all(|(h, n)| h == n) {
        let got = header.iter().collect::<Vec<_>>().join(",");
        return Err(bad("header".into(), 1, format!("{got:?}")));
    }
    let (mut times, mut values, mut lines) = (Vec::new(), Vec::new(), Vec::new());
    for (k, rec) in r.records().enumerate() {
        let row = format!("row {}", k + 1);
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(k as u64 + 2, |p| p.line());
            bad(row.clone(), line, e.to_string())
        })?;
        let line = rec.position().map_or(k as u64 + 2, |p| p.line());
        if rec.len() != names.len() {
            return Err(bad(row, line, format!("{} fields", rec.len())));
        }
        let mut nums = [0.0; 4];
        for (c, field) in rec.iter().enumerate() {
            nums[c] = match field.parse::<f64>() {
                Ok(x) if x.is_finite() => x,
                _ => {
                    return Err(bad(
                        format!("{row}, {}", names[c]),
                        line,
                        format!("{field:?}"),
                    ));
                }
            };
        }
        if let Some(&prev) = times.last()
            && !(nums[0] > prev)
        {
            let value = format!("t = {} after t = {}", fmt_num(nums[0]), fmt_num(prev));
            return Err(bad(row, line, value));
        }
        times.push(nums[0]);
        values.push(spacemanip_disturbance::force(&nums[1..=dim]));
        lines.push(line);
    }
    if times.is_empty() {
        return Err(bad("rows".into(), 2, "no data rows".into()));
    }
    let process = ForceProcess::replay(times, values).map_err(|e| match e {
        spacemanip_disturbance::Error::InvalidSeries { row, reason } => bad(
            format!("row {}", row + 1),
            lines.get(row).copied().unwrap_or(1),
            reason,
        ),
        other => bad("rows".into(), 1, other.to_string()),
    })?;
    // Realising a replay draws nothing.
    Ok(process.realise(0.0, &mut rand_pcg::Pcg64Mcg::new(0)))
}
