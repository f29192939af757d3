//! The multibody algorithms on the reference robots of `compare_pinocchio.py` (chains and
//! trees, free-flying, planar and fixed bases, prismatic and fixed joints): CRBA, nle, ABA,
//! CRBA + nle + sparse solve, forward kinematics + one frame Jacobian, the ABA and RNEA
//! derivatives (the calls `spacemanip bench-dynamics` and Pinocchio's `bench_urdf` time;
//! `just bench-pinocchio` compares them), and `crba_nle` (M and C v from one kinematics
//! pass, the closed loop's call). Targets (issues 17, 26, 29): at most Pinocchio 4.1's time
//! on every call, half of it for CRBA, aiming at half for the derivatives.

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use spacemanip_model::multibody::{self, Data, Model, RootJoint};

fn bench(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/robots");
    for (file, root, frame) in [
        ("freeflyer_arm3.urdf", RootJoint::FreeFlyer, "ee"),
        ("freeflyer_arm3.urdf", RootJoint::Fixed, "ee"),
        ("paper_planar.urdf", RootJoint::Planar, "ee"),
        ("arm7_spacecraft.urdf", RootJoint::FreeFlyer, "tool0"),
        ("two_arm_hub.urdf", RootJoint::FreeFlyer, "left_ee"),
        ("tree_mixed.urdf", RootJoint::FreeFlyer, "left_ee"),
        ("tree_mixed.urdf", RootJoint::Fixed, "left_ee"),
        ("two_arm_hub.urdf", RootJoint::Planar, "left_ee"),
    ] {
        let model = Model::from_urdf_file(&dir.join(file), root).unwrap();
        let f = model.frame_id(frame).unwrap();
        let mut data = Data::new(&model);
        let mut q = model.neutral().as_slice().to_vec();
        for (k, x) in q.iter_mut().enumerate().skip(root.nq()) {
            *x = 0.4 * (1.0 + k as f64).sin();
        }
        let v: Vec<f64> = (0..model.nv()).map(|k| 0.3 * (k as f64).cos()).collect();
        let tau: Vec<f64> = (0..model.nv()).map(|k| 0.1 * k as f64).collect();
        let mut x = vec![0.0; model.nv()];
        let name = file.trim_end_matches(".urdf");
        let mut g = c.benchmark_group(format!("multibody/{name}/{}", root.name()));
        g.bench_function("crba", |b| {
            b.iter(|| black_box(multibody::crba(&model, &mut data, black_box(&q))[(0, 0)]))
        });
        g.bench_function("crba_nle", |b| {
            b.iter(|| {
                multibody::crba_nle(&model, &mut data, black_box(&q), &v);
                black_box(data.M()[(0, 0)] + data.tau()[0])
            })
        });
        g.bench_function("nle", |b| {
            b.iter(|| black_box(multibody::nle(&model, &mut data, black_box(&q), &v)[0]))
        });
        g.bench_function("aba", |b| {
            b.iter(|| black_box(multibody::aba(&model, &mut data, black_box(&q), &v, &tau)[0]))
        });
        g.bench_function("crba_nle_solve", |b| {
            b.iter(|| {
                multibody::crba(&model, &mut data, black_box(&q));
                let nle = multibody::nle(&model, &mut data, &q, &v);
                for k in 0..x.len() {
                    x[k] = tau[k] - nle[k];
                }
                multibody::ltdl_factor(&model, &mut data).unwrap();
                multibody::ltdl_solve(&model, &data, &mut x);
                black_box(x[0])
            })
        });
        g.bench_function("frame_jacobian", |b| {
            b.iter(|| {
                multibody::forward_kinematics(&model, &mut data, black_box(&q));
                black_box(multibody::frame_jacobian(&model, &mut data, f)[(0, 0)])
            })
        });
        g.bench_function("aba_derivatives", |b| {
            b.iter(|| {
                black_box(
                    multibody::aba_derivatives(&model, &mut data, black_box(&q), &v, &tau).0
                        [(0, 0)],
                )
            })
        });
        g.bench_function("rnea_derivatives", |b| {
            b.iter(|| {
                black_box(
                    multibody::rnea_derivatives(&model, &mut data, black_box(&q), &v, &tau).0
                        [(0, 0)],
                )
            })
        });
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
