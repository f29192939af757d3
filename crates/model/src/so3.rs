//! Rotations as rotation vectors: the exponential and logarithm of SO(3) and the inverse
//! right Jacobian with its time derivative, for orientation errors `e = log(R_dᵀ R)` whose
//! rate is exact.
//!
//! With `R_e = R_dᵀ R` and the body-frame relative rate `ω_e = Rᵀ(ω − ω_d)` (`Ṙ_e = R_e
//! [ω_e]×`; `ω`, `ω_d` world-frame angular velocities), the error's rate is
//! `ė = J_r⁻¹(e) ω_e`, where `J_r⁻¹(φ) = I + ½[φ]× + c(θ)[φ]×²`,
//! `c(θ) = 1/θ² − (1 + cos θ)/(2 θ sin θ)`, `θ = ‖φ‖` (Chirikjian, *Stochastic Models,
//! Information Theory, and Lie Groups* II, §10.6; Solà et al., "A micro Lie theory", 2018,
//! eq. (144)). Near `θ = 0` the series `c = 1/12 + θ²/720 + θ⁴/30240` is used.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// `[a]×`, the cross-product matrix.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// `exp([φ]×)` of a rotation vector `φ` `[rad]`.
pub fn exp(phi: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::new(*phi)
}

/// `log(R)`: the rotation vector `φ` with `exp([φ]×) = R`, `‖φ‖ ∈ [0, π]`, through the
/// unit quaternion `(w, v)` of `R` (Shepperd's method): `φ = 2 atan2(‖v‖, w) v/‖v‖` for the
/// shorter of `±(w, v)` — accurate at small angles, where `acos((tr R − 1)/2)` is not.
pub fn log(r: &Rotation3<f64>) -> Vector3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(r);
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let s = v.norm();
    if s < 1e-300 {
        return Vector3::zeros();
    }
    let theta = 2.0 * s.atan2(w);
    // θ/s → 2/w as s → 0: the ratio is well conditioned either way.
    v * (theta / s)
}

/// `log` of a rotation given as a matrix (orthonormal, det +1).
pub fn log_matrix(r: &Matrix3<f64>) -> Vector3<f64> {
    log(&Rotation3::from_matrix_unchecked(*r))
}

/// Below this angle `c(θ)` and `c'(θ)/θ` come from their series (the closed forms cancel:
/// `2/θ³` against `c'`'s `O(θ)`, a relative error of about `2e-13/θ⁴`); the first omitted
/// terms are about 1e-10 of `c'/θ` there and below 1e-15 of `c`.
const SERIES_BELOW: f64 = 0.3;

/// `c(θ)` of `J_r⁻¹` and `c'(θ)/θ` (for the time derivative).
fn coefficients(theta: f64) -> (f64, f64) {
    if theta < SERIES_BELOW {
        let t2 = theta * theta;
        // From cot x = 1/x − x/3 − x³/45 − 2x⁵/945 − x⁷/4725 − 2x⁹/93555 − …, x = θ/2:
        // c = 1/12 + θ²/720 + θ⁴/30240 + θ⁶/1209600 + θ⁸/47900160,
        // c'/θ = 1/360 + θ²/7560 + θ⁴/201600 + θ⁶/5987520.
        (
            1.0 / 12.0
                + t2 * (1.0 / 720.0
                    + t2 * (1.0 / 30240.0 + t2 * (1.0 / 1_209_600.0 + t2 / 47_900_160.0))),
            1.0 / 360.0 + t2 * (1.0 / 7560.0 + t2 * (1.0 / 201_600.0 + t2 / 5_987_520.0)),
        )
    } else {
        let (s, c) = theta.sin_cos();
        let t2 = theta * theta;
        let coef = 1.0 / t2 - (1.0 + c) / (2.0 * theta * s);
        // (1 + cos θ)/(2 θ sin θ) = cot(θ/2)/(2θ), whose derivative is
        // −(θ + sin θ)/(2 θ² (1 − cos θ)).
        // 1 − cos θ = 2 sin²(θ/2), without cancellation.
        let half = (0.5 * theta).sin();
        let d = -2.0 / (t2 * theta) + (theta + s) / (4.0 * t2 * half * half);
        (coef, d / theta)
    }
}

