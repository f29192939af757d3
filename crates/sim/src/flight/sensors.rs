//! The flight computer's sensors: a noisy, quantised and biased copy of the true state at
//! each sample, drawn from the run's own sensor stream.
//!
//! The law's estimate is the measurement itself, sample by sample (no filter): base
//! position and attitude with white noise (a star tracker, a vision or metrology fix),
//! base velocities with white noise plus, on the angular rates, a gyro bias that random
//! walks, joint angles rounded to the encoder's resolution, and joint rates from
//! tachometers with white noise. Joint rates are *not* differenced from the quantised
//! angles: at 100 Hz an encoder of 1e-4 rad quantum gives a differenced rate with errors up
//! to `Δ/T = 0.01 rad/s` and half a period of lag, both of which the TSM law's `ė` feeds
//! straight into its sliding variable (12); a tachometer's white noise of the same size
//! has no lag and a known spread. A scenario that wants the worse estimate sets
//! `joint_rate_sigma` to `Δ/(T√6)`, the standard deviation of a difference of two
//! independent roundings.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use super::config::SensorConfig;

/// Where the base's coordinates sit in the tangent coordinates (the chart `ξ` and the
/// velocity `v`, both nv): base position first, then attitude, then the joints; and where
/// the joints sit in `q` (nq).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Base position coordinates (3 in 3-D, 2 planar, 0 for a fixed root).
    pub base_position: usize,
    /// Base attitude coordinates (3 in 3-D, 1 planar, 0 for a fixed root).
    pub base_attitude: usize,
    /// Index of the first joint in `q` (7 for a free-flyer's quaternion, 3 planar, 0 fixed).
    pub joints_in_q: usize,
}

impl Layout {
    /// The paper's robot: `q = (x_c, y_c, θ, y1, y2, y3)`.
    pub const PLANAR: Self = Self {
        base_position: 2,
        base_attitude: 1,
        joints_in_q: 3,
    };

    /// Tangent coordinates of the base.
    pub fn base(&self) -> usize {
        self.base_position + self.base_attitude
    }
}

/// The sensors of one run: their settings and the gyro bias.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensors {
    config: SensorConfig,
    layout: Layout,
    /// The angular-rate bias `[rad/s]` (base_attitude entries, at most 3).
    bias: [f64; 3],
}

fn normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    StandardNormal.sample(rng)
}

impl Sensors {
    /// Sensors with a zero initial bias.
    pub fn new(config: SensorConfig, layout: Layout) -> Self {
        Self {
            config,
            layout,
            bias: [0.0; 3],
        }
    }

    /// Measures in place: `xi`, `v` (nv each) hold the true chart coordinates and velocity
    /// and become the measured ones; `q_joint(j)` is joint `j`'s true coordinate (for the
    /// encoder's rounding of the absolute angle). The gyro bias walks by one period `period`
    /// `[s]` after the sample. Draws in a fixed order (base position, attitude, linear
    /// rates, angular rates, bias, joint rates), each only if its sigma is non-zero, so a
    /// scenario's sensor stream does not depend on the state.
    pub fn measure<R: Rng + ?Sized>(
        &mut self,
        xi: &mut [f64],
        v: &mut [f64],
        q_joint: impl Fn(usize) -> f64,
        period: f64,
        rng: &mut R,
    ) {
        let c = &self.config;
        let l = self.layout;
        let (np, nb) = (l.base_position, l.base());
        let noisy = |x: &mut [f64], sigma: f64, rng: &mut R| {
            if sigma > 0.0 {
                for xi in x {
                    *xi += sigma * normal(rng);
                }
            }
        };
        noisy(&mut xi[..np], c.base_position_sigma, rng);
        noisy(&mut xi[np..nb], c.base_attitude_sigma, rng);
        noisy(&mut v[..np], c.base_rate_sigma[0], rng);
        noisy(&mut v[np..nb], c.base_rate_sigma[1], rng);
        for (k, w) in v[np..nb].iter_mut().enumerate() {
            *w += self.bias[k];
        }
        if c.gyro_bias_walk > 0.0 {
            let step = c.gyro_bias_walk * period.sqrt();
            for b in &mut self.bias[..l.base_attitude] {
                *b += step * normal(rng);
            }
        }
        let quantum = c.joint_angle_quantum;
        if quantum > 0.0 {
            for (j, x) in xi[nb..].iter_mut().enumerate() {
                let q = q_joint(j);
                *x += (q / quantum).round() * quantum - q;
            }
        }
        noisy(&mut v[nb..], c.joint_rate_sigma, rng);
    }

