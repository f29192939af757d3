//! The URDF model against Pinocchio 4.1 on every state of every reference file:
//! `tests/data/robots/*_pinocchio.json` (the shared references, copied, and those written
//! by `tests/data/gen_pinocchio.py` for our own test robots). Each key is compared as
//! `max |ours − ref| / max(1, max |ref|)` and must be ≤ 1e-10.

use std::path::{Path, PathBuf};

use spacemanip_model::multibody::{self, Data, Model, RootJoint};

const TOL: f64 = 1e-10;

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/robots")
}

fn flat(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(a) => a.iter().flat_map(flat).collect(),
        x => vec![x.as_f64().expect("a number")],
    }
}

/// `max |a − b| / max(1, max |b|)`.
fn rel_err(ours: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(ours.len(), reference.len());
    let scale = reference.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    ours.iter()
        .zip(reference)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        / scale
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|r| (0..m.ncols()).map(move |c| (r, c)))
        .map(|(r, c)| m[(r, c)])
        .collect()
}

/// Per key, the worst error over the file's states.
pub fn check_file(path: &Path) -> Vec<(&'static str, f64)> {
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let urdf = data_dir().join(doc["urdf"].as_str().unwrap());
    let root = RootJoint::from_name(doc["root"].as_str().unwrap()).unwrap();
    let model = Model::from_urdf_file(&urdf, root).unwrap();
    assert_eq!(
        model.nq() as u64,
        doc["nq"].as_u64().unwrap(),
        "{}",
        path.display()
    );
    assert_eq!(model.nv() as u64, doc["nv"].as_u64().unwrap());
    assert!((model.total_mass() - doc["mass"].as_f64().unwrap()).abs() < 1e-12);
    let frame = model.frame_id(doc["frame"].as_str().unwrap()).unwrap();
    let mut data = Data::new(&model);
    let keys = ["M", "nle", "ddq", "com", "h", "frame_position", "frame_J"];
    let mut worst = vec![0.0f64; keys.len()];
    let states = doc["states"].as_array().unwrap();
    assert!(states.len() >= 10);
    for st in states {
        let q = flat(&st["q"]);
        let v = flat(&st["v"]);
        let tau = flat(&st["tau"]);
        model.check_configuration(&q).unwrap();
        let m = rows(multibody::crba(&model, &mut data, &q));
        let nle = multibody::nle(&model, &mut data, &q, &v)
            .as_slice()
            .to_vec();
        let ddq = multibody::aba(&model, &mut data, &q, &v, &tau)
            .as_slice()
            .to_vec();
        multibody::forward_kinematics_velocity(&model, &mut data, &q, &v);
        let com = multibody::center_of_mass(&model, &data);
        let h = multibody::momentum(&model, &data);
        let pos = multibody::frame_placement(&model, &data, frame).translation;
        let jac = rows(multibody::frame_jacobian(&model, &mut data, frame));
        let ours: [Vec<f64>; 7] = [
            m,
            nle,
            ddq,
            com.as_slice().to_vec(),
            h.linear.iter().chain(h.angular.iter()).copied().collect(),
            pos.as_slice().to_vec(),
            jac,
        ];
        for (k, key) in keys.iter().enumerate() {
            let e = rel_err(&ours[k], &flat(&st[*key]));
            worst[k] = worst[k].max(e);
        }
    }
    keys.iter().copied().zip(worst).collect()
}

#[test]
fn every_reference_file_matches_pinocchio() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(data_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with("_pinocchio.json"))
        .collect();
    files.sort();
    assert!(files.len() >= 3, "{files:?}");
    let mut failures = Vec::new();
    for f in &files {
        let errs = check_file(f);
        let name = f.file_name().unwrap().to_string_lossy();
        let line: Vec<String> = errs.iter().map(|(k, e)| format!("{k} {e:.1e}")).collect();
        eprintln!("{name}: {}", line.join(", "));
        for (k, e) in errs {
            if !(e <= TOL) {
                failures.push(format!("{name}: {k} error {e:e}"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
