//! `spacemanip model --urdf …` and `spacemanip bench-dynamics`: the JSON against Pinocchio's
//! reference, the listing, the timing line, and the corpus of bad URDFs in
//! `tests/bad_urdfs/` (each refused with exit code 2, one message naming the element and
//! line, nothing on standard output, never a panic, never a hang).

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::{bin, root, stderr};

fn robots() -> PathBuf {
    root().join("crates/model/tests/data/robots")
}

fn join(v: &serde_json::Value) -> String {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| format!("{:?}", x.as_f64().unwrap()))
        .collect::<Vec<_>>()
        .join(",")
}

fn flat(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(a) => a.iter().flat_map(flat).collect(),
        x => vec![x.as_f64().unwrap()],
    }
}

/// Runs `cmd`, or kills it after `limit`.
fn run_with_timeout(cmd: &mut Command, limit: Duration) -> Option<Output> {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return Some(child.wait_with_output().unwrap());
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn model_json_matches_pinocchio_for_every_root() {
    for file in [
        "freeflyer_arm3_pinocchio.json",
        "freeflyer_arm3_fixed_pinocchio.json",
        "paper_planar_pinocchio.json",
        "tree_mixed_freeflyer_pinocchio.json",
    ] {
        let text = std::fs::read_to_string(robots().join(file)).unwrap();
        let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
        let st = &reference["states"][2];
        let urdf = robots().join(reference["urdf"].as_str().unwrap());
        let o = bin()
            .arg("model")
            .arg("--urdf")
            .arg(&urdf)
            .args(["--root", reference["root"].as_str().unwrap()])
            .args(["--q", &join(&st["q"]), "--v", &join(&st["v"])])
            .args(["--tau", &join(&st["tau"])])
            .args(["--frame", reference["frame"].as_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(doc["nq"], reference["nq"]);
        assert_eq!(doc["nv"], reference["nv"]);
        for key in ["M", "nle", "ddq", "com", "h", "frame_position", "frame_J"] {
            let (ours, want) = (flat(&doc[key]), flat(&st[key]));
            assert_eq!(ours.len(), want.len(), "{file}: {key}");
            let scale = want.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            for (a, b) in ours.iter().zip(&want) {
                assert!((a - b).abs() <= 1e-10 * scale, "{file}: {key}: {a} vs {b}");
            }
        }
        // M and frame_J as rows.
        assert_eq!(
            doc["M"].as_array().unwrap().len(),
            reference["nv"].as_u64().unwrap() as usize
        );
        assert_eq!(doc["frame_J"].as_array().unwrap().len(), 6);
    }
}

/// `--derivatives`: `ddq_dq` and `ddq_dv` are central differences of the command's own
/// `ddq` (fixed root: `q ⊕ δq` is `q + δq`), `Minv` inverts `M`, `dtau_dq` and `dtau_dv` are
/// `−M ∂q̈/∂q` and `−M ∂q̈/∂v`, all nv × nv as rows.
#[test]
fn model_derivatives_are_differences_of_its_ddq() {
    let urdf = robots().join("freeflyer_arm3.urdf");
    let run = |q: &[f64], v: &[f64]| {
        let list = |x: &[f64]| {
            x.iter()
                .map(|y| format!("{y:?}"))
                .collect::<Vec<_>>()
                .join(",")
        };
        let o = bin()
            .arg("model")
            .arg("--urdf")
            .arg(&urdf)
            .args(["--root", "fixed", "--q", &list(q), "--v", &list(v)])
            .args(["--tau", "0.3,-0.2,0.1", "--derivatives"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let (q, v) = ([0.4, -0.7, 1.1], [0.5, -0.3, 0.8]);
    let doc = run(&q, &v);
    let n = 3;
    let at = |key: &str, r: usize, c: usize| doc[key][r][c].as_f64().unwrap();
    for key in ["ddq_dq", "ddq_dv", "Minv", "dtau_dq", "dtau_dv"] {
        let rows = doc[key].as_array().unwrap();
        assert_eq!(rows.len(), n, "{key}");
        assert!(
            rows.iter().all(|r| r.as_array().unwrap().len() == n),
            "{key}"
        );
    }
    let h = 1e-5;
    for k in 0..n {
        let step = |x: &[f64; 3], s: f64| {
            let mut y = *x;
            y[k] += s;
            y
        };
        let ddq = |d: &serde_json::Value| flat(&d["ddq"]);
        let (qp, qm) = (run(&step(&q, h), &v), run(&step(&q, -h), &v));
        let (vp, vm) = (run(&q, &step(&v, h)), run(&q, &step(&v, -h)));
        for r in 0..n {
            let fd_q = (ddq(&qp)[r] - ddq(&qm)[r]) / (2.0 * h);
            let fd_v = (ddq(&vp)[r] - ddq(&vm)[r]) / (2.0 * h);
            assert!((at("ddq_dq", r, k) - fd_q).abs() < 1e-6, "ddq_dq[{r}][{k}]");
            assert!((at("ddq_dv", r, k) - fd_v).abs() < 1e-6, "ddq_dv[{r}][{k}]");
        }
    }
    for r in 0..n {
        for c in 0..n {
            let eye: f64 = (0..n).map(|k| at("Minv", r, k) * at("M", k, c)).sum();
            assert!((eye - f64::from(u8::from(r == c))).abs() < 1e-12, "Minv M");
            for (d, t) in [("ddq_dq", "dtau_dq"), ("ddq_dv", "dtau_dv")] {
                let back: f64 = -(0..n).map(|k| at("M", r, k) * at(d, k, c)).sum::<f64>();
                assert!((back - at(t, r, c)).abs() < 1e-10, "{t}[{r}][{c}]");
            }
        }
    }
}

#[test]
fn qd_is_an_alias_of_v_and_tau_defaults_to_zero() {
    let urdf = robots().join("freeflyer_arm3.urdf");
    let run = |flag: &str| {
        let o = bin()
            .arg("model")
            .arg("--urdf")
            .arg(&urdf)
            .args(["--q", "0,0,0,0,0,0,1,0.1,0.2,0.3"])
            .args([flag, "0.1,0,0,0,0.2,0,0.3,0,0"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let (a, b) = (run("--v"), run("--qd"));
    assert_eq!(a["ddq"], b["ddq"]);
    assert_eq!(a["tau"], serde_json::json!(vec![0.0; 9]));
    assert!(a.get("frame_J").is_none());
}

#[test]
fn list_prints_joints_with_indices_and_frames() {
    let o = bin()
        .arg("model")
        .arg("--urdf")
        .arg(robots().join("tree_mixed.urdf"))
        .arg("--list")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    // Pinocchio's order: the hub's children by joint name ("M_right" < "a_left" < …).
    let order = [
        "\"M_right\"",
        "\"right_slide\"",
        "\"a_left\"",
        "\"left_elbow\"",
        "\"panel_hinge\"",
        "\"z_mast\"",
        "\"b_turret\"",
        "\"c_probe\"",
    ];
    let pos: Vec<usize> = order.iter().map(|n| text.find(n).unwrap()).collect();
    assert!(pos.windows(2).all(|w| w[0] < w[1]), "{text}");
    assert!(
        text.contains("\"M_right\"      revolute    q[7]  v[6]"),
        "{text}"
    );
    assert!(
        text.contains("\"b_turret\"     continuous  q[13]  v[12]"),
        "{text}"
    );
    assert!(text.contains("\"left_ee\" (link"), "{text}");
    assert!(text.contains("nq = 15, nv = 14"), "{text}");
}

#[test]
fn bench_dynamics_prints_one_json_line() {
    let o = bin()
        .arg("bench-dynamics")
        .arg("--urdf")
        .arg(robots().join("freeflyer_arm3.urdf"))
        .args(["--root", "free-flyer", "--frame", "ee", "--calls", "50"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.lines().count(), 1, "{text}");
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "crba_ns",
        "nle_ns",
        "aba_ns",
        "crba_nle_solve_ns",
        "frame_jacobian_ns",
        "aba_derivatives_ns",
        "rnea_derivatives_ns",
    ] {
        assert!(doc[key].as_f64().unwrap() > 0.0, "{key}: {text}");
    }
    assert_eq!(doc["nv"], 9);
    assert_eq!(doc["sink"], 1);
}

#[test]
fn inertia_breaking_the_triangle_inequality_is_a_warning() {
    // The paper robot's spacecraft (1, 1, 2.42 kg·m²) is such a body, as many published ones.
    let o = bin()
        .arg("model")
        .arg("--urdf")
        .arg(robots().join("paper_planar.urdf"))
        .args(["--root", "planar", "--list"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("warning:")
            && err.contains("line 7: link \"spacecraft\"")
            && err.contains("triangle inequality"),
        "{err}"
    );
}

/// One refused input: the arguments after `model` and the fragments of the message.
struct Case {
    name: &'static str,
    args: Vec<String>,
    expects: Vec<String>,
}

fn corpus_dir() -> PathBuf {
    root().join("tests/bad_urdfs")
}

fn file_case(file: &'static str, expects: &[&str]) -> Case {
    let path = corpus_dir().join(file);
    Case {
        name: file,
        args: vec![
            "--urdf".to_string(),
            path.display().to_string(),
            "--list".to_string(),
        ],
        expects: std::iter::once(format!("{}:", path.display()))
            .chain(expects.iter().map(|s| s.to_string()))
            .collect(),
    }
}

/// Every file of the corpus with what its message must say (element and line).
fn corpus() -> Vec<Case> {
    vec![
        file_case("01_not_xml.urdf", &["line 1, column 1: not valid XML"]),
        file_case("02_truncated_xml.urdf", &["line 5", "never closed"]),
        file_case(
            "03_no_robot.urdf",
            &["line 2: the root element is <model>, expected <robot>"],
        ),
        file_case(
            "04_no_links.urdf",
            &["line 2: <robot name=\"bad\"> has no <link>"],
        ),
        file_case(
            "05_negative_mass.urdf",
            &["line 5: link \"arm\": mass -2.5 kg is negative"],
        ),
        file_case(
            "06_inertia_not_psd.urdf",
            &["line 7: link \"arm\"", "not positive semi-definite"],
        ),
        file_case(
            "07_nan_mass.urdf",
            &[
                "line 6: <link name=\"arm\"> <mass>: `value` = \"nan\"",
                "finite",
            ],
        ),
        file_case(
            "08_inf_origin.urdf",
            &["line 8: <joint name=\"j1\"> <origin>: `xyz` = \"0 inf 0\""],
        ),
        file_case(
            "09_zero_axis.urdf",
            &["line 8: joint \"j1\": the axis is zero"],
        ),
        file_case(
            "10_floating_joint.urdf",
            &["line 5: joint \"j_float\": type \"floating\" is unsupported"],
        ),
        file_case(
            "11_planar_joint.urdf",
            &["line 5: joint \"j_plane\": type \"planar\" is unsupported"],
        ),
        file_case(
            "12_missing_parent_link.urdf",
            &["line 5: joint \"j1\": parent link \"bse\" does not exist"],
        ),
        file_case(
            "13_missing_child_link.urdf",
            &["line 10: joint \"j2\": child link \"hand\" does not exist"],
        ),
        file_case(
            "14_duplicate_link.urdf",
            &["line 5: link \"arm\" is defined twice (first at line 4)"],
        ),
        file_case(
            "15_duplicate_joint.urdf",
            &["line 11: joint \"j1\" is defined twice (first at line 6)"],
        ),
        file_case("16_cycle.urdf", &["line 17: joint \"jc\" closes a cycle"]),
        file_case(
            "17_two_roots.urdf",
            &[
                "\"base\" at line 3",
                "\"other_base\" at line 5",
                "exactly one root",
            ],
        ),
        file_case(
            "18_two_parents.urdf",
            &["line 11: joint \"j2\": link \"hand\" already has a parent (joint \"j1\", line 6)"],
        ),
        file_case(
            "19_massless_subtree.urdf",
            &["line 6: joint \"j1\": its whole subtree has no mass or inertia"],
        ),
        file_case(
            "20_mimic_joint.urdf",
            &["line 17: joint \"finger2\": <mimic joint=\"finger1\"> is not supported"],
        ),
        file_case(
            "21_entity_bomb.urdf",
            &["line 2: <!DOCTYPE", "never expanded"],
        ),
        file_case(
            "22_external_entity.urdf",
            &["line 2: <!DOCTYPE", "never expanded or read"],
        ),
        file_case(
            "23_too_many_dofs.urdf",
            &[
                "line 505: joint \"j251\"",
                "more than 256 degrees of freedom",
            ],
        ),
        file_case(
            "24_unknown_joint_type.urdf",
            &[
                "line 5: <joint name=\"j_ball\">: `type` = \"ball\"",
                "revolute, continuous, prismatic or fixed",
            ],
        ),
        file_case(
            "25_missing_joint_type.urdf",
            &["line 5: <joint name=\"j1\">: missing attribute `type`"],
        ),
        file_case(
            "26_bad_vector.urdf",
            &[
                "line 8: <joint name=\"j1\"> <origin>: `xyz` = \"0 0\"",
                "three finite numbers",
            ],
        ),
        file_case(
            "27_joint_without_parent.urdf",
            &["line 5: <joint name=\"j1\">: missing <parent>"],
        ),
        file_case(
            "28_self_loop.urdf",
            &["line 10: joint \"j_self\" closes a cycle"],
        ),
        file_case(
            "29_prismatic_without_mass.urdf",
            &["line 10: joint \"slide\": its whole subtree has no mass"],
        ),
        file_case(
            "30_limits_reversed.urdf",
            &[
                "line 9: <joint name=\"j1\"> <limit>: `upper`",
                "upper >= lower",
            ],
        ),
        file_case(
            "31_bad_mass_text.urdf",
            &["line 6: <link name=\"arm\"> <mass>: `value` = \"2kg\""],
        ),
        file_case(
            "32_missing_inertia_attribute.urdf",
            &["line 7: <link name=\"arm\"> <inertia>: missing attribute `ixz`"],
        ),
        file_case(
            "33_massless_free_flyer.urdf",
            &["mass matrix is singular", "link \"base\" (v[0], line 3)"],
        ),
        file_case("34_not_utf8.urdf", &["line 3", "not UTF-8"]),
    ]
}

fn check(case: &Case) {
    let o = run_with_timeout(bin().arg("model").args(&case.args), Duration::from_secs(20))
        .unwrap_or_else(|| panic!("{}: did not finish in 20 s", case.name));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{}: {err}", case.name);
    assert!(
        o.stdout.is_empty(),
        "{}: wrote {:?}",
        case.name,
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(!err.contains("panicked"), "{}: {err}", case.name);
    assert_eq!(
        err.lines().count(),
        1,
        "{}: one message, got {err}",
        case.name
    );
    for e in &case.expects {
        assert!(
            err.contains(e.as_str()),
            "{}: expected {e:?} in {err}",
            case.name
        );
    }
}

#[test]
fn every_bad_urdf_of_the_corpus_is_refused_with_its_message() {
    let cases = corpus();
    // Every file of the directory is in the table, and at least 25 kinds.
    let mut files: Vec<String> = std::fs::read_dir(corpus_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".urdf"))
        .collect();
    files.sort();
    let listed: Vec<&str> = cases.iter().map(|c| c.name).collect();
    assert_eq!(files, listed);
    assert!(cases.len() >= 25);
    for case in &cases {
        check(case);
    }
}

#[test]
fn the_external_entity_is_never_read() {
    // The entity names a readable file; its contents never appear, and the refusal comes
    // from the declaration itself.
    let passwd = std::fs::read_to_string("/etc/passwd").unwrap_or_default();
    let first = passwd.lines().next().unwrap_or("root:x:0:0");
    let o = bin()
        .arg("model")
        .arg("--urdf")
        .arg(corpus_dir().join("22_external_entity.urdf"))
        .arg("--list")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(!stderr(&o).contains(first) && !String::from_utf8_lossy(&o.stdout).contains(first));
}

#[test]
fn missing_file_huge_file_unknown_frame_and_bad_states_are_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let huge = dir.path().join("huge.urdf");
    {
        // 9 MiB: a valid robot followed by a long comment.
        let mut text =
            String::from("<?xml version=\"1.0\"?>\n<robot name=\"big\"><link name=\"a\"/><!--");
        text.push_str(&"x".repeat(9 * 1024 * 1024));
        text.push_str("--></robot>\n");
        std::fs::write(&huge, text).unwrap();
    }
    let arm3 = robots().join("freeflyer_arm3.urdf").display().to_string();
    let s = |x: &str| x.to_string();
    let cases = vec![
        Case {
            name: "missing file",
            args: vec![
                s("--urdf"),
                corpus_dir()
                    .join("00_no_such_file.urdf")
                    .display()
                    .to_string(),
                s("--list"),
            ],
            expects: vec![s("00_no_such_file.urdf: cannot read")],
        },
        Case {
            name: "huge file",
            args: vec![s("--urdf"), huge.display().to_string(), s("--list")],
            expects: vec![
                s("huge.urdf"),
                s("too large for a URDF file (limit 8388608 bytes)"),
            ],
        },
        Case {
            name: "unknown frame",
            args: vec![
                s("--urdf"),
                arm3.clone(),
                s("--q"),
                s("0,0,0,0,0,0,1,0,0,0"),
                s("--v"),
                s("0,0,0,0,0,0,0,0,0"),
                s("--frame"),
                s("gripper"),
            ],
            expects: vec![s("no frame named \"gripper\""), s("`ee`")],
        },
        Case {
            name: "quaternion not unit",
            args: vec![
                s("--urdf"),
                arm3.clone(),
                s("--q"),
                s("0,0,0,0,0,0,1.1,0,0,0"),
                s("--v"),
                s("0,0,0,0,0,0,0,0,0"),
            ],
            expects: vec![s("--q"), s("norm 1.1"), s("unit quaternion")],
        },
        Case {
            name: "q too short",
            args: vec![
                s("--urdf"),
                arm3.clone(),
                s("--q"),
                s("0,0,0,1"),
                s("--v"),
                s("0,0,0,0,0,0,0,0,0"),
            ],
            expects: vec![
                s("--q = 0,0,0,1"),
                s(
                    "10 comma-separated finite numbers (x, y, z, qx, qy, qz, qw, then 3 joints), got 4",
                ),
            ],
        },
        Case {
            name: "v not a number",
            args: vec![
                s("--urdf"),
                arm3.clone(),
                s("--q"),
                s("0,0,0,0,0,0,1,0,0,0"),
                s("--v"),
                s("0,0,0,0,0,0,0,0,x"),
            ],
            expects: vec![
                s("--v = 0,0,0,0,0,0,0,0,x"),
                s("9 comma-separated finite numbers"),
            ],
        },
        Case {
            name: "unknown root",
            args: vec![
                s("--urdf"),
                arm3.clone(),
                s("--root"),
                s("floating-base"),
                s("--list"),
            ],
            expects: vec![
                s("--root = floating-base"),
                s("free-flyer, planar or fixed"),
            ],
        },
        Case {
            name: "scenario with urdf",
            args: vec![
                s("--urdf"),
                arm3,
                s("--list"),
                root().join("configs/paper.toml").display().to_string(),
            ],
            expects: vec![s("no scenario with --urdf")],
        },
        Case {
            name: "derivatives of the paper's robot",
            args: vec![
                s("--q"),
                s("0,0,0,0,0,0"),
                s("--qd"),
                s("0,0,0,0,0,0"),
                s("--derivatives"),
            ],
            expects: vec![s("--derivatives"), s("--urdf FILE with it")],
        },
    ];
    for case in &cases {
        check(case);
    }
    // bench-dynamics refuses a bad frame the same way.
    let o = bin()
        .args(["bench-dynamics", "--urdf"])
        .arg(robots().join("freeflyer_arm3.urdf"))
        .args(["--frame", "nope", "--calls", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(o.stdout.is_empty() && stderr(&o).contains("no frame named \"nope\""));
}
