//! Integrator and initial-state settings as configuration values: the `[integrator]` and
//! `[initial]` sections of a scenario file (with the `serde` feature), validated here once.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};
use rand::Rng;
use spacemanip_control::Uncertainty;

use crate::{
    CuspUpdate, JacobianPolicy, Method, MethodKind, OnUnstable, Options, RefreshOnReject,
    StabilityGuard,
};

pub use spacemanip_disturbance::InvalidConfig;

fn invalid(key: &str, value: impl Into<String>, expected: impl Into<String>) -> InvalidConfig {
    InvalidConfig::new(key, value, expected)
}

/// An integrator and its run-time settings, every field with a default (the adaptive method
/// at the library defaults over the paper's 25 s); the settings of the other method are
/// kept and ignored.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct IntegratorConfig {
    /// The integrator's name: `"rosenbrock"`, `"rk4"` or `"dopri5"` ([`MethodKind`]).
    pub method: MethodKind,
    /// Final time `[s]`. By default 25.
    pub t_end: f64,
    /// RK4 step `[s]`. By default 5e-6.
    pub dt: f64,
    /// Zero-order-hold period of the controller `[s]` (absent: the law at every stage).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub control_dt: Option<f64>,
    /// Relative tolerance of the adaptive methods (Rosenbrock, DOPRI5). By default
    /// [`Method::ROSENBROCK_RTOL`].
    pub rtol: f64,
    /// Absolute tolerance of the adaptive methods. By default [`Method::ROSENBROCK_ATOL`].
    pub atol: f64,
    /// Largest step of the adaptive methods `[s]`. By default [`Method::ROSENBROCK_H_MAX`].
    pub h_max: f64,
    /// Rosenbrock: accepted steps between Jacobian refreshes. By default
    /// [`Method::ROSENBROCK_JACOBIAN_REUSE`].
    pub jacobian_reuse: u32,
    /// `"error"`, `"warn"` or `"ignore"`: RK4 outside its stability region (DOPRI5: a
    /// warning where stability limits its step, unless `"ignore"`). By default `"error"`.
    pub on_unstable: OnUnstable,
    /// Period of the stability checks of RK4 and DOPRI5 `[s]`. By default 0.25.
    pub guard_interval: f64,
    /// Rosenbrock: `"every"`, `"repeated"` or `"never"`: when a rejected step refreshes the
    /// Jacobian ([`RefreshOnReject`]). By default `"repeated"`.
    pub refresh_on_reject: RefreshOnReject,
    /// Rosenbrock: `"every-step"`, `"held"` or `"rank-one"`: how the law's analytic Jacobian
    /// pieces enter the iteration matrix ([`CuspUpdate`]). By default `"rank-one"`.
    pub cusp_update: CuspUpdate,
    /// The runaway cut-off's factor ([`crate::MonitorConfig::runaway`]): a run stops as
    /// diverged once `‖e‖ > B = runaway × max(‖e(0)‖, 1e-3)` or `‖ė‖ > B / 1 ms`; `inf`:
    /// never. By default
    /// [`crate::RUNAWAY_FACTOR`] (not written out then: scenarios echo as before).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "is_default_runaway"))]
    pub runaway: f64,
}

#[cfg(feature = "serde")]
fn is_default_runaway(x: &f64) -> bool {
    *x == crate::RUNAWAY_FACTOR
}

impl Default for IntegratorConfig {
    fn default() -> Self {
        Self {
            method: MethodKind::Rosenbrock,
            t_end: 25.0,
            dt: 5e-6,
            control_dt: None,
            rtol: Method::ROSENBROCK_RTOL,
            atol: Method::ROSENBROCK_ATOL,
            h_max: Method::ROSENBROCK_H_MAX,
            jacobian_reuse: Method::ROSENBROCK_JACOBIAN_REUSE,
            on_unstable: OnUnstable::Error,
            guard_interval: 0.25,
            refresh_on_reject: RefreshOnReject::default(),
            cusp_update: CuspUpdate::default(),
            runaway: crate::RUNAWAY_FACTOR,
        }
    }
}

