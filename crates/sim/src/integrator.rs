//! The integrators' registry. An integrator is its settings type, written in its stepper's
//! file and implementing [`Integrator`], plus one line of `integrators!` below: that line
//! makes it a [`Method`] variant and a [`MethodKind`] (its name in a scenario's
//! `integrator.method`), and the driver ([`crate::simulate`]), the configuration
//! ([`crate::IntegratorConfig`]), `converge`'s sweep, the summaries and Python pick it up
//! through the trait.

use nalgebra::DefaultAllocator;
use nalgebra::allocator::Allocator;

use crate::stepper::{Dopri5, Rk4, Rosenbrock, Stepper};
use crate::system::System;
use crate::{Error, IntegratorConfig, InvalidConfig, Options};

/// One integrator of the registry: its settings as a value of the implementing type.
pub trait Integrator: Copy + PartialEq + std::fmt::Debug + Send + Sync {
    /// Its short name in reports (`summary.json`'s `integrator`).
    const NAME: &'static str;

    /// The key of its stability guard's stable step in a run's summary (the Rosenbrock
    /// method, which has no guard, reports RK4's key with ∞).
    const STABLE_STEP_KEY: &'static str = "dt_stable_rk4";

    /// Its settings from the keys of a scenario's `[integrator]` section.
    fn from_config(c: &IntegratorConfig) -> Self;

    /// Its settings written to those keys (the inverse of [`Integrator::from_config`]).
    fn write_config(&self, c: &mut IntegratorConfig);

    /// Checks its settings for a run to `t_end` (finite and `> 0`, checked before), except
    /// `control_dt` (checked after, for every method alike).
    ///
    /// # Errors
    /// [`InvalidConfig`] naming the setting (its `[integrator]` key).
    fn validate(&self, t_end: f64) -> Result<(), InvalidConfig>;

    /// The zero-order-hold period of the controller `[s]`, if any.
    fn control_dt(&self) -> Option<f64>;

    /// The step of a fixed-step method `[s]` (`None`: the method adapts its steps).
    fn fixed_step(&self) -> Option<f64> {
        None
    }

    /// Its longest step `[s]`: `t_end` over it bounds the accepted steps of a run from
    /// below.
    fn longest_step(&self) -> f64;

    /// Its label in `converge`'s table (the settings it sweeps).
    fn label(&self) -> String;

    /// `converge`'s default settings of this method for a scenario whose `[integrator]`
    /// section is `base`, given the stability guard's stable RK4 step `dt_stable` `[s]` of
    /// the reference (∞ when the reference is the Rosenbrock method: RK4 would be beyond its
    /// budget, so an explicit method is not run).
    fn sweep(base: &IntegratorConfig, dt_stable: f64) -> Vec<Self>;

    /// Its stepper for `sys` under `options`.
    fn stepper<S: System>(&self, sys: &S, options: &Options) -> impl Stepper<S>
    where
        DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>;
}

/// What the driver does with the stepper of the chosen method ([`Method::drive`]): a
/// generic function the registry calls with each method's own stepper type.
pub(crate) trait Drive<S: System>
where
    DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
{
    /// Drives a run with `stepper`.
    fn drive<St: Stepper<S>>(self, stepper: St) -> Result<(), Error>;
}

/// The refusal of the setting `name` of value `value` (written as the configuration's
/// errors write numbers, `{:?}`).
pub(crate) fn invalid(name: &str, value: impl std::fmt::Debug, expected: String) -> InvalidConfig {
    InvalidConfig::new(name, format!("{value:?}"), expected)
}

/// The settings of an adaptive method's error control: tolerances in (0, 1), a finite
/// largest step.
pub(crate) fn check_error_control(rtol: f64, atol: f64, h_max: f64) -> Result<(), InvalidConfig> {
    for (name, v) in [("rtol", rtol), ("atol", atol)] {
        if !(v.is_finite() && v > 0.0 && v < 1.0) {
            return Err(invalid(name, v, "a tolerance in (0, 1)".into()));
        }
    }
    if !(h_max.is_finite() && h_max > 0.0) {
        return Err(invalid("h_max", h_max, "a finite step > 0 [s]".into()));
    }
    Ok(())
}