/// `J_r⁻¹(φ)`, the inverse right Jacobian of SO(3).
pub fn right_jacobian_inv(phi: &Vector3<f64>) -> Matrix3<f64> {
    let k = skew(phi);
    let (c, _) = coefficients(phi.norm());
    Matrix3::identity() + k * 0.5 + k * k * c
}

/// `d/dt J_r⁻¹(φ(t))` for `φ̇ = phi_dot`: `½[φ̇]× + c([φ̇]×[φ]× + [φ]×[φ̇]×) + (c'/θ)(φ·φ̇)[φ]×²`.
pub fn right_jacobian_inv_rate(phi: &Vector3<f64>, phi_dot: &Vector3<f64>) -> Matrix3<f64> {
    let (k, kd) = (skew(phi), skew(phi_dot));
    let (c, dc_over_theta) = coefficients(phi.norm());
    kd * 0.5 + (kd * k + k * kd) * c + k * k * (dc_over_theta * phi.dot(phi_dot))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_inverts_exp_and_the_jacobian_maps_body_rates_to_log_rates() {
        for (phi, w) in [
            (Vector3::new(0.3, -0.2, 0.5), Vector3::new(0.7, 0.1, -0.4)),
            (
                Vector3::new(1e-5, 2e-5, -1e-5),
                Vector3::new(-0.2, 0.3, 0.9),
            ),
            (Vector3::new(0.0, 0.0, 2.9), Vector3::new(0.5, -0.5, 0.25)),
            (Vector3::new(3e-9, -1e-9, 2e-9), Vector3::new(0.1, 0.2, 0.3)),
        ] {
            let r = exp(&phi);
            // Relative accuracy at every angle, tiny ones included.
            assert!(
                (log(&r) - phi).norm() <= 1e-12 * phi.norm(),
                "{phi}: {}",
                log(&r)
            );
            // d/dt log(R exp(t [ω]×)) at t = 0 is J_r⁻¹(φ) ω (central differences).
            let h = 1e-6;
            let at = |t: f64| log(&(r * exp(&(w * t))));
            let fd = (at(h) - at(-h)) / (2.0 * h);
            let an = right_jacobian_inv(&phi) * w;
            assert!((fd - an).norm() < 1e-7, "{phi}: {fd} vs {an}");
        }
    }

    #[test]
    fn jacobian_rate_matches_finite_differences() {
        for (phi, phi_dot) in [
            (Vector3::new(0.3, -0.2, 0.5), Vector3::new(0.7, 0.1, -0.4)),
            (
                Vector3::new(2e-4, -1e-4, 3e-4),
                Vector3::new(0.2, 0.6, -0.1),
            ),
            (
                Vector3::new(0.06, 0.05, -0.03),
                Vector3::new(0.2, -0.6, 0.3),
            ),
            (Vector3::new(1.2, 0.4, -2.0), Vector3::new(-0.3, 0.2, 0.5)),
        ] {
            let h = 1e-6;
            let fd = (right_jacobian_inv(&(phi + phi_dot * h))
                - right_jacobian_inv(&(phi - phi_dot * h)))
                / (2.0 * h);
            let an = right_jacobian_inv_rate(&phi, &phi_dot);
            assert!((fd - an).norm() < 1e-7, "{phi}: {fd} vs {an}");
        }
    }

    #[test]
    fn series_and_closed_form_agree_at_the_switch() {
        let (a, da) = coefficients(SERIES_BELOW * (1.0 - 1e-12));
        let (b, db) = coefficients(SERIES_BELOW * (1.0 + 1e-12));
        assert!(
            (a - b).abs() < 1e-13 * a && (da - db).abs() < 1e-8 * da,
            "{a} {b} {da} {db}"
        );
    }
}
