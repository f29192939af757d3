//! `spacemanip model --q … --qd … [SCENARIO]`: the model at one state as JSON, for
//! cross-checks against other tools.

use std::path::Path;

use serde_json::json;
use spacemanip_model::{Model, Params, Vec6};

use crate::console::Console;
use spacemanip_scenario::error::InputError;
use spacemanip_scenario::scenario::Scenario;

fn parse6(name: &str, text: &str) -> Result<Vec6, InputError> {
    let bad = || InputError::Argument {
        name: name.to_string(),
        value: text.to_string(),
        expected: "six comma-separated finite numbers".to_string(),
    };
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    if v.len() != 6 || !v.iter().all(|x| x.is_finite()) {
        return Err(bad());
    }
    Ok(Vec6::from_vec(v))
}

fn rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R)
        .map(|r| (0..C).map(|c| m[(r, c)]).collect())
        .collect()
}

/// Gives `console` the model at `(q, q̇)` as JSON.
///
/// # Errors
/// Bad arguments or a bad scenario.
pub fn run(
    q: &str,
    qd: &str,
    scenario: Option<&Path>,
    console: &dyn Console,
) -> Result<(), InputError> {
    let q = parse6("--q", q)?;
    let qd = parse6("--qd", qd)?;
    let params = match scenario {
        Some(p) => Scenario::load(p, &[])?.plant,
        None => Params::default(),
    };
    // The default parameters, or a loaded (checked) scenario's: refused only by a bug.
    let model = Model::new(params).map_err(|e| InputError::Schema {
        path: scenario.map(Path::to_path_buf).unwrap_or_default(),
        key: "plant".into(),
        line: None,
        message: e.to_string(),
    })?;
    let dy = model.evaluate(&q, &qd);
    let mom = model.momentum(&q, &qd);
    let doc = json!({
        "q": q.as_slice(),
        "qd": qd.as_slice(),
        "M": rows(&dy.M),
        "c_qd": dy.c_qd.as_slice(),
        "p": dy.p.as_slice(),
        "J": rows(&dy.J),
        "Jdot_qd": dy.jdot_qd.as_slice(),
        "B": rows(&dy.B.matrix()),
        "momentum": { "linear": [mom.linear.x, mom.linear.y], "angular": mom.angular },
        "kinetic_energy": model.kinetic_energy(&q, &qd),
    });
    console.result(&serde_json::to_string_pretty(&doc).expect("JSON"));
    Ok(())
}
