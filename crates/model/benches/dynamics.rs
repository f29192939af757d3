//! One dynamics evaluation: `M`, `C q̇` (and the rest of [`Model::evaluate`]), then the
//! Cholesky solve for `q̈`. Target (issue 2): ≤ 0.3 µs on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use spacemanip_model::{Model, Params, Vec6, Vec11};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let model = Model::new(Params::default()).unwrap();
    let q = Vec6::from([0.1, -0.2, 0.3, -0.458, 2.19, -0.161]);
    let qd = Vec6::from([0.01, 0.02, -0.03, 0.1, -0.2, 0.3]);
    let v = Vec11::from_fn(|i, _| 0.1 * i as f64);
    c.bench_function("dynamics: evaluate + solve qdd", |b| {
        b.iter(|| {
            let dy = model.evaluate(black_box(&q), black_box(&qd));
            black_box(dy.acceleration(black_box(&v), &Vec6::zeros()))
        })
    });
    c.bench_function("dynamics: M and C qd only", |b| {
        b.iter(|| {
            let dy = model.evaluate(black_box(&q), black_box(&qd));
            black_box((dy.M, dy.c_qd))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
