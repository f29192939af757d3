//! On/off thrusters: a period's commanded force becomes valve states — pulse-width
//! modulation with a minimum on-time and an optional carried remainder, or a Schmitt
//! trigger (Basilisk's `thrFiringRemainder` and `thrFiringSchmitt`) — and the valves' force
//! profile, optionally with a first-order rise, which the closed loop applies between the
//! flight computer's events.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector};

/// The applied inputs between two events of the flight computer: input `i` moves from
/// `from[i]` at `since[i]` towards `to[i]` with the valves' first-order time constant
/// `rise_time` (`f(t) = to + (from − to) e^{−(t − since)/τ}`; at `τ = 0` the target itself).
/// Only the first `lagged` inputs (the thrusters) rise; the rest (joint torques) follow
/// their target at once.
#[derive(Debug, Clone, PartialEq)]
pub struct Valves<Nu: Dim>
where
    DefaultAllocator: Allocator<Nu>,
{
    /// The applied input at `since` `[N, N·m]`.
    pub from: OVector<f64, Nu>,
    /// The target `[N, N·m]`.
    pub to: OVector<f64, Nu>,
    /// The last change of each target `[s]`.
    pub since: OVector<f64, Nu>,
    /// Valve time constant `[s]`.
    pub rise_time: f64,
    /// How many leading inputs have valves.
    pub lagged: usize,
}

impl<Nu: Dim> Valves<Nu>
where
    DefaultAllocator: Allocator<Nu>,
{
    /// Every input at 0 from `t = 0`; the first `lagged` with valves of time constant
    /// `rise_time` `[s]`.
    pub fn zeros_generic(nu: Nu, lagged: usize, rise_time: f64) -> Self {
        let zero = OVector::<f64, Nu>::zeros_generic(nu, nalgebra::U1);
        Self {
            from: zero.clone(),
            to: zero.clone(),
            since: zero,
            rise_time,
            lagged,
        }
    }

    /// Copies `other` (of the same dimension) into `self`, reusing the buffers.
    pub fn copy_from(&mut self, other: &Self) {
        self.from.copy_from(&other.from);
        self.to.copy_from(&other.to);
        self.since.copy_from(&other.since);
        self.rise_time = other.rise_time;
        self.lagged = other.lagged;
    }

    /// The applied input `i` at `t ≥ since[i]`.
    #[inline]
    pub fn applied(&self, i: usize, t: f64) -> f64 {
        let (from, to) = (self.from[i], self.to[i]);
        if self.rise_time == 0.0 || from == to || i >= self.lagged {
            to
        } else {
            to + (from - to) * (-(t - self.since[i]) / self.rise_time).exp()
        }
    }

    /// Every applied input at `t` into `out` (nu).
    #[inline]
    pub fn applied_into(&self, t: f64, out: &mut OVector<f64, Nu>) {
        for i in 0..out.len() {
            out[i] = self.applied(i, t);
        }
    }

    /// `∫ f_i dt` over `[a, b]` within one segment (no event of input `i` inside).
    pub fn integral(&self, i: usize, a: f64, b: f64) -> f64 {
        let (from, to, tau) = (self.from[i], self.to[i], self.rise_time);
        if tau == 0.0 || from == to || i >= self.lagged {
            return to * (b - a);
        }
        let s = self.since[i];
        to * (b - a) + (from - to) * tau * ((-(a - s) / tau).exp() - (-(b - s) / tau).exp())
    }

    /// Sets the target of input `i` at `t` (the applied value there becomes `from`).
    #[inline]
    pub fn set(&mut self, i: usize, t: f64, target: f64) {
        let now = self.applied(i, t);
        self.from[i] = now;
        self.to[i] = target;
        self.since[i] = t;
    }
}

