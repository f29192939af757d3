//! `spacemanip model --urdf FILE …` and `spacemanip bench-dynamics --urdf FILE …`: any
//! robot's dynamics from a URDF file ([`spacemanip_model::multibody`]), as JSON, and their
//! timing side by side with Pinocchio's `bench_urdf` (same calls, same protocol).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::{RngExt, SeedableRng};
use serde_json::json;
use spacemanip_model::multibody::{self, Data, FrameKind, Model, RootJoint};

use crate::console::Console;
use spacemanip_scenario::error::InputError;

/// A failed URDF command: the model's own error (with the file) or a bad argument.
#[derive(Debug, thiserror::Error)]
pub enum UrdfCmdError {
    /// The URDF file could not be used.
    #[error("{}", located(path, source))]
    Model {
        /// The URDF file.
        path: PathBuf,
        /// What the model crate says (element, line, value).
        source: spacemanip_model::Error,
    },
    /// A bad command-line argument.
    #[error(transparent)]
    Input(#[from] InputError),
}

fn located(path: &Path, e: &spacemanip_model::Error) -> String {
    use spacemanip_model::Error as E;
    match e {
        // These already name the file.
        E::Io { .. } | E::FileTooLarge { .. } => e.to_string(),
        _ => format!("{}: {e}", path.display()),
    }
}

/// The options of `spacemanip model --urdf`.
#[derive(Debug, Clone, Default)]
pub struct ModelArgs {
    /// The URDF file.
    pub urdf: PathBuf,
    /// `free-flyer` (default), `planar` or `fixed`.
    pub root: String,
    /// The configuration, comma-separated (dim nq).
    pub q: Option<String>,
    /// The generalised velocity, comma-separated (dim nv).
    pub v: Option<String>,
    /// The generalised force for ABA (dim nv; default zero).
    pub tau: Option<String>,
    /// A frame (link or joint name) for `frame_position` and `frame_J`.
    pub frame: Option<String>,
    /// Print the joints (with their q and v indices) and the frames instead.
    pub list: bool,
    /// Also print the analytic derivatives of ABA (at `tau`) and RNEA (at `a = ddq`).
    pub derivatives: bool,
}

fn load(path: &Path, root: &str, console: &dyn Console) -> Result<Model, UrdfCmdError> {
    let root = RootJoint::from_name(root).map_err(|_| InputError::Argument {
        name: "--root".to_string(),
        value: root.to_string(),
        expected: "free-flyer, planar or fixed".to_string(),
    })?;
    let model = Model::from_urdf_file(path, root).map_err(|source| UrdfCmdError::Model {
        path: path.to_path_buf(),
        source,
    })?;
    for w in model.warnings() {
        console.note(&format!("warning: {}: {w}", path.display()));
    }
    Ok(model)
}

/// Parses `a,b,…` into `n` finite numbers.
fn parse_list(name: &str, text: &str, n: usize, layout: &str) -> Result<Vec<f64>, InputError> {
    let bad = |expected: String| InputError::Argument {
        name: name.to_string(),
        value: text.to_string(),
        expected,
    };
    let what = format!("{n} comma-separated finite numbers ({layout})");
    let v: Vec<f64> = if text.trim().is_empty() {
        Vec::new()
    } else {
        text.split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad(what.clone()))?
    };
    if v.len() != n {
        return Err(bad(format!("{what}, got {}", v.len())));
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(bad(what));
    }
    Ok(v)
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| (0..m.ncols()).map(|c| m[(r, c)]).collect())
        .collect()
}

fn frame_id(model: &Model, path: &Path, name: &str) -> Result<usize, UrdfCmdError> {
    model.frame_id(name).map_err(|source| UrdfCmdError::Model {
        path: path.to_path_buf(),
        source,
    })
}

