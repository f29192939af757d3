//! `[flight]` as a configuration value: the flight computer's rate and delay, its sensors,
//! its thrusters and their specific impulse, validated here once.

use crate::InvalidConfig;

/// A number for every thruster, or one per thruster.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(untagged)
)]
pub enum PerThruster {
    /// The same value for every thruster.
    All(f64),
    /// One value per thruster, in input order.
    Each(Vec<f64>),
}

impl PerThruster {
    /// The value of thruster `i` (the last one given past the end; validated lengths).
    pub fn of(&self, i: usize) -> f64 {
        match self {
            Self::All(v) => *v,
            Self::Each(v) => v.get(i).or(v.last()).copied().unwrap_or(f64::NAN),
        }
    }

    fn values(&self) -> Vec<(String, f64)> {
        match self {
            Self::All(v) => vec![(String::new(), *v)],
            Self::Each(v) => v
                .iter()
                .enumerate()
                .map(|(i, x)| (format!("[{i}]"), *x))
                .collect(),
        }
    }
}

/// `[flight.sensors]`: what the flight computer measures, every standard deviation per
/// sample and per coordinate. By default a perfect measurement (every key 0).
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct SensorConfig {
    /// Base position noise `[m]` (white, per axis).
    pub base_position_sigma: f64,
    /// Base attitude noise `[rad]` (white, per axis of the rotation vector; planar: θ).
    pub base_attitude_sigma: f64,
    /// Base velocity noise `[m/s, rad/s]`: linear, angular (white, per axis).
    pub base_rate_sigma: [f64; 2],
    /// Gyro bias random walk `[rad/s/√s]`: the angular-rate bias `b_{k+1} = b_k + σ √T N(0, 1)`.
    pub gyro_bias_walk: f64,
    /// Encoder resolution `[rad]` (0: exact): a joint angle reads `round(q / Δ) Δ`.
    pub joint_angle_quantum: f64,
    /// Tachometer noise on the joint rates `[rad/s]` (white).
    pub joint_rate_sigma: f64,
}

impl SensorConfig {
    /// Whether every measurement is exact.
    pub fn is_perfect(&self) -> bool {
        *self == Self::default()
    }
}

/// How the thrusters act.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum ThrusterMode {
    /// Each thruster produces the held commanded force. The default.
    #[default]
    Continuous,
    /// Each thruster is off or at its `max_force`.
    OnOff,
}

/// How a period's commanded force becomes valve states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum ModulatorKind {
    /// Pulse-width modulation: on from the application instant for `v / F_max × T`. The
    /// default.
    #[default]
    Pwm,
    /// A Schmitt trigger on the duty `v / F_max`: on above `on_level`, off below
    /// `off_level`, unchanged between; on or off for whole periods.
    Schmitt,
}

/// `[flight.thrusters]`.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct ThrusterConfig {
    /// `"continuous"` (default) or `"on-off"`.
    pub mode: ThrusterMode,
    /// Full thrust of an open valve `[N]`, all or per thruster: required for `"on-off"`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub max_force: Option<PerThruster>,
    /// `"pwm"` (default) or `"schmitt"`.
    pub modulator: ModulatorKind,
    /// Shortest valve opening `[s]`, `0 ≤ min_on_time ≤ 1/rate`. By default 0. PWM on-times
    /// are whole multiples of it.
    pub min_on_time: f64,
    /// PWM: carry the on-time lost to quantisation into the next period. By default false.
    pub carry_remainder: bool,
    /// Schmitt trigger: switch on at or above this duty. By default 0.75.
    pub on_level: f64,
    /// Schmitt trigger: switch off at or below this duty. By default 0.25.
    pub off_level: f64,
    /// First-order valve time constant `[s]` (0: instant). By default 0.
    pub rise_time: f64,
    /// Valve timing: each PWM pulse's on-time is off by `σ N(0, 1)` `[s]` (the closing edge
    /// early or late, the impulse bit's spread), truncated to `[0, 1/rate]`; drawn from the
    /// run's valve stream. By default 0 (the valves keep the computer's clock exactly).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "is_zero"))]
    pub on_time_sigma: f64,
}