/// `x` rounded down to two significant digits (a step that reads well in a table and is not
/// larger than asked).
pub fn two_digits(x: f64) -> f64 {
    let scale = 10f64.powi(x.log10().floor() as i32 - 1);
    let rounded = (x / scale).floor() * scale;
    // Printed digits, not a binary tail: 2.1e-7, not 2.0999999999999997e-7.
    format!("{rounded:.1e}").parse().unwrap_or(rounded)
}

/// Generates [`Method`] and [`MethodKind`] from the registered integrators, and the
/// dispatch of every [`Integrator`] item over them.
macro_rules! integrators {
    ($($(#[$doc:meta])* $variant:ident($settings:ty) = $kind:literal,)+) => {
        /// Which integrator, with its settings: one variant per registered integrator.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum Method {
            $($(#[$doc])* $variant($settings),)+
        }

        /// Integrator names, as a scenario's `integrator.method` gives them.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        pub enum MethodKind {
            $($(#[$doc])* #[cfg_attr(feature = "serde", serde(rename = $kind))] $variant,)+
        }

        $(impl From<$settings> for Method {
            fn from(m: $settings) -> Self {
                Self::$variant(m)
            }
        })+

        impl MethodKind {
            /// Every registered integrator, in the order of the registry.
            pub const ALL: &[MethodKind] = &[$(Self::$variant),+];

            /// The name in scenario files.
            pub fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $kind,)+
                }
            }

            /// The method of this kind with its settings from `c`.
            pub fn method(self, c: &IntegratorConfig) -> Method {
                match self {
                    $(Self::$variant => Method::$variant(<$settings>::from_config(c)),)+
                }
            }
        }

        impl Method {
            /// The kind.
            pub fn kind(&self) -> MethodKind {
                match self {
                    $(Self::$variant(_) => MethodKind::$variant,)+
                }
            }

            /// Short name for reports.
            pub fn name(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => <$settings as Integrator>::NAME,)+
                }
            }

            /// The key of the guard's stable step in a run's summary.
            pub fn stable_step_key(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => <$settings as Integrator>::STABLE_STEP_KEY,)+
                }
            }

            /// Its settings and kind written to a configuration's keys.
            pub fn write_config(&self, c: &mut IntegratorConfig) {
                c.method = self.kind();
                match self {
                    $(Self::$variant(m) => m.write_config(c),)+
                }
            }

            /// [`Integrator::control_dt`].
            pub fn control_dt(&self) -> Option<f64> {
                match self {
                    $(Self::$variant(m) => m.control_dt(),)+
                }
            }

            /// [`Integrator::fixed_step`].
            pub fn fixed_step(&self) -> Option<f64> {
                match self {
                    $(Self::$variant(m) => m.fixed_step(),)+
                }
            }

            /// [`Integrator::longest_step`].
            pub fn longest_step(&self) -> f64 {
                match self {
                    $(Self::$variant(m) => m.longest_step(),)+
                }
            }

            /// [`Integrator::label`].
            pub fn label(&self) -> String {
                match self {
                    $(Self::$variant(m) => m.label(),)+
                }
            }

            /// `converge`'s default settings: each registered method's
            /// [`Integrator::sweep`], in the order of the registry.
            pub fn sweep(base: &IntegratorConfig, dt_stable: f64) -> Vec<Method> {
                let mut all = Vec::new();
                $(all.extend(
                    <$settings>::sweep(base, dt_stable).into_iter().map(Self::$variant),
                );)+
                all
            }

            /// The method's own checks ([`Integrator::validate`]).
            fn validate_settings(&self, t_end: f64) -> Result<(), InvalidConfig> {
                match self {
                    $(Self::$variant(m) => m.validate(t_end),)+
                }
            }

            /// Every registered method's own checks ([`Integrator::validate`]) of the
            /// settings the configuration `c` gives it, whichever method `c` names: a bad
            /// value of any key is refused, not only of the chosen method's keys
            /// ([`IntegratorConfig::validate`]).
            pub(crate) fn validate_every(c: &IntegratorConfig) -> Result<(), InvalidConfig> {
                $(<$settings>::from_config(c).validate(c.t_end)?;)+
                Ok(())
            }

            /// `run` with the method's stepper for `sys`.
            pub(crate) fn drive<S: System, D: Drive<S>>(
                &self,
                sys: &S,
                options: &Options,
                run: D,
            ) -> Result<(), Error>
            where
                DefaultAllocator: Allocator<S::Nx> + Allocator<S::Nx, S::Nx>,
            {
                match self {
                    $(Self::$variant(m) => run.drive(m.stepper(sys, options)),)+
                }
            }
        }
    };
}