impl IntegratorConfig {
    /// Checks every field, whichever method uses it.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming the first offending field.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let num = |x: f64| format!("{x:?}");
        // The chosen method's settings as a run checks them (`t_end`, its keys, `control_dt`),
        // then every other method's keys by the method that reads them.
        self.method().check(self.t_end)?;
        Method::validate_every(self)?;
        if !(self.guard_interval.is_finite() && self.guard_interval > 0.0) {
            return Err(invalid(
                "guard_interval",
                num(self.guard_interval),
                "a finite period > 0 [s]",
            ));
        }
        if !(self.runaway > 1.0) {
            return Err(invalid(
                "runaway",
                num(self.runaway),
                "a factor > 1 on max(||e(0)||, 1e-3), or inf for no cut-off",
            ));
        }
        Ok(())
    }

    /// The integrator `method` names, with its settings from these keys.
    pub fn method(&self) -> Method {
        self.method.method(self)
    }

    /// The run-time options with the adaptive method's stop times `stop_times` `[s]`.
    pub fn options(&self, stop_times: Vec<f64>) -> Options {
        Options {
            t_end: self.t_end,
            stop_times,
            guard: StabilityGuard {
                on_unstable: self.on_unstable,
                interval: self.guard_interval,
            },
            cancel: None,
            jacobian: JacobianPolicy {
                refresh_on_reject: self.refresh_on_reject,
                cusp_update: self.cusp_update,
            },
        }
    }
}

/// The initial state: `q(0)`, `v(0)` and a seeded perturbation of `q(0)`, every field with a
/// default (the paper's robot at rest in its initial configuration).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct InitialConfig {
    /// `q(0)` (the plant's `nq` coordinates). By default the paper's
    /// `(0, 0, 0, −0.458, 2.19, −0.161)`.
    pub q: Vec<f64>,
    /// `v(0)` (the plant's `nv` rates). By default zero.
    pub qd: Vec<f64>,
    /// Standard deviation of a seeded perturbation added to `q(0)` (0: none). By default 0.
    pub q_sigma: f64,
    /// URDF robots without `q`: the base's initial position `[m]` (world), over the
    /// model's neutral configuration.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub base_position: Option<[f64; 3]>,
    /// URDF robots without `q`: the base's initial orientation as a rotation vector
    /// `[rad]` (world; a planar base: `[0, 0, θ]`).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub base_rotation: Option<[f64; 3]>,
    /// URDF robots without `q`: joint coordinates by name `[rad or m]`.
    #[cfg_attr(
        feature = "serde",
        serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")
    )]
    pub joints: std::collections::BTreeMap<String, f64>,
}

impl Default for InitialConfig {
    fn default() -> Self {
        Self {
            q: vec![0.0, 0.0, 0.0, -0.458, 2.19, -0.161],
            qd: vec![0.0; 6],
            q_sigma: 0.0,
            base_position: None,
            base_rotation: None,
            joints: std::collections::BTreeMap::new(),
        }
    }
}

impl InitialConfig {
    /// Checks the lengths against the plant's `nq` coordinates and `nv` rates (described,
    /// for the message, by `q_names` and `v_names`), finiteness, and `q_sigma ≥ 0`.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming the first offending field.
    pub fn validate(&self, q_names: &str, v_names: &str) -> Result<(), InvalidConfig> {
        for (key, values, names) in [("q", &self.q, q_names), ("qd", &self.qd, v_names)] {
            let want = names.split(", ").count();
            if values.len() != want {
                return Err(invalid(
                    key,
                    format!("{} numbers", values.len()),
                    format!("{want} numbers ({names})"),
                ));
            }
            if let Some(k) = values.iter().position(|x| !x.is_finite()) {
                return Err(invalid(
                    &format!("{key}[{k}]"),
                    format!("{:?}", values[k]),
                    "finite numbers",
                ));
            }
        }
        if !(self.q_sigma.is_finite() && self.q_sigma >= 0.0) {
            return Err(invalid(
                "q_sigma",
                format!("{:?}", self.q_sigma),
                "a finite standard deviation >= 0",
            ));
        }
        Ok(())
    }
}

