//! The desired task-space trajectory: the [`Trajectory`] trait and the paper's (26), with
//! analytic derivatives.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, U6};
use spacemanip_model::{TaskReference, Vec6};

/// A desired trajectory `p_d(t)` in a plant's task coordinates (`N` of them), with `ṗ_d` and
/// `p̈_d`.
pub trait Trajectory<N: Dim>: Send + Sync
where
    DefaultAllocator: Allocator<N>,
{
    /// `(p_d(t), ṗ_d(t), p̈_d(t))` at time `t` `[s]`.
    fn sample(&self, t: f64) -> TaskReference<N>;

    /// [`Trajectory::sample`] into `out` (a sample of this trajectory's size). By default
    /// the owned sample moved in (allocation-free for fixed sizes).
    fn sample_into(&self, t: f64, out: &mut TaskReference<N>) {
        *out = self.sample(t);
    }
}

/// The paper's trajectory (26), parametrised:
///
/// ```text
/// x_e = speed (t + e^{−t}) − speed + x_e0      x_c = speed (t + e^{−t}) − speed
/// y_e = y_e0 + amp sin(k t²)                   y_c = 0
/// φ_3 = phi3                                   θ   = 0
/// ```
///
/// with `k = π · 0.02 / 6` `[1/s²]`, in the extended task space `(x_e, y_e, φ_3, x_c, y_c, θ)`
/// of the paper's robot. [`PaperTrajectory::default`] holds the paper's values.
///
/// With the `serde` feature this is the `[trajectory]` section of a scenario file, every key
/// optional.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct PaperTrajectory {
    /// `x_e` offset `[m]`. Paper: 0.7077.
    pub x_e0: f64,
    /// `y_e` offset `[m]`. Paper: 0.5538.
    pub y_e0: f64,
    /// End-effector orientation `[rad]`. Paper: π/2.
    pub phi3: f64,
    /// Asymptotic speed of the drift along x `[m/s]`. Paper: 0.02.
    pub speed: f64,
    /// Amplitude of the y oscillation `[m]`. Paper: 0.05.
    pub amp: f64,
    /// Chirp rate `k` of `sin(k t²)` `[1/s²]`. Paper: `π · 0.02 / 6`.
    pub chirp: f64,
}

impl Default for PaperTrajectory {
    fn default() -> Self {
        Self {
            x_e0: 0.7077,
            y_e0: 0.5538,
            phi3: std::f64::consts::FRAC_PI_2,
            speed: 0.02,
            amp: 0.05,
            chirp: std::f64::consts::PI * 0.02 / 6.0,
        }
    }
}

impl PaperTrajectory {
    /// Every parameter finite.
    ///
    /// # Errors
    /// The name and value of the first that is not.
    pub fn validate(&self) -> Result<(), (&'static str, f64)> {
        [
            ("x_e0", self.x_e0),
            ("y_e0", self.y_e0),
            ("phi3", self.phi3),
            ("speed", self.speed),
            ("amp", self.amp),
            ("chirp", self.chirp),
        ]
        .into_iter()
        .find(|(_, v)| !v.is_finite())
        .map_or(Ok(()), Err)
    }

    /// `(p_d(t), ṗ_d(t), p̈_d(t))` at time `t` `[s]`.
    pub fn eval(&self, t: f64) -> (Vec6, Vec6, Vec6) {
        let ex = (-t).exp();
        let drift = self.speed * (t + ex) - self.speed;
        let drift_d = self.speed * (1.0 - ex);
        let drift_dd = self.speed * ex;
        let arg = self.chirp * t * t;
        let (s, c) = spacemanip_model::math::sin_cos(arg);
        let y = self.y_e0 + self.amp * s;
        let y_d = self.amp * c * 2.0 * self.chirp * t;
        let y_dd = self.amp * (2.0 * self.chirp * c - 4.0 * self.chirp * self.chirp * t * t * s);
        (
            Vec6::new(drift + self.x_e0, y, self.phi3, drift, 0.0, 0.0),
            Vec6::new(drift_d, y_d, 0.0, drift_d, 0.0, 0.0),
            Vec6::new(drift_dd, y_dd, 0.0, drift_dd, 0.0, 0.0),
        )
    }
}

impl Trajectory<U6> for PaperTrajectory {
    #[inline]
    fn sample(&self, t: f64) -> TaskReference<U6> {
        let (p, p_dot, p_ddot) = self.eval(t);
        TaskReference { p, p_dot, p_ddot }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_central_differences() {
        let tr = PaperTrajectory::default();
        let h = 1e-5;
        for &t in &[0.0, 0.3, 3.0, 10.0, 24.9] {
            let (_, pd, pdd) = tr.eval(t);
            let (p_plus, pd_plus, _) = tr.eval(t + h);
            let (p_minus, pd_minus, _) = tr.eval(t - h);
            assert!(((p_plus - p_minus) / (2.0 * h) - pd).amax() < 1e-9);
            assert!(((pd_plus - pd_minus) / (2.0 * h) - pdd).amax() < 1e-9);
        }
    }

    #[test]
    fn starts_at_the_papers_point() {
        let (p, pd, _) = PaperTrajectory::default().eval(0.0);
        assert!(
            (p - Vec6::new(0.7077, 0.5538, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0)).amax()
                < 1e-15
        );
        assert_eq!(pd, Vec6::zeros());
    }
}
