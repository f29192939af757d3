//! No algorithm of the multibody model allocates: a counting global allocator
//! ([`stats_alloc`]) watches every call after the workspace is built. A binary of its own
//! without the test harness, so that nothing else allocates beside it.

use std::alloc::System;
use std::path::Path;

use nalgebra::Vector3;
use spacemanip_model::multibody::{self, Data, Model, RootJoint};
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/robots");
    let mut checked = 0;
    for name in [
        "tree_mixed.urdf",
        "arm7_spacecraft.urdf",
        "paper_planar.urdf",
    ] {
        for root in [RootJoint::FreeFlyer, RootJoint::Planar, RootJoint::Fixed] {
            let model = Model::from_urdf_file(&dir.join(name), root).unwrap();
            let mut data = Data::new(&model);
            let frame = model
                .frame_id("ee")
                .or_else(|_| model.frame_id("left_ee"))
                .or_else(|_| model.frame_id("tool0"))
                .unwrap();
            let mut q = model.neutral().as_slice().to_vec();
            for (k, x) in q.iter_mut().enumerate().skip(model.root().nq()) {
                *x = 0.3 + 0.1 * k as f64;
            }
            let mut v: Vec<f64> = (0..model.nv()).map(|k| 0.2 - 0.05 * k as f64).collect();
            let tau: Vec<f64> = (0..model.nv()).map(|k| 0.1 * k as f64).collect();
            let mut buf = vec![0.0; model.nv()];
            let mut qb = vec![0.0; model.nq()];
            let region = Region::new(GLOBAL);
            for _ in 0..3 {
                multibody::forward_kinematics(&model, &mut data, &q);
                multibody::forward_kinematics_velocity(&model, &mut data, &q, &v);
                let _ = multibody::frame_placement(&model, &data, frame);
                let _ = multibody::frame_jdot_v(&model, &data, frame);
                let _ = multibody::frame_velocity(&model, &data, frame);
                let _ = multibody::center_of_mass(&model, &data);
                let _ = multibody::momentum(&model, &data);
                let _ = multibody::centroidal_momentum(&model, &data);
                let _ = multibody::kinetic_energy(&model, &data);
                multibody::frame_jacobian(&model, &mut data, frame);
                multibody::frame_force_to_generalized(
                    &model,
                    &data,
                    frame,
                    &Vector3::new(1.0, 2.0, 3.0),
                    &mut buf,
                );
                multibody::crba(&model, &mut data, &q);
                multibody::ltdl_factor(&model, &mut data).unwrap();
                multibody::nle(&model, &mut data, &q, &v);
                buf.copy_from_slice(&tau);
                multibody::ltdl_solve(&model, &data, &mut buf);
                multibody::rnea(&model, &mut data, &q, &v, &tau);
                multibody::aba(&model, &mut data, &q, &v, &tau);
                multibody::rnea_derivatives(&model, &mut data, &q, &v, &tau);
                multibody::aba_derivatives(&model, &mut data, &q, &v, &tau);
                multibody::frame_acceleration_derivatives(&model, &mut data, frame);
                let _ = multibody::momentum_rate(&model, &mut data, &q, &v, &tau);
                multibody::integrate(&model, &q, &v, 0.01, &mut qb);
                multibody::difference(&model, &q, &qb, &mut buf);
                multibody::integrate_rkmk4(&model, &mut data, &mut q, &mut v, &tau, 1e-3);
            }
            let stats = region.change();
            if stats.allocations + stats.reallocations != 0 {
                eprintln!("{name} {root:?}: {stats:?}");
                println!("no_alloc: 0 passed, 1 failed");
                std::process::exit(1);
            }
            checked += 1;
        }
    }
    println!("no_alloc: {checked} passed, 0 failed");
}