/// The model error (27) the controller sees: every element of `ΔJ` (nv × nv) and `ΔB`
/// (nv × nu) drawn as `sigma · N(0, 1)` from the run's seed, or given explicitly (either or
/// both).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct UncertaintyConfig {
    /// Standard deviation of each element of `ΔJ`, `ΔB`. By default 0.1 (the paper).
    pub sigma: f64,
    /// What `sigma` is relative to. By default [`UncertaintyScale::Absolute`] (the paper).
    #[cfg_attr(
        feature = "serde",
        serde(skip_serializing_if = "UncertaintyScale::is_absolute")
    )]
    pub scale: UncertaintyScale,
    /// An explicit `ΔJ` (rows), replacing its draw.
    #[cfg_attr(
        feature = "serde",
        serde(rename = "dJ", skip_serializing_if = "Option::is_none")
    )]
    pub dj: Option<Vec<Vec<f64>>>,
    /// An explicit `ΔB` (rows), replacing its draw.
    #[cfg_attr(
        feature = "serde",
        serde(rename = "dB", skip_serializing_if = "Option::is_none")
    )]
    pub db: Option<Vec<Vec<f64>>>,
    /// URDF robots: the relative error of each link's mass in the controller's model
    /// (model-based laws): the factor `exp(mass_sigma · N(0, 1))` per link, drawn after
    /// `ΔJ`, `ΔB`. By default 0 (the exact model).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "is_zero"))]
    pub mass_sigma: f64,
    /// The same for each link's rotational inertia. By default 0.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "is_zero"))]
    pub inertia_sigma: f64,
}

/// What the model error's `sigma` is relative to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum UncertaintyScale {
    /// Every element of `ΔJ`, `ΔB` is `sigma · N(0, 1)` in the matrices' own units, whatever
    /// the robot's scale (the paper's (27)). The default.
    #[default]
    Absolute,
    /// Every element of `ΔJ` is `sigma · N(0, 1)` times the root mean square of the
    /// elements of `J(q0)`, and of `ΔB` times that of `B(q0)`: `sigma` is a relative error,
    /// the same meaning on a 0.5 m arm and on a 5 m one.
    Relative,
}

impl UncertaintyScale {
    /// Whether it is the default.
    pub fn is_absolute(&self) -> bool {
        *self == Self::Absolute
    }
}

