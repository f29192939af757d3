//! Integration tests of the disturbance crate: the statistics of each increment mode
//! against their formulas (`statistics`), and value stability (after rand's
//! `value_stability.rs`): one seeded realisation of each Brownian mode is pinned, so a
//! dependency bump that changes a random stream is caught (a regression snapshot).

mod statistics;

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use spacemanip_disturbance::{ForceProcess, Increment};

fn sample(increment: Increment) -> Vec<[f64; 2]> {
    let p = ForceProcess::brownian(&[0.3, 0.5], increment, 1e-3).unwrap();
    let s = p.realise(25.0, &mut Pcg64Mcg::seed_from_u64(42));
    [0.0, 0.0021, 0.5, 25.0]
        .iter()
        .map(|&t| {
            let [x, y, z] = s.at(t);
            assert_eq!(z, 0.0);
            [x, y]
        })
        .collect()
}

#[test]
fn paper_mode_is_pinned() {
    let want = [
        [0.3, 0.5],
        [0.2999789445324038, 0.4999798241990638],
        [0.30915290299492615, 0.4898656957351713],
        [-0.2826768906393005, 0.04356581015718258],
    ];
    assert_eq!(sample(Increment::Paper), want);
}

#[test]
fn wiener_mode_is_pinned() {
    let want = [
        [0.3, 0.5],
        [0.2852476508840806, 0.44149583492302996],
        [0.6573466218670279, -0.16216607177688247],
        [-4.36273658963827, -4.909937122616555],
    ];
    assert_eq!(sample(Increment::Wiener), want);
}

#[test]
fn scaled_wiener_mode_is_pinned() {
    let want = [
        [0.3, 0.5],
        [0.2993341676519616, 0.4993619851542348],
        [0.5894402066654336, 0.17952516021983045],
        [-18.1258611436504, -13.933716418769896],
    ];
    assert_eq!(sample(Increment::ScaledWiener), want);
}