integrators! {
    /// Adaptive ROS34PW2 ([`Rosenbrock`]). The default.
    Rosenbrock(Rosenbrock) = "rosenbrock",
    /// Fixed-step RK4 ([`Rk4`]).
    Rk4(Rk4) = "rk4",
    /// Adaptive explicit Dormand–Prince 5(4) ([`Dopri5`]), for loops that are not stiff.
    Dopri5(Dopri5) = "dopri5",
}

// Written out: the enum comes from the registry's macro, which applies its variants'
// attributes to `Method` too.
#[allow(clippy::derivable_impls)]
impl Default for MethodKind {
    fn default() -> Self {
        Self::Rosenbrock
    }
}

impl Method {
    /// Default relative tolerance of [`Method::rosenbrock_default`]. With
    /// [`Method::ROSENBROCK_ATOL`], measured against RK4 at `dt = 2e-6` s on the 25 s paper
    /// scenario, `‖e‖` at 1, 3, 10, 25 s is within 1 % for both `examples/paper.rs` (model
    /// error seed 1, force seed 2: within 0.15 %) and `configs/paper.toml` (seed 1: within
    /// 0.84 %, at `‖e‖(25 s) = 2.9e-9` m); `1e-5`/`1e-9` keeps the latter within 0.2 % (the
    /// figures of `spacemanip converge`, docs/results.md). Over 200 Monte Carlo realisations,
    /// against runs at `1e-6`/`1e-10`: the largest `‖e‖` after 3 s within 0.68 %, `‖e‖(25 s)`
    /// within 2.8 % in 95 % of them (a single instant, often in a dip of `‖e‖(t)`).
    pub const ROSENBROCK_RTOL: f64 = 1e-4;
    /// Default absolute tolerance of [`Method::rosenbrock_default`] (same units as the
    /// state; it governs the small `q̇` and `z`). See [`Method::ROSENBROCK_RTOL`].
    pub const ROSENBROCK_ATOL: f64 = 1e-8;

    /// Default largest step of [`Method::rosenbrock`] `[s]`: the default force grid `h_F`.
    pub const ROSENBROCK_H_MAX: f64 = 1e-3;
    /// Default Jacobian refresh period of [`Method::rosenbrock`] (accepted steps).
    pub const ROSENBROCK_JACOBIAN_REUSE: u32 = 100;

    /// The adaptive method with the given tolerances and the defaults for the rest:
    /// `h_max = 1e-3` s (the default force grid `h_F`; steps never cross a cell boundary
    /// anyway), no zero-order hold, and a Jacobian refreshed every 100 accepted steps (and
    /// after rejections as [`Options::jacobian`] says; the W-method keeps its order with a
    /// stale Jacobian).
    pub const fn rosenbrock(rtol: f64, atol: f64) -> Self {
        Self::Rosenbrock(Rosenbrock {
            rtol,
            atol,
            h_max: Self::ROSENBROCK_H_MAX,
            control_dt: None,
            jacobian_reuse: Self::ROSENBROCK_JACOBIAN_REUSE,
        })
    }