/// PWM of one thruster over one period (Basilisk's remainder firing): the on-time is
/// `clamp(v / F_max, 0, 1) T` plus the carried remainder, rounded down to a whole number
/// of `min_on_time` (none when it is 0); with `carry_remainder`, what the rounding dropped
/// is added to the next period's on-time, so the impulse over many periods is the
/// commanded one up to less than `min_on_time × F_max` (as long as no period saturates: a
/// period's on-time never exceeds the period, and what would exceed it is dropped).
///
/// Returns the on-time `[s]` and updates `remainder` `[s]`.
pub fn pwm_on_time(
    demand: f64,
    max_force: f64,
    period: f64,
    min_on_time: f64,
    carry_remainder: bool,
    remainder: &mut f64,
) -> f64 {
    let duty = (demand / max_force).clamp(0.0, 1.0);
    let wanted = (duty * period + if carry_remainder { *remainder } else { 0.0 }).min(period);
    let on = if min_on_time > 0.0 {
        // A whole number of minimum on-times; 1e-9 absorbs the rounding of wanted / m at
        // an exact multiple.
        (wanted / min_on_time + 1e-9).floor() * min_on_time
    } else {
        wanted
    }
    .min(period);
    *remainder = if carry_remainder {
        (wanted - on).max(0.0)
    } else {
        0.0
    };
    on
}

/// The Schmitt trigger of one thruster at an application instant `t` `[s]`: on at or above
/// the duty `on_level`, off at or below `off_level`, unchanged between; once on, it stays
/// on until `on_since + min_on_time` whatever the duty. Returns whether it is on; updates
/// `on` and `on_since`.
pub fn schmitt(
    demand: f64,
    max_force: f64,
    on_level: f64,
    off_level: f64,
    min_on_time: f64,
    t: f64,
    on: &mut bool,
    on_since: &mut f64,
) -> bool {
    let duty = demand / max_force;
    if *on {
        // `1e-9 · min_on_time`: the instant of the end of the minimum on-time itself.
        let held = t < *on_since + min_on_time * (1.0 - 1e-9);
        if duty <= off_level && !held {
            *on = false;
        }
    } else if duty >= on_level {
        *on = true;
        *on_since = t;
    }
    *on
}