    /// The current gyro bias `[rad/s]`.
    pub fn bias(&self) -> &[f64] {
        &self.bias[..self.layout.base_attitude]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Sample mean and standard deviation of each noise within their 99.9 % confidence
    /// bounds (mean: ±3.29 σ/√n; variance: χ² with n − 1 degrees of freedom, normal
    /// approximation ±3.29 √(2/(n−1))); the encoder's error uniform within ±Δ/2; the
    /// bias's increments of deviation σ √T.
    #[test]
    fn noise_mean_and_deviation_within_confidence_bounds() {
        let config = SensorConfig {
            base_position_sigma: 1e-3,
            base_attitude_sigma: 2e-3,
            base_rate_sigma: [3e-3, 4e-3],
            gyro_bias_walk: 0.0,
            joint_angle_quantum: 1e-3,
            joint_rate_sigma: 5e-3,
        };
        let mut s = Sensors::new(config, Layout::PLANAR);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        let n = 20_000;
        let truth_xi = [0.1, -0.2, 0.3, -0.458, 2.19, -0.161];
        let mut errs = vec![Vec::new(); 12];
        for k in 0..n {
            // Joint angles that sweep the encoder's cells.
            let mut t_xi = truth_xi;
            for j in 3..6 {
                t_xi[j] += k as f64 * 1.234_567e-4;
            }
            let (mut xi, mut v) = (t_xi, [0.0; 6]);
            s.measure(&mut xi, &mut v, |j| t_xi[3 + j], 0.01, &mut rng);
            for i in 0..6 {
                errs[i].push(xi[i] - t_xi[i]);
                errs[6 + i].push(v[i]);
            }
        }
        let sigmas = [
            1e-3, 1e-3, 2e-3, 0.0, 0.0, 0.0, 3e-3, 3e-3, 4e-3, 5e-3, 5e-3, 5e-3,
        ];
        let z = 3.29;
        for (i, (e, &sigma)) in errs.iter().zip(&sigmas).enumerate() {
            let nf = n as f64;
            let mean = e.iter().sum::<f64>() / nf;
            let var = e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (nf - 1.0);
            if sigma == 0.0 {
                // Encoder: uniform on [−Δ/2, Δ/2], σ = Δ/√12.
                let (q, sd) = (1e-3, 1e-3 / 12f64.sqrt());
                assert!(e.iter().all(|x| x.abs() <= q / 2.0 + 1e-15), "{i}");
                assert!(mean.abs() < z * sd / nf.sqrt(), "{i}: mean {mean}");
                assert!(
                    (var / (sd * sd) - 1.0).abs() < z * (2.0 / nf).sqrt() * 1.5,
                    "{i}"
                );
                continue;
            }
            assert!(mean.abs() < z * sigma / nf.sqrt(), "{i}: mean {mean}");
            assert!(
                (var / (sigma * sigma) - 1.0).abs() < z * (2.0 / (nf - 1.0)).sqrt(),
                "{i}: variance ratio {}",
                var / (sigma * sigma)
            );
        }
    }

    /// The gyro bias random walk: after n periods its spread is σ √(n T).
    #[test]
    fn gyro_bias_walks_at_its_rate() {
        let config = SensorConfig {
            gyro_bias_walk: 1e-4,
            ..SensorConfig::default()
        };
        let (runs, steps, period) = (2000, 100, 0.01);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let mut finals = Vec::new();
        for _ in 0..runs {
            let mut s = Sensors::new(config.clone(), Layout::PLANAR);
            for _ in 0..steps {
                let (mut xi, mut v) = ([0.0; 6], [0.0; 6]);
                s.measure(&mut xi, &mut v, |_| 0.0, period, &mut rng);
            }
            finals.push(s.bias()[0]);
        }
        let nf = runs as f64;
        let sd = 1e-4 * (steps as f64 * period).sqrt();
        let var = finals.iter().map(|b| b * b).sum::<f64>() / nf;
        assert!(
            (var / (sd * sd) - 1.0).abs() < 3.29 * (2.0 / nf).sqrt(),
            "{var}"
        );
    }
}