/// Whether `x` is 0 (a default left out of the scenario's echo).
#[cfg(feature = "serde")]
#[allow(clippy::trivially_copy_pass_by_ref)]
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl Default for ThrusterConfig {
    fn default() -> Self {
        Self {
            mode: ThrusterMode::Continuous,
            max_force: None,
            modulator: ModulatorKind::Pwm,
            min_on_time: 0.0,
            carry_remainder: false,
            on_level: 0.75,
            off_level: 0.25,
            rise_time: 0.0,
            on_time_sigma: 0.0,
        }
    }
}

/// `[flight]`: a sampled flight computer. Absent, the law runs in continuous time on the
/// true state.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct FlightConfig {
    /// Sample rate `[Hz]`, > 0. By default 100.
    pub rate: f64,
    /// From a sample to the application of its command `[s]`, `0 ≤ delay ≤ 1/rate`. By
    /// default 0.
    pub delay: f64,
    /// Sensors.
    pub sensors: SensorConfig,
    /// Thrusters.
    pub thrusters: ThrusterConfig,
    /// Specific impulse `[s]` of every thruster or of each, > 0. By default 70 s (a
    /// nitrogen cold-gas thruster).
    pub isp: PerThruster,
}

impl Default for FlightConfig {
    fn default() -> Self {
        Self {
            rate: 100.0,
            delay: 0.0,
            sensors: SensorConfig::default(),
            thrusters: ThrusterConfig::default(),
            isp: PerThruster::All(70.0),
        }
    }
}

/// Standard gravity `g0` `[m/s²]`, of `ṁ = F / (Isp g0)`.
pub const G0: f64 = 9.80665;

fn invalid(key: &str, value: f64, expected: impl Into<String>) -> InvalidConfig {
    InvalidConfig::new(key, format!("{value:?}"), expected)
}

impl FlightConfig {
    /// The sample period `T = 1/rate` `[s]`.
    pub fn period(&self) -> f64 {
        1.0 / self.rate
    }

    /// Checks every field for a robot with `thrusters` thrusters, keys relative to
    /// `[flight]` (e.g. `thrusters.min_on_time`).
    ///
    /// # Errors
    /// [`InvalidConfig`] naming the first offending field.
    pub fn validate(&self, thrusters: usize) -> Result<(), InvalidConfig> {
        if !(self.rate.is_finite() && self.rate > 0.0) {
            return Err(invalid("rate", self.rate, "a finite rate > 0 [Hz]"));
        }
        let period = self.period();
        if !(self.delay.is_finite() && self.delay >= 0.0 && self.delay <= period) {
            return Err(invalid(
                "delay",
                self.delay,
                format!("0 <= delay <= 1/rate = {period:?} [s]"),
            ));
        }
        let s = &self.sensors;
        for (key, v) in [
            ("sensors.base_position_sigma", s.base_position_sigma),
            ("sensors.base_attitude_sigma", s.base_attitude_sigma),
            ("sensors.base_rate_sigma[0]", s.base_rate_sigma[0]),
            ("sensors.base_rate_sigma[1]", s.base_rate_sigma[1]),
            ("sensors.gyro_bias_walk", s.gyro_bias_walk),
            ("sensors.joint_angle_quantum", s.joint_angle_quantum),
            ("sensors.joint_rate_sigma", s.joint_rate_sigma),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(key, v, "a finite value >= 0"));
            }
        }
        let th = &self.thrusters;
        if !(th.min_on_time.is_finite() && th.min_on_time >= 0.0 && th.min_on_time <= period) {
            return Err(invalid(
                "thrusters.min_on_time",
                th.min_on_time,
                format!("0 <= min_on_time <= 1/rate = {period:?} [s]"),
            ));
        }
        if !(th.rise_time.is_finite() && th.rise_time >= 0.0) {
            return Err(invalid(
                "thrusters.rise_time",
                th.rise_time,
                "a finite time constant >= 0 [s]",
            ));
        }
        if !(th.on_time_sigma.is_finite() && th.on_time_sigma >= 0.0) {
            return Err(invalid(
                "thrusters.on_time_sigma",
                th.on_time_sigma,
                "a finite standard deviation >= 0 [s]",
            ));
        }
        for (key, v) in [
            ("thrusters.on_level", th.on_level),
            ("thrusters.off_level", th.off_level),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(invalid(key, v, "a duty in [0, 1]"));
            }
        }
        if th.off_level > th.on_level {
            return Err(invalid(
                "thrusters.off_level",
                th.off_level,
                format!("<= on_level = {:?}", th.on_level),
            ));
        }
        check_per_thruster(
            "isp",
            &self.isp,
            thrusters,
            "a finite specific impulse > 0 [s]",
        )?;
        match &th.max_force {
            Some(f) => check_per_thruster(
                "thrusters.max_force",
                f,
                thrusters,
                "a finite force > 0 [N]",
            )?,
            None if th.mode == ThrusterMode::OnOff => {
                return Err(InvalidConfig::new(
                    "thrusters.max_force",
                    "absent",
                    "a force > 0 [N] (all thrusters, or one per thruster): on-off thrusters \
                     are off or at max_force",
                ));
            }
            None => {}
        }
        Ok(())
    }
}

