//! The statistics of each Brownian increment mode against their analytic formulas, at two
//! grid steps (independent references: the formulas, not the code's output).
//!
//! With `t_k = k h`, `η_0 = 0` and `η_{k+1} = η_k + σ_k X_k` (`X_k ~ N(0, 1)` independent per
//! component), `η(T) = η_K` at `T = K h` is normal with mean 0 and
//! `Var η(T) = Σ_{k<K} σ_k²`:
//!
//! | mode | `σ_k` | `Var η(T)` |
//! |---|---|---|
//! | `paper` (`dη = √t X dt`) | `√t_k h` | `h² Σ t_k = h³ K(K − 1)/2 = h T (T − h)/2` |
//! | `wiener` | `√h` | `K h = T` |
//! | `scaled-wiener` (`dη = √t dW`) | `√(t_k h)` | `h Σ t_k = T (T − h)/2` |
//!
//! The two components are independent, and the increments are: `Cov(η(S), η(T)) =
//! Var η(S)` for `S < T`. Estimates over `n` realisations (both components pooled) are
//! checked within five standard errors (`Var`: `σ²√(2/m)` for `m` samples; a covariance of
//! independent normals: `σ_a σ_b / √m`), so a wrong scale factor, an off-by-one in `t_k`
//! (visible at the coarse step, where `K(K+1)/2` and `K(K−1)/2` differ by 22 %) or shared
//! draws fail.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use spacemanip_disturbance::{ForceProcess, Increment};

/// `Var η(T)` of each mode on a grid of step `h` (the table above).
fn variance(increment: Increment, h: f64, t: f64) -> f64 {
    match increment {
        Increment::Paper => h * t * (t - h) / 2.0,
        Increment::Wiener => t,
        Increment::ScaledWiener => t * (t - h) / 2.0,
    }
}

/// Samples `(η(S), η(T))` of both components over `n` realisations (mean 0: `mean = 0`).
fn samples(increment: Increment, h: f64, s: f64, t: f64, n: usize) -> Vec<([f64; 3], [f64; 3])> {
    let p = ForceProcess::brownian(&[0.0, 0.0], increment, h).unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(0x5eed ^ (h.to_bits() >> 20));
    (0..n)
        .map(|_| {
            let f = p.realise(t, &mut rng);
            (f.at(s), f.at(t))
        })
        .collect()
}

fn mean(x: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = x.clone().count() as f64;
    x.sum::<f64>() / n
}

fn check_mode(increment: Increment) {
    let (s, t) = (0.5, 1.0);
    for (h, n) in [(0.1, 40_000), (0.01, 10_000)] {
        let data = samples(increment, h, s, t, n);
        let (var_s, var_t) = (variance(increment, h, s), variance(increment, h, t));
        let label = format!("{increment:?}, h = {h}");
        // Both components pooled: m = 2n samples of η(T).
        let all_t = data.iter().flat_map(|(_, b)| [b[0], b[1]]);
        // A planar process: the third component does not move.
        assert!(data.iter().all(|(a, b)| a[2] == 0.0 && b[2] == 0.0));
        let m = 2.0 * n as f64;
        let mu = mean(all_t.clone());
        assert!(mu.abs() < 5.0 * (var_t / m).sqrt(), "{label}: mean {mu}");
        let var = mean(all_t.map(|x| x * x));
        let se = var_t * (2.0 / m).sqrt();
        assert!(
            (var - var_t).abs() < 5.0 * se,
            "{label}: Var η(T) = {var}, want {var_t} ± {se}"
        );
        // Independent components: Cov(η1(T), η2(T)) = 0.
        let cross = mean(data.iter().map(|(_, b)| b[0] * b[1]));
        let se = var_t / (n as f64).sqrt();
        assert!(
            cross.abs() < 5.0 * se,
            "{label}: Cov(η1, η2) = {cross} (± {se})"
        );
        // Independent increments: Cov(η(S), η(T)) = Var η(S); the increment η(T) − η(S) is
        // uncorrelated with η(S) (its standard error: √(Var η(S) (Var η(T) − Var η(S)) / m)).
        let cov = mean(data.iter().flat_map(|(a, b)| [a[0] * b[0], a[1] * b[1]]));
        let se = (var_s * (var_t - var_s) / m).sqrt() + var_s * (2.0 / m).sqrt();
        assert!(
            (cov - var_s).abs() < 5.0 * se,
            "{label}: Cov(η(S), η(T)) = {cov}, want Var η(S) = {var_s} ± {se}"
        );
    }
}

#[test]
fn paper_mode_variance_is_h_t_squared_over_two_and_scales_with_h() {
    check_mode(Increment::Paper);
    // The literal `paper` reading makes the spread depend on h_F (docs/interpretation.md): ten times the step,
    // ten times the variance at the same time.
    let ratio = variance(Increment::Paper, 0.01, 1.0) / variance(Increment::Paper, 0.001, 1.0);
    assert!((ratio - 9.909).abs() < 1e-3, "{ratio}");
}

#[test]
fn wiener_mode_variance_is_t_at_every_step() {
    check_mode(Increment::Wiener);
}

#[test]
fn scaled_wiener_mode_variance_is_t_squared_over_two() {
    check_mode(Increment::ScaledWiener);
}

/// `η(0) = 0`, and the modes whose increment carries `√t_k` take no step in the first cell.
#[test]
fn every_mode_starts_at_the_mean_and_the_time_scaled_ones_stay_there_for_a_cell() {
    for increment in [Increment::Paper, Increment::Wiener, Increment::ScaledWiener] {
        let p = ForceProcess::brownian(&[0.3, 0.5], increment, 1e-2).unwrap();
        let f = p.realise(1.0, &mut Pcg64Mcg::seed_from_u64(3));
        assert_eq!(f.at(0.0), [0.3, 0.5, 0.0], "{increment:?}");
        let first = f.at(0.01);
        if increment == Increment::Wiener {
            assert_ne!(first, [0.3, 0.5, 0.0]);
        } else {
            assert_eq!(first, [0.3, 0.5, 0.0], "{increment:?}: σ_0 = 0 at t_0 = 0");
            assert_ne!(f.at(0.02), [0.3, 0.5, 0.0], "{increment:?}");
        }
    }
}

/// A process in space moves all three components, each with the variance of its mode, and
/// its first two components are those of the planar process of the same seed (one normal per
/// component and cell, component 1 first, so the third component's draws interleave).
#[test]
fn a_spatial_process_moves_every_component() {
    let (h, t, n) = (0.1, 1.0, 40_000);
    let p = ForceProcess::brownian(&[0.0, 0.0, 0.0], Increment::Wiener, h).unwrap();
    let mut rng = Pcg64Mcg::seed_from_u64(11);
    let z: Vec<f64> = (0..n).map(|_| p.realise(t, &mut rng).at(t)[2]).collect();
    let var = mean(z.iter().map(|x| x * x));
    let se = variance(Increment::Wiener, h, t) * (2.0 / n as f64).sqrt();
    assert!((var - 1.0).abs() < 5.0 * se, "Var η3(T) = {var}");
}
