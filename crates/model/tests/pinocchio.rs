//! `M`, `C q̇`, the end-effector position and `J_{e,xy}` against Pinocchio 4.1 (crba,
//! nonLinearEffects with zero gravity, LOCAL_WORLD_ALIGNED frame Jacobian) on every state of
//! `shared/reference/dynamics_pinocchio.json` (a copy is kept in `tests/data/`).

use spacemanip_model::{Model, Params, Vec6};

const TOL: f64 = 1e-12;

fn reference() -> serde_json::Value {
    // Prefer the shared reference beside the project; fall back on the vendored copy.
    let shared = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/reference/dynamics_pinocchio.json"
    );
    let vendored = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/dynamics_pinocchio.json"
    );
    let text = std::fs::read_to_string(shared)
        .or_else(|_| std::fs::read_to_string(vendored))
        .expect("reference file");
    serde_json::from_str(&text).expect("reference JSON")
}

fn vec(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn rows(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vec).collect()
}

fn params_of(meta: &serde_json::Value) -> Params {
    let p = &meta["params"];
    let a3 = |k: &str| {
        let v = vec(&p[k]);
        [v[0], v[1], v[2]]
    };
    let mount = vec(&p["p_mount"]);
    Params {
        mount: [mount[0], mount[1]],
        l: a3("l"),
        lc: a3("lc"),
        m0: p["m0"].as_f64().unwrap(),
        i0: p["I0"].as_f64().unwrap(),
        m: a3("m"),
        i: a3("I"),
        thruster_arm: p["omega_arm"].as_f64().unwrap(),
        thrusters: Default::default(),
    }
}

#[test]
fn reference_params_are_the_defaults() {
    assert_eq!(params_of(&reference()["meta"]), Params::default());
}

#[test]
fn dynamics_match_pinocchio_on_every_state() {
    let reference = reference();
    let model = Model::new(params_of(&reference["meta"])).unwrap();
    let states = reference["states"].as_array().unwrap();
    assert!(states.len() >= 20);
    let mut worst = 0.0f64;
    for (k, st) in states.iter().enumerate() {
        let q = Vec6::from_vec(vec(&st["q"]));
        let qd = Vec6::from_vec(vec(&st["qd"]));
        let dy = model.evaluate(&q, &qd);
        let m_ref = rows(&st["M"]);
        for r in 0..6 {
            for c in 0..6 {
                let err = (dy.M[(r, c)] - m_ref[r][c]).abs();
                worst = worst.max(err);
                assert!(
                    err <= TOL,
                    "state {k}: M[{r},{c}] = {} vs {}",
                    dy.M[(r, c)],
                    m_ref[r][c]
                );
            }
        }
        for (r, want) in vec(&st["c_qd"]).into_iter().enumerate() {
            let err = (dy.c_qd[r] - want).abs();
            worst = worst.max(err);
            assert!(err <= TOL, "state {k}: Cqd[{r}] = {} vs {want}", dy.c_qd[r]);
        }
        for (r, want) in vec(&st["p_e_xy"]).into_iter().enumerate() {
            assert!(
                (dy.p[r] - want).abs() <= TOL,
                "state {k}: p_e[{r}] = {} vs {want}",
                dy.p[r]
            );
        }
        let je = rows(&st["J_e_xy"]);
        for r in 0..2 {
            for c in 0..6 {
                let err = (dy.J[(r, c)] - je[r][c]).abs();
                assert!(
                    err <= TOL,
                    "state {k}: J_e[{r},{c}] = {} vs {}",
                    dy.J[(r, c)],
                    je[r][c]
                );
            }
        }
    }
    eprintln!("worst |Δ| over M and C q̇: {worst:e}");
}