fn check_per_thruster(
    key: &str,
    values: &PerThruster,
    thrusters: usize,
    expected: &str,
) -> Result<(), InvalidConfig> {
    if let PerThruster::Each(v) = values
        && v.len() != thrusters
    {
        return Err(InvalidConfig::new(
            key,
            format!("{} numbers", v.len()),
            format!("one number, or {thrusters} (one per thruster)"),
        ));
    }
    for (suffix, v) in values.values() {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(&format!("{key}{suffix}"), v, expected));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(c: &FlightConfig) -> String {
        c.validate(8).expect_err("refused").key
    }

    /// Each bad value of issue 27 is refused by its key; the edges of each range pass.
    #[test]
    fn every_range_is_checked_by_key() {
        let ok = FlightConfig::default();
        assert_eq!(ok.validate(8), Ok(()));
        for rate in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(refused(&FlightConfig { rate, ..ok.clone() }), "rate");
        }
        let edge = FlightConfig {
            delay: 0.01,
            ..ok.clone()
        };
        assert_eq!(edge.validate(8), Ok(()));
        for delay in [-1e-9, 0.0101, f64::NAN] {
            assert_eq!(
                refused(&FlightConfig {
                    delay,
                    ..ok.clone()
                }),
                "delay"
            );
        }
        let mut c = ok.clone();
        c.sensors.joint_rate_sigma = -0.1;
        assert_eq!(refused(&c), "sensors.joint_rate_sigma");
        let mut c = ok.clone();
        c.sensors.base_rate_sigma = [0.0, -1.0];
        assert_eq!(refused(&c), "sensors.base_rate_sigma[1]");
        let mut c = ok.clone();
        c.thrusters.min_on_time = 0.02;
        assert_eq!(refused(&c), "thrusters.min_on_time");
        let mut c = ok.clone();
        c.thrusters.mode = ThrusterMode::OnOff;
        assert_eq!(refused(&c), "thrusters.max_force");
        c.thrusters.max_force = Some(PerThruster::Each(vec![1.0; 7]));
        assert_eq!(refused(&c), "thrusters.max_force");
        c.thrusters.max_force = Some(PerThruster::Each(vec![1.0; 8]));
        assert_eq!(c.validate(8), Ok(()));
        for isp in [0.0, -70.0, f64::NAN] {
            let c = FlightConfig {
                isp: PerThruster::All(isp),
                ..ok.clone()
            };
            assert_eq!(refused(&c), "isp");
        }
        let c = FlightConfig {
            isp: PerThruster::Each(vec![70.0, 70.0, 0.0, 70.0, 70.0, 70.0, 70.0, 70.0]),
            ..ok.clone()
        };
        assert_eq!(refused(&c), "isp[2]");
        let mut c = ok.clone();
        c.thrusters.off_level = 0.8;
        assert_eq!(refused(&c), "thrusters.off_level");
    }
}
