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
    if let Some(order) = doc.get("joint_order") {
        // Pinocchio's joint order (its root joint first, for a floating or planar base).
        let theirs: Vec<&str> = order
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap())
            .collect();
        let skip = usize::from(root != RootJoint::Fixed);
        let ours: Vec<&str> = model.joints().iter().map(|j| j.name.as_str()).collect();
        assert_eq!(ours, theirs[skip..], "{}", path.display());
    }
    let keys = [
        "M",
        "nle",
        "ddq",
        "com",
        "h",
        "frame_position",
        "frame_J",
        "frame_jdot_v",
        "frames",
        "integrate",
        "difference",
        "kinetic_energy",
    ];
    // NaN: the file does not have the key.
    let mut worst = vec![f64::NAN; keys.len()];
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
        let jdot = multibody::frame_jdot_v(&model, &data, frame);
        let mut frames = Vec::new();
        let mut frames_ref = Vec::new();
        if let Some(map) = st.get("frames").and_then(|f| f.as_object()) {
            for (name, r) in map {
                let id = model.frame_id(name).unwrap();
                let p = multibody::frame_placement(&model, &data, id).translation;
                frames.extend_from_slice(p.as_slice());
                frames.extend(rows(multibody::frame_jacobian(&model, &mut data, id)));
                let a = multibody::frame_jdot_v(&model, &data, id);
                frames.extend(a.linear.iter().chain(a.angular.iter()));
                frames_ref.extend(flat(&r["position"]));
                frames_ref.extend(flat(&r["J"]));
                frames_ref.extend(flat(&r["jdot_v"]));
            }
        }
        let ke = multibody::kinetic_energy(&model, &data);
        let dt = doc["dt"].as_f64().unwrap_or(0.0);
        let mut qi = vec![0.0; model.nq()];
        multibody::integrate(&model, &q, &v, dt, &mut qi);
        let mut dq = vec![0.0; model.nv()];
        if let Some(qn) = st.get("q_next") {
            multibody::difference(&model, &q, &flat(qn), &mut dq);
        }
        let ours: [Vec<f64>; 12] = [
            m,
            nle,
            ddq,
            com.as_slice().to_vec(),
            h.linear.iter().chain(h.angular.iter()).copied().collect(),
            pos.as_slice().to_vec(),
            jac,
            jdot.linear
                .iter()
                .chain(jdot.angular.iter())
                .copied()
                .collect(),
            frames,
            qi,
            dq,
            vec![ke],
        ];
        for (k, key) in keys.iter().enumerate() {
            let reference = match (*key, st.get(*key)) {
                ("frames", Some(_)) => frames_ref.clone(),
                (_, Some(r)) => flat(r),
                (_, None) => continue,
            };
            let e = rel_err(&ours[k], &reference);
            worst[k] = if worst[k].is_nan() {
                e
            } else {
                worst[k].max(e)
            };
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
    assert!(files.len() >= 12, "{files:?}");
    let mut failures = Vec::new();
    for f in &files {
        let errs = check_file(f);
        let name = f.file_name().unwrap().to_string_lossy();
        let line: Vec<String> = errs
            .iter()
            .filter(|(_, e)| !e.is_nan())
            .map(|(k, e)| format!("{k} {e:.1e}"))
            .collect();
        eprintln!("{name}: {}", line.join(", "));
        for (k, e) in errs {
            if !e.is_nan() && !(e <= TOL) {
                failures.push(format!("{name}: {k} error {e:e}"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The example robots of `configs/robots/` are the tested ones, byte for byte.
#[test]
fn config_robots_are_the_tested_files() {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/robots");
    let mut n = 0;
    for e in std::fs::read_dir(&configs).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "urdf") {
            let name = p.file_name().unwrap();
            let tested = std::fs::read(data_dir().join(name)).unwrap();
            assert_eq!(std::fs::read(&p).unwrap(), tested, "{}", p.display());
            n += 1;
        }
    }
    assert!(n >= 4);
}