/// `spacemanip model --urdf FILE …`: prints the model at one state as JSON (`nq`, `nv`,
/// `M` rows, `nle`, `ddq`, `com`, `h`, with a frame `frame_position`, `frame_J` rows, and
/// with `derivatives` `ddq_dq`, `ddq_dv`, `Minv` (ABA at `tau`) and `dtau_dq`, `dtau_dv`
/// (RNEA at `a = ddq`), each nv × nv as rows), or with `--list` the joints and frames.
/// Nothing is printed on error.
///
/// # Errors
/// A bad URDF, root, frame, or state (wrong length, non-finite, quaternion not unit).
pub fn model(args: &ModelArgs, console: &dyn Console) -> Result<(), UrdfCmdError> {
    let model = load(&args.urdf, &args.root, console)?;
    if args.list {
        let text = listing(&model);
        console.result(text.strip_suffix('\n').unwrap_or(&text));
        return Ok(());
    }
    let missing = |name: &str, n: usize, layout: String| InputError::Argument {
        name: name.to_string(),
        value: "(missing)".to_string(),
        expected: format!("{n} comma-separated numbers ({layout})"),
    };
    let q_text = args
        .q
        .as_deref()
        .ok_or_else(|| missing("--q", model.nq(), model.q_layout()))?;
    let v_text = args
        .v
        .as_deref()
        .ok_or_else(|| missing("--v", model.nv(), model.v_layout()))?;
    let q = parse_list("--q", q_text, model.nq(), &model.q_layout())?;
    let v = parse_list("--v", v_text, model.nv(), &model.v_layout())?;
    let tau = match &args.tau {
        Some(t) => parse_list("--tau", t, model.nv(), "generalised forces")?,
        None => vec![0.0; model.nv()],
    };
    model
        .check_configuration(&q)
        .map_err(|e| InputError::Argument {
            name: "--q".to_string(),
            value: q_text.to_string(),
            expected: e.to_string(),
        })?;
    let frame = match &args.frame {
        Some(name) => Some(frame_id(&model, &args.urdf, name)?),
        None => None,
    };
    let mut data = Data::new(&model);
    let m = rows(multibody::crba(&model, &mut data, &q));
    let nle = multibody::nle(&model, &mut data, &q, &v)
        .as_slice()
        .to_vec();
    let ddq = multibody::aba(&model, &mut data, &q, &v, &tau)
        .as_slice()
        .to_vec();
    if !ddq.iter().all(|x| x.is_finite()) {
        return Err(InputError::Argument {
            name: "--q".to_string(),
            value: q_text.to_string(),
            expected: "a state where the mass matrix is positive definite".to_string(),
        }
        .into());
    }
    multibody::forward_kinematics_velocity(&model, &mut data, &q, &v);
    let com = multibody::center_of_mass(&model, &data);
    let h = multibody::momentum(&model, &data);
    let mut doc = json!({
        "urdf": args.urdf.display().to_string(),
        "root": model.root().name(),
        "nq": model.nq(),
        "nv": model.nv(),
        "q": q,
        "v": v,
        "tau": tau,
        "M": m,
        "nle": nle,
        "ddq": ddq,
        "com": com.as_slice(),
        "h": [h.linear.x, h.linear.y, h.linear.z, h.angular.x, h.angular.y, h.angular.z],
    });
    if let Some(f) = frame {
        let pos = multibody::frame_placement(&model, &data, f).translation;
        let jac = rows(multibody::frame_jacobian(&model, &mut data, f));
        doc["frame"] = json!(model.frames()[f].name);
        doc["frame_position"] = json!(pos.as_slice());
        doc["frame_J"] = json!(jac);
    }
    if args.derivatives {
        let (dq, dv, minv) = multibody::aba_derivatives(&model, &mut data, &q, &v, &tau);
        doc["ddq_dq"] = json!(rows(dq));
        doc["ddq_dv"] = json!(rows(dv));
        doc["Minv"] = json!(rows(minv));
        let (dq, dv, _) = multibody::rnea_derivatives(&model, &mut data, &q, &v, &ddq);
        doc["dtau_dq"] = json!(rows(dq));
        doc["dtau_dv"] = json!(rows(dv));
    }
    console.result(&serde_json::to_string_pretty(&doc).expect("JSON"));
    Ok(())
}

