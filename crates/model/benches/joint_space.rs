//! The joint-space algebra of the multibody model — factorise the mass matrix and solve
//! `M x = b` — with three back-ends, on robots of nv = 6 … 40 (a free-flyer carrying one
//! chain, and one carrying two equal branches):
//!
//! - `ltdl`: this crate's sparse `Lᵀ D L` (Featherstone §6.5), in place in `Data`;
//! - `nalgebra`: `DMatrix` + `Cholesky` (dense `L Lᵀ`), buffers reused;
//! - `faer`: `cholesky_in_place` + `solve_in_place` (dense `L Lᵀ`), buffers reused.
//!
//! `cargo bench -p spacemanip-model --bench joint_space`; docs/model.md has the figures.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltParams, LltRegularization};
use faer::{Mat, Par, Spec};
use spacemanip_model::multibody::{self, Data, Model, RootJoint};

/// A free-flyer hub carrying `branches` chains of `per_branch` revolute joints.
fn robot(branches: usize, per_branch: usize) -> Model {
    let inertial = |m: f64| {
        format!(
            "<inertial><origin xyz=\"0.1 0.01 0\"/><mass value=\"{m}\"/><inertia ixx=\"0.01\" ixy=\"0.001\" ixz=\"0\" iyy=\"0.02\" iyz=\"0\" izz=\"0.025\"/></inertial>"
        )
    };
    let mut s = format!(
        "<robot name=\"bench\"><link name=\"hub\">{}</link>",
        inertial(50.0)
    );
    let axes = ["0 0 1", "0 1 0", "1 0 0"];
    for b in 0..branches {
        let mut parent = "hub".to_string();
        for k in 0..per_branch {
            let child = format!("b{b}_l{k}");
            s += &format!(
                "<joint name=\"b{b}_j{k}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{child}\"/><origin xyz=\"0.2 {} 0\" rpy=\"0.1 0 0\"/><axis xyz=\"{}\"/></joint><link name=\"{child}\">{}</link>",
                0.1 * b as f64,
                axes[k % 3],
                inertial(2.0 - 0.02 * k as f64)
            );
            parent = child;
        }
    }
    s += "</robot>";
    Model::from_urdf_str(&s, RootJoint::FreeFlyer).unwrap()
}

fn bench(c: &mut Criterion) {
    for (topology, branches) in [("chain", 1usize), ("two_branches", 2)] {
        let mut group = c.benchmark_group(format!("joint_space/{topology}"));
        for nv in [6usize, 9, 12, 18, 24, 30, 40] {
            let joints = nv - 6;
            if joints % branches != 0 {
                continue;
            }
            let model = robot(branches, joints / branches);
            assert_eq!(model.nv(), nv);
            let mut data = Data::new(&model);
            let mut q = model.neutral().as_slice().to_vec();
            for (k, x) in q.iter_mut().enumerate().skip(7) {
                *x = 0.3 * (k as f64).sin();
            }
            let m = multibody::crba(&model, &mut data, &q).clone();
            let b: Vec<f64> = (0..nv).map(|k| 1.0 + 0.1 * k as f64).collect();

            let mut x = b.clone();
            group.bench_with_input(BenchmarkId::new("ltdl", nv), &nv, |bench, _| {
                bench.iter(|| {
                    multibody::ltdl_factor(&model, &mut data).unwrap();
                    x.copy_from_slice(&b);
                    multibody::ltdl_solve(&model, &data, &mut x);
                    black_box(x[0])
                })
            });

            let mut buf = nalgebra::DMatrix::<f64>::zeros(nv, nv);
            let mut rhs = nalgebra::DVector::<f64>::zeros(nv);
            group.bench_with_input(BenchmarkId::new("nalgebra", nv), &nv, |bench, _| {
                bench.iter(|| {
                    let mut a = std::mem::take(&mut buf);
                    a.copy_from(&m);
                    let chol = nalgebra::Cholesky::new(a).unwrap();
                    rhs.copy_from_slice(&b);
                    chol.solve_mut(&mut rhs);
                    buf = chol.unpack_dirty();
                    black_box(rhs[0])
                })
            });

            let mut fa = Mat::<f64>::zeros(nv, nv);
            let mut fb = Mat::<f64>::zeros(nv, 1);
            let params: Spec<LltParams, f64> = Default::default();
            let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
                nv,
                Par::Seq,
                params,
            )
            .or(faer::linalg::cholesky::llt::solve::solve_in_place_scratch::<f64>(nv, 1, Par::Seq));
            let mut mem = MemBuffer::new(req);
            group.bench_with_input(BenchmarkId::new("faer", nv), &nv, |bench, _| {
                bench.iter(|| {
                    for j in 0..nv {
                        for i in 0..nv {
                            fa[(i, j)] = m[(i, j)];
                        }
                        fb[(j, 0)] = b[j];
                    }
                    let stack = MemStack::new(&mut mem);
                    faer::linalg::cholesky::llt::factor::cholesky_in_place(
                        fa.as_mut(),
                        LltRegularization::default(),
                        Par::Seq,
                        stack,
                        params,
                    )
                    .unwrap();
                    let stack = MemStack::new(&mut mem);
                    faer::linalg::cholesky::llt::solve::solve_in_place(
                        fa.as_ref(),
                        fb.as_mut(),
                        Par::Seq,
                        stack,
                    );
                    black_box(fb[(0, 0)])
                })
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .sample_size(30);
    targets = bench
}
criterion_main!(benches);