/// The root mean square of the elements of `m` (0 for an empty matrix).
pub fn rms<R: Dim, C: Dim, S: nalgebra::RawStorage<f64, R, C>>(
    m: &nalgebra::Matrix<f64, R, C, S>,
) -> f64 {
    let n = m.nrows() * m.ncols();
    if n == 0 {
        0.0
    } else {
        (m.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt()
    }
}

#[cfg(feature = "serde")]
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl Default for UncertaintyConfig {
    fn default() -> Self {
        Self {
            sigma: 0.1,
            scale: UncertaintyScale::Absolute,
            dj: None,
            db: None,
            mass_sigma: 0.0,
            inertia_sigma: 0.0,
        }
    }
}

impl UncertaintyConfig {
    /// Checks `sigma` (finite, ≥ 0) and the explicit matrices' shapes (`nv × nv`,
    /// `nv × nu`) and elements (finite).
    ///
    /// # Errors
    /// [`InvalidConfig`] naming the first offending field, row or element.
    pub fn validate(&self, nv: usize, nu: usize) -> Result<(), InvalidConfig> {
        for (key, value) in [
            ("sigma", self.sigma),
            ("mass_sigma", self.mass_sigma),
            ("inertia_sigma", self.inertia_sigma),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(invalid(
                    key,
                    format!("{value:?}"),
                    "a finite standard deviation >= 0",
                ));
            }
        }
        for (key, m, cols) in [("dJ", &self.dj, nv), ("dB", &self.db, nu)] {
            let Some(m) = m else { continue };
            let expected = format!("{nv} rows of {cols} finite numbers");
            if m.len() != nv {
                return Err(invalid(key, format!("{} rows", m.len()), expected));
            }
            for (r, row) in m.iter().enumerate() {
                if row.len() != cols {
                    return Err(invalid(
                        &format!("{key}[{r}]"),
                        format!("{} numbers", row.len()),
                        expected,
                    ));
                }
                if let Some(c) = row.iter().position(|x| !x.is_finite()) {
                    return Err(invalid(
                        &format!("{key}[{r}][{c}]"),
                        format!("{:?}", row[c]),
                        expected,
                    ));
                }
            }
        }
        Ok(())
    }

    /// The factors of `ΔJ` and `ΔB` that `scale` asks for, from `J(q0)` and `B(q0)`:
    /// `(1, 1)` when absolute, their elements' root mean squares ([`rms`]) when relative.
    pub fn factors<N: Dim, M: Dim, SJ, SB>(
        &self,
        j: &nalgebra::Matrix<f64, N, N, SJ>,
        b: &nalgebra::Matrix<f64, N, M, SB>,
    ) -> (f64, f64)
    where
        SJ: nalgebra::RawStorage<f64, N, N>,
        SB: nalgebra::RawStorage<f64, N, M>,
    {
        match self.scale {
            UncertaintyScale::Absolute => (1.0, 1.0),
            UncertaintyScale::Relative => (rms(j), rms(b)),
        }
    }

    /// The model error for `n` task coordinates and `m` inputs: drawn from `rng` (always,
    /// so that the stream does not depend on which matrix is explicit), each draw of `ΔJ`
    /// and `ΔB` times its factor of `factors` ([`UncertaintyConfig::factors`]), then the
    /// explicit matrices in place of the draws.
    ///
    /// # Panics
    /// If an explicit matrix has not the validated shape.
    pub fn uncertainty<N: Dim, M: Dim, R: Rng + ?Sized>(
        &self,
        n: N,
        m: M,
        factors: (f64, f64),
        rng: &mut R,
    ) -> Uncertainty<N, M>
    where
        DefaultAllocator: Allocator<N, N> + Allocator<N, M>,
    {
        let mut u = Uncertainty::draw(self.sigma, n, m, rng);
        let (fj, fb) = factors;
        // Exact for the default: ×1 keeps every bit.
        if fj != 1.0 {
            u.dj *= fj;
        }
        if fb != 1.0 {
            u.db *= fb;
        }
        if let Some(dj) = &self.dj {
            u.dj = OMatrix::from_fn_generic(n, n, |r, c| dj[r][c]);
        }
        if let Some(db) = &self.db {
            u.db = OMatrix::from_fn_generic(n, m, |r, c| db[r][c]);
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model error without mass or inertia errors writes neither key; with them, both.
    #[cfg(feature = "serde")]
    #[test]
    fn zero_mass_and_inertia_errors_are_left_out_when_written() {
        let plain = toml::to_string(&UncertaintyConfig::default()).unwrap();
        assert!(
            !plain.contains("mass_sigma") && !plain.contains("inertia_sigma"),
            "{plain}"
        );
        let scaled = UncertaintyConfig {
            mass_sigma: 0.05,
            inertia_sigma: 0.1,
            ..UncertaintyConfig::default()
        };
        let text = toml::to_string(&scaled).unwrap();
        assert!(
            text.contains("mass_sigma = 0.05") && text.contains("inertia_sigma = 0.1"),
            "{text}"
        );
        assert_eq!(toml::from_str::<UncertaintyConfig>(&text).unwrap(), scaled);
    }

    /// The runaway factor is left out when it is the default and written when it is not, so
    /// that a scenario's echo keeps a chosen one.
    #[cfg(feature = "serde")]
    #[test]
    fn a_runaway_factor_other_than_the_default_is_written() {
        let plain = toml::to_string(&IntegratorConfig::default()).unwrap();
        assert!(!plain.contains("runaway"), "{plain}");
        let chosen = IntegratorConfig {
            runaway: 50.0,
            ..IntegratorConfig::default()
        };
        let text = toml::to_string(&chosen).unwrap();
        assert!(text.contains("runaway = 50.0"), "{text}");
        assert_eq!(toml::from_str::<IntegratorConfig>(&text).unwrap(), chosen);
    }

    #[test]
    fn every_integrator_field_is_checked_by_name() {
        assert_eq!(IntegratorConfig::default().validate(), Ok(()));
        let key = |c: IntegratorConfig| c.validate().unwrap_err().key;
        let d = IntegratorConfig::default;
        assert_eq!(key(IntegratorConfig { t_end: 0.0, ..d() }), "t_end");
        assert_eq!(key(IntegratorConfig { dt: 30.0, ..d() }), "dt");
        assert_eq!(key(IntegratorConfig { dt: 0.0, ..d() }), "dt");
        assert_eq!(
            key(IntegratorConfig {
                control_dt: Some(-1.0),
                ..d()
            }),
            "control_dt"
        );
        assert_eq!(key(IntegratorConfig { rtol: 1.0, ..d() }), "rtol");
        assert_eq!(
            key(IntegratorConfig {
                atol: f64::NAN,
                ..d()
            }),
            "atol"
        );
        assert_eq!(key(IntegratorConfig { h_max: 0.0, ..d() }), "h_max");
        assert_eq!(
            key(IntegratorConfig {
                jacobian_reuse: 0,
                ..d()
            }),
            "jacobian_reuse"
        );
        // A key is checked whichever method is chosen, by the method that reads it, with the
        // value as written.
        for method in [MethodKind::Rosenbrock, MethodKind::Rk4, MethodKind::Dopri5] {
            let with = |c: IntegratorConfig| IntegratorConfig { method, ..c };
            let e = with(IntegratorConfig { dt: -2.5, ..d() })
                .validate()
                .unwrap_err();
            assert_eq!(
                (e.key.as_str(), e.value.as_str()),
                ("dt", "-2.5"),
                "{method:?}"
            );
            let e = with(IntegratorConfig { rtol: 1.0, ..d() })
                .validate()
                .unwrap_err();
            assert_eq!(
                (e.key.as_str(), e.value.as_str()),
                ("rtol", "1.0"),
                "{method:?}"
            );
            let e = with(IntegratorConfig {
                jacobian_reuse: 0,
                ..d()
            })
            .validate()
            .unwrap_err();
            assert_eq!((e.key.as_str(), e.value.as_str()), ("jacobian_reuse", "0"));
        }
        let e = IntegratorConfig {
            guard_interval: f64::INFINITY,
            ..d()
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.value.as_str()),
            ("guard_interval", "inf")
        );
        // The open ends of the ranges: a period > 0, a factor > 1.
        let at = |c: IntegratorConfig| c.validate().map_err(|e| e.key);
        assert_eq!(
            at(IntegratorConfig {
                guard_interval: 0.0,
                ..d()
            }),
            Err("guard_interval".into())
        );
        assert_eq!(
            at(IntegratorConfig {
                runaway: 1.0,
                ..d()
            }),
            Err("runaway".into())
        );
        assert_eq!(
            at(IntegratorConfig {
                runaway: 1.0 + 1e-9,
                ..d()
            }),
            Ok(())
        );
        // The library method agrees with the configuration's ranges.
        let c = IntegratorConfig { rtol: 1.0, ..d() };
        assert!(c.method().validate(c.t_end).is_err());
        assert!(d().method().validate(25.0).is_ok());
    }

    /// Issue 25: a relative `sigma` scales each draw by the root mean square of `J(q0)`'s
    /// (`B(q0)`'s) elements; an absolute one keeps the draws' bits.
    #[test]
    fn relative_sigma_scales_each_draw_by_the_rms_of_its_matrix() {
        use rand::SeedableRng;
        let j = nalgebra::Matrix2::new(3.0, 0.0, 0.0, 4.0);
        let b = nalgebra::Matrix2x3::new(1.0, 1.0, 1.0, 1.0, 1.0, 1.0);
        let relative = UncertaintyConfig {
            scale: UncertaintyScale::Relative,
            ..UncertaintyConfig::default()
        };
        // rms(J) = √((9 + 16) / 4) = 2.5, rms(B) = 1.
        assert_eq!(relative.factors(&j, &b), (2.5, 1.0));
        assert_eq!(UncertaintyConfig::default().factors(&j, &b), (1.0, 1.0));
        let rng = || rand_pcg::Pcg64Mcg::seed_from_u64(4);
        let abs = UncertaintyConfig::default().uncertainty(
            nalgebra::U2,
            nalgebra::U3,
            (1.0, 1.0),
            &mut rng(),
        );
        let rel = relative.uncertainty(nalgebra::U2, nalgebra::U3, (2.5, 3.0), &mut rng());
        assert_eq!(rel.dj, abs.dj * 2.5);
        assert_eq!(rel.db, abs.db * 3.0);
        // Statistics: over many draws of a large ΔJ, the sample deviation is σ · rms(J).
        let big =
            nalgebra::DMatrix::<f64>::from_fn(40, 40, |r, c| ((r * 7 + c * 3) % 11) as f64 - 5.0);
        let (fj, _) = relative.factors(&big, &big);
        let u = relative.uncertainty(nalgebra::Dyn(40), nalgebra::Dyn(40), (fj, fj), &mut rng());
        let n = 1600.0;
        let sd = (u.dj.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        // 1600 draws: the sample deviation is within 3·σ/√(2n) ≈ 5.3 % of σ at 3 standard errors.
        assert!(
            (sd / (0.1 * fj) - 1.0).abs() < 0.053,
            "sd {sd} vs {}",
            0.1 * fj
        );
    }

    #[test]
    fn uncertainty_shapes_are_checked_and_explicit_matrices_replace_the_draws() {
        use rand::SeedableRng;
        let c = UncertaintyConfig {
            dj: Some(vec![vec![0.5; 2]; 2]),
            ..UncertaintyConfig::default()
        };
        assert_eq!(c.validate(2, 3), Ok(()));
        let u = c.uncertainty(
            nalgebra::U2,
            nalgebra::U3,
            (1.0, 1.0),
            &mut rand_pcg::Pcg64Mcg::seed_from_u64(1),
        );
        assert!(u.dj.iter().all(|&x| x == 0.5));
        // ΔB keeps its draw, which is the one without an explicit ΔJ (the stream is the same).
        let drawn = UncertaintyConfig::default().uncertainty(
            nalgebra::U2,
            nalgebra::U3,
            (1.0, 1.0),
            &mut rand_pcg::Pcg64Mcg::seed_from_u64(1),
        );
        assert_eq!(u.db, drawn.db);
        assert_ne!(drawn.dj, u.dj);
        let e = c.validate(3, 3).unwrap_err();
        assert_eq!((e.key.as_str(), e.value.as_str()), ("dJ", "2 rows"));
        let c = UncertaintyConfig {
            db: Some(vec![vec![0.0, 1.0, f64::NAN], vec![0.0; 3]]),
            ..UncertaintyConfig::default()
        };
        assert_eq!(c.validate(2, 3).unwrap_err().key, "dB[0][2]");
        let c = UncertaintyConfig {
            sigma: -1.0,
            ..UncertaintyConfig::default()
        };
        assert_eq!(c.validate(2, 3).unwrap_err().key, "sigma");
    }

    #[test]
    fn initial_state_lengths_are_the_plants() {
        let names = "x_c, y_c, θ, y1, y2, y3";
        assert_eq!(InitialConfig::default().validate(names, names), Ok(()));
        let c = InitialConfig {
            q: vec![0.0; 5],
            ..InitialConfig::default()
        };
        let e = c.validate(names, names).unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.value.as_str(), e.expected.as_str()),
            ("q", "5 numbers", "6 numbers (x_c, y_c, θ, y1, y2, y3)")
        );
        let c = InitialConfig {
            qd: vec![0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0],
            ..InitialConfig::default()
        };
        assert_eq!(c.validate(names, names).unwrap_err().key, "qd[2]");
    }
}