/// The joints with their `q`/`v` indices, limits and lines, then the frames.
pub fn listing(model: &Model) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "robot \"{}\", root {} on link \"{}\": nq = {}, nv = {}",
        model.name(),
        model.root().name(),
        model.root_link(),
        model.nq(),
        model.nv()
    );
    let (nqr, nvr) = (model.root().nq(), model.root().nv());
    let width = model
        .joints()
        .iter()
        .map(|j| j.name.len() + 2)
        .chain(std::iter::once("root_joint".len()))
        .max()
        .unwrap_or(0);
    if nqr > 0 {
        let what = match model.root() {
            RootJoint::FreeFlyer => {
                "x, y, z, qx, qy, qz, qw; v: base linear, angular velocity (base frame)"
            }
            _ => "x, y, theta; v: their world-frame rates",
        };
        let _ = writeln!(
            out,
            "  {:<width$}  {:<10}  q[0..{nqr}]  v[0..{nvr}]  ({what})",
            "root_joint",
            model.root().name()
        );
    }
    for j in model.joints() {
        let kind = match j.kind {
            multibody::urdf::UrdfJointType::Revolute => "revolute",
            multibody::urdf::UrdfJointType::Continuous => "continuous",
            multibody::urdf::UrdfJointType::Prismatic => "prismatic",
            multibody::urdf::UrdfJointType::Fixed => "fixed",
        };
        let a = j.axis.axis();
        let l = &j.limits;
        let _ = writeln!(
            out,
            "  {:<width$}  {kind:<10}  q[{}]  v[{}]  axis ({}, {}, {})  limits [{}, {}]  effort {}  velocity {}  (line {})",
            format!("\"{}\"", j.name),
            j.idx_q,
            j.idx_v,
            a.x,
            a.y,
            a.z,
            l.lower,
            l.upper,
            l.effort,
            l.velocity,
            j.line
        );
    }
    let _ = writeln!(out, "frames:");
    for f in model.frames() {
        let kind = match f.kind {
            FrameKind::Link => "link",
            FrameKind::Joint => "joint",
            FrameKind::FixedJoint => "fixed joint",
        };
        let _ = writeln!(out, "  \"{}\" ({kind}, body {})", f.name, f.body);
    }
    out
}

/// Random states as Pinocchio's `bench_urdf` draws them: positions uniform in `[−1, 1]`
/// (a uniformly random unit quaternion for a free-flyer), velocities and forces uniform in
/// `[−1, 1]`.
fn random_states(model: &Model, k: usize) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0x5eed);
    (0..k)
        .map(|_| {
            let mut q: Vec<f64> = (0..model.nq())
                .map(|_| rng.random_range(-1.0..=1.0))
                .collect();
            if model.root() == RootJoint::FreeFlyer {
                loop {
                    let c: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..=1.0));
                    let n2: f64 = c.iter().map(|x| x * x).sum();
                    if n2 > 1e-4 && n2 <= 1.0 {
                        let n = n2.sqrt();
                        for i in 0..4 {
                            q[3 + i] = c[i] / n;
                        }
                        break;
                    }
                }
            }
            let v = (0..model.nv())
                .map(|_| rng.random_range(-1.0..=1.0))
                .collect();
            let t = (0..model.nv())
                .map(|_| rng.random_range(-1.0..=1.0))
                .collect();
            (q, v, t)
        })
        .collect()
}

/// Best of 7 repetitions of `calls` calls, in nanoseconds per call.
fn ns_per_call(calls: usize, mut f: impl FnMut(usize) -> f64) -> (f64, f64) {
    let mut best = f64::INFINITY;
    let mut sink = 0.0;
    for _ in 0..7 {
        let t0 = Instant::now();
        for i in 0..calls {
            sink += f(std::hint::black_box(i));
        }
        let dt = t0.elapsed().as_secs_f64() * 1e9 / calls as f64;
        best = best.min(dt);
    }
    (best, sink)
}