    /// [`Method::rosenbrock`] at [`Method::ROSENBROCK_RTOL`], [`Method::ROSENBROCK_ATOL`].
    pub const fn rosenbrock_default() -> Self {
        Self::rosenbrock(Self::ROSENBROCK_RTOL, Self::ROSENBROCK_ATOL)
    }

    /// RK4 at the step `dt` `[s]`, the law evaluated at every stage.
    pub const fn rk4(dt: f64) -> Self {
        Self::Rk4(Rk4 {
            dt,
            control_dt: None,
        })
    }

    /// Checks the settings for a run to `t_end`: `t_end` itself, the method's own
    /// ([`Integrator::validate`]) and the zero-order hold's `control_dt`.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] naming the setting.
    pub fn validate(&self, t_end: f64) -> Result<(), Error> {
        Ok(self.check(t_end)?)
    }

    /// [`Method::validate`]'s checks, refused as the configuration refuses its keys (what
    /// [`IntegratorConfig::validate`] reports).
    pub(crate) fn check(&self, t_end: f64) -> Result<(), InvalidConfig> {
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(invalid("t_end", t_end, "a finite time > 0 [s]".into()));
        }
        self.validate_settings(t_end)?;
        if let Some(c) = self.control_dt()
            && !(c.is_finite() && c > 0.0 && c <= t_end)
        {
            let expected = format!("0 < control_dt <= t_end = {t_end:?} [s]");
            return Err(invalid("control_dt", c, expected));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names reports, scenario files and `converge` use.
    #[test]
    fn methods_are_named_for_reports_and_files() {
        assert_eq!(Method::rk4(1e-4).name(), "rk4");
        assert_eq!(Method::rosenbrock_default().name(), "ros34pw2");
        let names: Vec<&str> = MethodKind::ALL.iter().map(|k| k.name()).collect();
        assert_eq!(names, ["rosenbrock", "rk4", "dopri5"]);
        assert_eq!(MethodKind::default(), MethodKind::Rosenbrock);
        assert_eq!(Method::rk4(4e-6).label(), "rk4 dt=4e-6");
        assert_eq!(
            Method::rosenbrock(1e-7, 1e-11).label(),
            "rosenbrock rtol=1e-7 atol=1e-11"
        );
    }

    /// Only RK4 has a fixed step; the adaptive methods say they have none.
    #[test]
    fn only_rk4_has_a_fixed_step() {
        assert_eq!(Method::rk4(4e-6).fixed_step(), Some(4e-6));
        assert_eq!(Method::rosenbrock_default().fixed_step(), None);
        assert_eq!(Method::rosenbrock(1e-7, 1e-11).fixed_step(), None);
        let dopri5 = IntegratorConfig {
            method: MethodKind::Dopri5,
            ..IntegratorConfig::default()
        }
        .method();
        assert_eq!(dopri5.kind(), MethodKind::Dopri5);
        assert_eq!(dopri5.fixed_step(), None);
    }

    /// Every kind reads its settings from a configuration and writes them back unchanged;
    /// the keys it does not use keep their values.
    #[test]
    fn every_kind_round_trips_through_a_configuration() {
        let base = IntegratorConfig {
            dt: 3e-6,
            rtol: 2e-6,
            atol: 3e-10,
            h_max: 4e-4,
            jacobian_reuse: 7,
            control_dt: Some(1e-3),
            ..IntegratorConfig::default()
        };
        for &kind in MethodKind::ALL {
            let m = kind.method(&base);
            assert_eq!(m.kind(), kind);
            assert_eq!(m.control_dt(), Some(1e-3), "{kind:?}");
            let mut c = IntegratorConfig::default();
            m.write_config(&mut c);
            assert_eq!(c.method, kind);
            assert_eq!(kind.method(&c), m, "{kind:?}");
            let mut same = base.clone();
            m.write_config(&mut same);
            assert_eq!(
                same,
                IntegratorConfig {
                    method: kind,
                    ..base.clone()
                }
            );
        }
    }

    #[test]
    fn steps_are_rounded_down_to_two_digits() {
        assert_eq!(two_digits(2.15e-7), 2.1e-7);
        assert_eq!(two_digits(1.1 * 1.0937e-5), 1.2e-5);
        assert_eq!(two_digits(9.99e-6), 9.9e-6);
        assert_eq!(two_digits(4e-6), 4e-6);
    }

    /// Each refusal names its setting; the edges of each range are where its doc puts them.
    #[test]
    fn settings_are_validated_by_name() {
        let refused = |m: Method, t_end: f64| match m.validate(t_end) {
            Err(Error::InvalidSetting(e)) => e.key,
            other => panic!("{m:?} at t_end = {t_end}: {other:?}"),
        };
        let rk4 = |dt, control_dt| Method::Rk4(Rk4 { dt, control_dt });
        assert_eq!(rk4(1e-3, None).validate(1.0), Ok(()));
        assert_eq!(rk4(1.0, Some(1.0)).validate(1.0), Ok(()));
        for t_end in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            assert_eq!(refused(rk4(1e-3, None), t_end), "t_end");
        }
        for dt in [0.0, -1e-3, 1.5, f64::NAN] {
            assert_eq!(refused(rk4(dt, None), 1.0), "dt");
        }
        for c in [0.0, 1.5, f64::INFINITY] {
            assert_eq!(refused(rk4(1e-3, Some(c)), 1.0), "control_dt");
        }
        let ros = |rtol, atol, h_max, jacobian_reuse, control_dt| {
            Method::Rosenbrock(Rosenbrock {
                rtol,
                atol,
                h_max,
                control_dt,
                jacobian_reuse,
            })
        };
        let dopri5 = |rtol, atol, h_max, control_dt| {
            Method::Dopri5(Dopri5 {
                rtol,
                atol,
                h_max,
                control_dt,
            })
        };
        assert_eq!(ros(1e-4, 1e-8, 1e-3, 1, Some(0.5)).validate(1.0), Ok(()));
        assert_eq!(dopri5(1e-4, 1e-8, 1e-3, Some(0.5)).validate(1.0), Ok(()));
        // h_max may exceed t_end (the last step is cut short).
        assert_eq!(ros(1e-4, 1e-8, 5.0, 1, None).validate(1.0), Ok(()));
        for v in [0.0, 1.0, -1e-4, f64::NAN] {
            assert_eq!(refused(ros(v, 1e-8, 1e-3, 1, None), 1.0), "rtol");
            assert_eq!(refused(ros(1e-4, v, 1e-3, 1, None), 1.0), "atol");
            assert_eq!(refused(dopri5(v, 1e-8, 1e-3, None), 1.0), "rtol");
            assert_eq!(refused(dopri5(1e-4, v, 1e-3, None), 1.0), "atol");
        }
        for h in [0.0, -1.0, f64::INFINITY] {
            assert_eq!(refused(ros(1e-4, 1e-8, h, 1, None), 1.0), "h_max");
            assert_eq!(refused(dopri5(1e-4, 1e-8, h, None), 1.0), "h_max");
        }
        assert_eq!(
            refused(ros(1e-4, 1e-8, 1e-3, 0, None), 1.0),
            "jacobian_reuse"
        );
        assert_eq!(
            refused(ros(1e-4, 1e-8, 1e-3, 1, Some(2.0)), 1.0),
            "control_dt"
        );
        assert_eq!(
            refused(dopri5(1e-4, 1e-8, 1e-3, Some(2.0)), 1.0),
            "control_dt"
        );
    }
}