/// A PWM pulse's on-time `on` `[s]` as the valve delivers it: its closing edge off by
/// `sigma · n` (`n` a standard normal draw), truncated to `[0, period]`
/// ([`crate::flight::ThrusterConfig::on_time_sigma`]). A pulse not commanded (`on = 0`)
/// stays shut.
pub fn valve_on_time(on: f64, sigma: f64, period: f64, n: f64) -> f64 {
    if on > 0.0 && sigma > 0.0 {
        (on + sigma * n).clamp(0.0, period)
    } else {
        on
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The valve's on-times spread about the commanded one with the configured deviation
    /// (sample mean and deviation within their 99.9 % bounds over 20 000 pulses), are
    /// truncated to the period, and an unopened valve stays shut.
    #[test]
    fn valve_timing_spreads_each_pulse_by_its_deviation() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let (on, sigma, period) = (0.004, 2e-4, 0.01);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let n = 20_000;
        let errors: Vec<f64> = (0..n)
            .map(|_| valve_on_time(on, sigma, period, StandardNormal.sample(&mut rng)) - on)
            .collect();
        let mean = errors.iter().sum::<f64>() / n as f64;
        let var = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        // z = 3.29: the mean's standard error σ/√n; the deviation's ≈ σ/√(2n).
        let z = 3.29;
        assert!(mean.abs() < z * sigma / (n as f64).sqrt(), "{mean}");
        assert!(
            (var.sqrt() - sigma).abs() < z * sigma / (2.0 * n as f64).sqrt(),
            "{}",
            var.sqrt()
        );
        assert_eq!(valve_on_time(0.0, sigma, period, 5.0), 0.0);
        assert_eq!(valve_on_time(on, sigma, period, -1e3), 0.0);
        assert_eq!(valve_on_time(on, sigma, period, 1e3), period);
        assert_eq!(valve_on_time(on, 0.0, period, 1.0), on);
    }

    /// PWM's impulse per period is the commanded one within one `min_on_time × F_max`, and
    /// with the remainder carried, exactly over many periods up to the last remainder.
    #[test]
    fn pwm_impulse_per_period_and_carried() {
        let (f_max, period, m) = (2.0, 0.01, 0.002);
        let mut r = 0.0;
        let mut rng_state = 0x1234_5678_u64;
        let (mut commanded, mut delivered) = (0.0, 0.0);
        for _ in 0..10_000 {
            // A demand in [0, 0.8 F_max] from a small LCG: below saturation, where the
            // carry never exceeds a period (a saturated period drops its excess).
            rng_state = rng_state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let demand = (rng_state >> 11) as f64 / (1u64 << 53) as f64 * 0.8 * f_max;
            let mut r0 = 0.0;
            let on = pwm_on_time(demand, f_max, period, m, false, &mut r0);
            assert!(
                (demand * period - on * f_max).abs() <= m * f_max + 1e-15,
                "{demand}: {on}"
            );
            assert!(
                (on / m - (on / m).round()).abs() < 1e-9,
                "not quantised: {on}"
            );
            let on = pwm_on_time(demand, f_max, period, m, true, &mut r);
            commanded += demand * period;
            delivered += on * f_max;
            assert!((0.0..m).contains(&r), "remainder {r}");
        }
        // Exactly, up to the last remainder: |commanded − delivered| = r F_max < m F_max.
        assert!(
            (commanded - delivered - r * f_max).abs() < 1e-9,
            "{commanded} vs {delivered} + {}",
            r * f_max
        );
        // Without the carry a small demand never fires.
        let mut r0 = 0.0;
        assert_eq!(pwm_on_time(0.1, f_max, period, m, false, &mut r0), 0.0);
        let mut rc = 0.0;
        let fired: f64 = (0..100)
            .map(|_| pwm_on_time(0.1, f_max, period, m, true, &mut rc))
            .sum();
        assert!((fired * f_max - 100.0 * 0.1 * period).abs() < m * f_max);
    }

    /// On above the on-level, off below the off-level, unchanged between, held on for the
    /// minimum on-time.
    #[test]
    fn schmitt_trigger_has_hysteresis_and_minimum_on_time() {
        let (mut on, mut since) = (false, 0.0);
        let at = |d: f64, t: f64, on: &mut bool, since: &mut f64| {
            schmitt(d, 1.0, 0.75, 0.25, 0.02, t, on, since)
        };
        assert!(!at(0.5, 0.00, &mut on, &mut since));
        assert!(at(0.8, 0.01, &mut on, &mut since));
        assert!(at(0.5, 0.02, &mut on, &mut since));
        // Below the off-level but within the minimum on-time (on since 0.01 s).
        assert!(at(0.1, 0.025, &mut on, &mut since));
        assert!(!at(0.1, 0.03, &mut on, &mut since));
        assert!(!at(0.5, 0.04, &mut on, &mut since));
    }

    /// The first-order profile is continuous at a change of target and its integral is the
    /// closed form.
    #[test]
    fn valve_profile_rises_and_integrates() {
        let mut v = Valves::zeros_generic(nalgebra::U2, 2, 0.005);
        v.set(0, 0.0, 1.0);
        assert_eq!(v.applied(0, 0.0), 0.0);
        assert!((v.applied(0, 0.005) - (1.0 - (-1.0f64).exp())).abs() < 1e-15);
        // Midpoint rule on a fine grid against the closed form.
        let n = 100_000;
        let h = 0.02 / n as f64;
        let sum: f64 = (0..n).map(|k| v.applied(0, (k as f64 + 0.5) * h) * h).sum();
        assert!((sum - v.integral(0, 0.0, 0.02)).abs() < 1e-12);
        // And over an interval that starts after the change of target.
        let (a, b) = (0.003, 0.02);
        let h = (b - a) / n as f64;
        let sum: f64 = (0..n)
            .map(|k| v.applied(0, a + (k as f64 + 0.5) * h) * h)
            .sum();
        assert!((sum - v.integral(0, a, b)).abs() < 1e-12);
        let before = v.applied(0, 0.01);
        v.set(0, 0.01, 0.0);
        assert_eq!(v.applied(0, 0.01), before);
        assert_eq!(v.applied(1, 0.01), 0.0);
    }
}