/// `spacemanip bench-dynamics`: one JSON line with the nanoseconds per call of CRBA, nle,
/// ABA, CRBA + nle + the sparse `LᵀDL` solve, forward kinematics + one frame Jacobian, and
/// the analytic derivatives of ABA (at the state's `τ`) and RNEA (at `a = τ`'s draw, as
/// `bench_urdf` calls `computeRNEADerivatives`):
/// best of 7 repetitions of `calls` calls cycling over 64 random states, as Pinocchio's
/// `bench_urdf.cpp` times them.
///
/// # Errors
/// A bad URDF, root or frame.
pub fn bench_dynamics(
    urdf: &Path,
    root: &str,
    frame: &str,
    calls: usize,
    console: &dyn Console,
) -> Result<(), UrdfCmdError> {
    let model = load(urdf, root, console)?;
    let fid = frame_id(&model, urdf, frame)?;
    if calls == 0 {
        return Err(InputError::Argument {
            name: "--calls".to_string(),
            value: "0".to_string(),
            expected: "at least 1".to_string(),
        }
        .into());
    }
    const K: usize = 64;
    let states = random_states(&model, K);
    let mut data = Data::new(&model);
    let mut x = vec![0.0; model.nv()];
    let mut sink = 0.0;
    let (crba_ns, s) = ns_per_call(calls, |i| {
        let (q, _, _) = &states[i % K];
        multibody::crba(&model, &mut data, q)[(0, 0)]
    });
    sink += s;
    let (nle_ns, s) = ns_per_call(calls, |i| {
        let (q, v, _) = &states[i % K];
        multibody::nle(&model, &mut data, q, v)[0]
    });
    sink += s;
    let (aba_ns, s) = ns_per_call(calls, |i| {
        let (q, v, t) = &states[i % K];
        multibody::aba(&model, &mut data, q, v, t)[0]
    });
    sink += s;
    let (solve_ns, s) = ns_per_call(calls, |i| {
        let (q, v, t) = &states[i % K];
        multibody::crba(&model, &mut data, q);
        let nle = multibody::nle(&model, &mut data, q, v);
        for k in 0..x.len() {
            x[k] = t[k] - nle[k];
        }
        if multibody::ltdl_factor(&model, &mut data).is_err() {
            return f64::NAN;
        }
        multibody::ltdl_solve(&model, &data, &mut x);
        x[0]
    });
    sink += s;
    let (jac_ns, s) = ns_per_call(calls, |i| {
        let (q, _, _) = &states[i % K];
        multibody::forward_kinematics(&model, &mut data, q);
        multibody::frame_jacobian(&model, &mut data, fid)[(0, 0)]
    });
    sink += s;
    let (aba_d_ns, s) = ns_per_call(calls, |i| {
        let (q, v, t) = &states[i % K];
        multibody::aba_derivatives(&model, &mut data, q, v, t).0[(0, 0)]
    });
    sink += s;
    let (rnea_d_ns, s) = ns_per_call(calls, |i| {
        let (q, v, t) = &states[i % K];
        multibody::rnea_derivatives(&model, &mut data, q, v, t).0[(0, 0)]
    });
    sink += s;
    let round = |x: f64| (x * 10.0).round() / 10.0;
    let doc = json!({
        "urdf": urdf.display().to_string(),
        "root": model.root().name(),
        "nq": model.nq(),
        "nv": model.nv(),
        "crba_ns": round(crba_ns),
        "nle_ns": round(nle_ns),
        "aba_ns": round(aba_ns),
        "crba_nle_solve_ns": round(solve_ns),
        "frame_jacobian_ns": round(jac_ns),
        "aba_derivatives_ns": round(aba_d_ns),
        "rnea_derivatives_ns": round(rnea_d_ns),
        "sink": if sink.is_finite() { 1 } else { 0 },
    });
    console.result(&doc.to_string());
    Ok(())
}
