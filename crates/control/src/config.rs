//! The laws as configuration values: which controller, with which gains.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimMin, OVector};
use spacemanip_settings::InvalidConfig;

use crate::{
    Command, ComputedTorque, ControlInput, Controller, Cusp, Error, Gains, TransposePd, Tsm,
};

/// Gains of the PD-type baselines ([`TransposePd`], [`ComputedTorque`]).
///
/// With the `serde` feature these are the keys of a scenario's `[controller]` section for
/// `kind = "transpose-pd"` or `"computed-torque"`, every key optional.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct PdGains {
    /// Proportional gain `K_p` `[1/s²]`. By default 25.
    pub kp: f64,
    /// Derivative gain `K_d` `[1/s]`. By default 10.
    pub kd: f64,
}

impl Default for PdGains {
    fn default() -> Self {
        Self { kp: 25.0, kd: 10.0 }
    }
}

impl PdGains {
    /// Both gains finite and `≥ 0`.
    ///
    /// # Errors
    /// [`Error::InvalidGain`] naming the gain.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, value) in [("kp", self.kp), ("kd", self.kd)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(Error::InvalidGain(InvalidConfig::number(
                    name,
                    value,
                    "a finite gain >= 0",
                )));
            }
        }
        Ok(())
    }
}

/// A law as a scenario chooses it: its `kind` and its settings (the `[controller]` section's
/// other keys). Registering it in `laws!` below makes it a [`ControllerConfig`] and an
/// [`AnyController`] variant, readable from a scenario and run by every command.
pub trait RegisteredLaw: Sized {
    /// Its `kind` in a scenario's `[controller]` section.
    const KIND: &'static str;
    /// Its settings.
    type Settings;

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidGain`] naming the gain.
    fn validate(settings: &Self::Settings) -> Result<(), Error>;

    /// The law with these settings.
    ///
    /// # Errors
    /// As [`RegisteredLaw::validate`].
    fn with(settings: Self::Settings) -> Result<Self, Error>;
}

/// Generates [`ControllerConfig`], [`AnyController`] and [`AnyStart`] from the registered
/// laws, and the dispatch of the [`Controller`] methods over them.
macro_rules! laws {
    ($($(#[$doc:meta])* $variant:ident($law:ty) = $kind:literal,)+) => {
        /// A controller chosen at run time, with its settings: one variant per registered
        /// law. With the `serde` feature it serialises as a scenario's `[controller]`
        /// section (`kind` and the law's own keys).
        #[derive(Debug, Clone, Copy, PartialEq)]
        #[cfg_attr(
            feature = "serde",
            derive(serde::Serialize, serde::Deserialize),
            serde(tag = "kind")
        )]
        pub enum ControllerConfig {
            $($(#[$doc])* #[cfg_attr(feature = "serde", serde(rename = $kind))]
            $variant(<$law as RegisteredLaw>::Settings),)+
        }

        /// One of the registered laws, chosen at run time ([`ControllerConfig::build`]).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum AnyController {
            $($(#[$doc])* $variant($law),)+
        }

        /// The memory of an [`AnyController`]: its law's [`Controller::Start`].
        #[derive(Debug, Clone, PartialEq)]
        pub enum AnyStart<N: Dim + DimMin<N, Output = N>>
        where
            DefaultAllocator: Allocator<N> + Allocator<N, N>,
        {
            $($(#[$doc])* $variant(<$law as Controller<N>>::Start),)+
        }

        impl ControllerConfig {
            /// The kinds, as scenario files name them, in the order of the registry.
            pub const KINDS: [&'static str; [$($kind),+].len()] = [$($kind),+];

            /// The kind's name.
            pub fn kind(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => <$law as RegisteredLaw>::KIND,)+
                }
            }

            /// Checks the settings.
            ///
            /// # Errors
            /// [`Error::InvalidGain`] naming the gain.
            pub fn validate(&self) -> Result<(), Error> {
                match self {
                    $(Self::$variant(g) => <$law as RegisteredLaw>::validate(g),)+
                }
            }

            /// The controller.
            ///
            /// # Errors
            /// As [`ControllerConfig::validate`].
            pub fn build(&self) -> Result<AnyController, Error> {
                Ok(match *self {
                    $(Self::$variant(g) => AnyController::$variant(<$law as RegisteredLaw>::with(g)?),)+
                })
            }
        }

        #[cfg(feature = "serde")]
        impl ControllerConfig {
            /// Reads the settings of the law named `kind` (one of
            /// [`ControllerConfig::KINDS`]) from a section without its `kind` key, so that an
            /// unknown or mistyped key is reported against the keys of that kind (serde's
            /// internally tagged form would lose the key's path). `Ok(None)`: no law has that
            /// name.
            ///
            /// # Errors
            /// The deserializer's error for a key the kind does not have or a mistyped value.
            pub fn deserialize_kind<'de, D: serde::Deserializer<'de>>(
                kind: &str,
                section: D,
            ) -> Result<Option<Self>, D::Error> {
                use serde::Deserialize;
                Ok(Some(match kind {
                    $($kind => Self::$variant(<$law as RegisteredLaw>::Settings::deserialize(section)?),)+
                    _ => return Ok(None),
                }))
            }
        }

        impl<N: Dim + DimMin<N, Output = N>> Controller<N> for AnyController
        where
            DefaultAllocator: Allocator<N> + Allocator<N, N>,
        {
            type Start = AnyStart<N>;

            fn name(&self) -> &'static str {
                match self {
                    $(Self::$variant(c) => Controller::<N>::name(c),)+
                }
            }

            fn start(&self, input: &ControlInput<'_, N>) -> AnyStart<N> {
                match self {
                    $(Self::$variant(c) => AnyStart::$variant(c.start(input)),)+
                }
            }

            /// # Panics
            /// If `start` was not made by this controller's [`Controller::start`].
            #[inline(always)]
            fn control(
                &self,
                start: &AnyStart<N>,
                z: &OVector<f64, N>,
                input: &ControlInput<'_, N>,
            ) -> Result<Command<N>, Error> {
                match (self, start) {
                    $((Self::$variant(c), AnyStart::$variant(s)) => c.control(s, z, input),)+
                    #[allow(unreachable_patterns)]
                    _ => unreachable!("a law's start is made by its own `start`"),
                }
            }

            /// # Panics
            /// If `start` was not made by this controller's [`Controller::start`].
            #[inline(always)]
            fn control_into(
                &self,
                start: &AnyStart<N>,
                z: &OVector<f64, N>,
                input: &ControlInput<'_, N>,
                out: &mut Command<N>,
            ) -> Result<(), Error> {
                match (self, start) {
                    $((Self::$variant(c), AnyStart::$variant(s)) => {
                        c.control_into(s, z, input, out)
                    })+
                    #[allow(unreachable_patterns)]
                    _ => unreachable!("a law's start is made by its own `start`"),
                }
            }

            fn reads_model(&self) -> bool {
                match self {
                    $(Self::$variant(c) => Controller::<N>::reads_model(c),)+
                }
            }

            fn cusp(
                &self,
                input: &ControlInput<'_, N>,
                s: &OVector<f64, N>,
                z_dot: &OVector<f64, N>,
            ) -> Option<Cusp<N>> {
                match self {
                    $(Self::$variant(c) => c.cusp(input, s, z_dot),)+
                }
            }

            fn cusp_into(
                &self,
                input: &ControlInput<'_, N>,
                s: &OVector<f64, N>,
                z_dot: &OVector<f64, N>,
                out: &mut Cusp<N>,
            ) -> bool {
                match self {
                    $(Self::$variant(c) => c.cusp_into(input, s, z_dot, out),)+
                }
            }

            fn boundary_layer(&self) -> Option<f64> {
                match self {
                    $(Self::$variant(c) => Controller::<N>::boundary_layer(c),)+
                }
            }
        }
    };
}

laws! {
    /// The TSM law (9), (12), (14), (15)/(20) ([`Tsm`]).
    Tsm(Tsm) = "tsm",
    /// The transposed-Jacobian PD baseline ([`TransposePd`]).
    TransposePd(TransposePd) = "transpose-pd",
    /// The computed-torque baseline ([`ComputedTorque`]).
    ComputedTorque(ComputedTorque) = "computed-torque",
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self::Tsm(Gains::paper())
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::U6;

    use super::*;

    #[test]
    fn every_kind_is_validated_built_and_named() {
        let tsm = ControllerConfig::Tsm(Gains::paper());
        let pd = ControllerConfig::TransposePd(PdGains::default());
        let ct = ControllerConfig::ComputedTorque(PdGains::default());
        for (c, kind) in [(tsm, "tsm"), (pd, "transpose-pd"), (ct, "computed-torque")] {
            assert_eq!(c.validate(), Ok(()));
            assert_eq!(c.kind(), kind);
            assert_eq!(Controller::<U6>::name(&c.build().unwrap()), kind);
        }
        let bad_tsm = ControllerConfig::Tsm(Gains {
            eps: 0.0,
            ..Gains::paper()
        });
        let bad_pd = PdGains {
            kd: -1.0,
            ..PdGains::default()
        };
        for (c, name) in [
            (bad_tsm, "eps"),
            (ControllerConfig::TransposePd(bad_pd), "kd"),
            (ControllerConfig::ComputedTorque(bad_pd), "kd"),
        ] {
            let err = c.validate().unwrap_err();
            assert!(
                matches!(&err, Error::InvalidGain(e) if e.key == name),
                "{err}"
            );
            assert!(c.build().is_err());
        }
    }

    /// The analytic cusps of the TSM law pass through [`AnyController`]; the baselines have
    /// none.
    #[test]
    fn the_tsm_laws_cusps_pass_through() {
        use nalgebra::{SMatrix, SVector};
        let (e, e_dot) = (
            SVector::<f64, 2>::new(1e-3, -2e-3),
            SVector::<f64, 2>::new(0.0, 3e-3),
        );
        let (zero, j_hat) = (SVector::zeros(), SMatrix::<f64, 2, 2>::identity());
        let input = ControlInput {
            e: &e,
            e_dot: &e_dot,
            pdd_d: &zero,
            bias: &zero,
            v_norm_sq: 0.0,
            disturbance_gain: 0.0,
            j_hat: &j_hat,
            mass: &j_hat,
            nle: &zero,
            bound_rate: None,
        };
        let (s, z_dot) = (
            SVector::<f64, 2>::new(0.2, -0.1),
            SVector::<f64, 2>::new(0.5, 0.25),
        );
        let tsm = Tsm::new(Gains::paper()).unwrap();
        let want = Controller::<nalgebra::U2>::cusp(&tsm, &input, &s, &z_dot);
        assert!(want.is_some());
        assert_eq!(
            Controller::<nalgebra::U2>::cusp(&AnyController::Tsm(tsm), &input, &s, &z_dot),
            want
        );
        let pd = ControllerConfig::TransposePd(PdGains::default())
            .build()
            .unwrap();
        assert_eq!(
            Controller::<nalgebra::U2>::cusp(&pd, &input, &s, &z_dot),
            None
        );
    }

    #[test]
    fn the_baselines_keep_their_gains() {
        let g = PdGains { kp: 3.0, kd: 4.0 };
        assert_eq!(ComputedTorque::new(g).unwrap().gains(), &g);
        assert_eq!(TransposePd::new(g).unwrap().gains(), &g);
    }

    /// A `[controller]` section's keys are read as the gains of the kind it names.
    #[cfg(feature = "serde")]
    #[test]
    fn each_kind_reads_its_own_gains() {
        use serde::de::value::{Error as DeError, MapDeserializer};
        let read = |kind: &str, keys: Vec<(&'static str, f64)>| {
            ControllerConfig::deserialize_kind(
                kind,
                MapDeserializer::<_, DeError>::new(keys.into_iter()),
            )
        };
        let pd = PdGains { kp: 3.0, kd: 4.0 };
        let keys = || vec![("kp", 3.0), ("kd", 4.0)];
        assert_eq!(
            read("transpose-pd", keys()).unwrap(),
            Some(ControllerConfig::TransposePd(pd))
        );
        assert_eq!(
            read("computed-torque", keys()).unwrap(),
            Some(ControllerConfig::ComputedTorque(pd))
        );
        let tsm = Gains {
            eps: 0.02,
            ..Gains::paper()
        };
        assert_eq!(
            read("tsm", vec![("eps", 0.02)]).unwrap(),
            Some(ControllerConfig::Tsm(tsm))
        );
        assert_eq!(read("pid", keys()).unwrap(), None);
        assert!(read("tsm", keys()).is_err());
    }

    /// The boundary layer of the chattering diagnostics: the TSM law's `ε`, none for the
    /// baselines (directly and through [`AnyController`]).
    #[test]
    fn only_the_tsm_law_has_a_boundary_layer() {
        let g = Gains {
            eps: 0.037,
            ..Gains::paper()
        };
        let tsm = ControllerConfig::Tsm(g).build().unwrap();
        assert_eq!(Controller::<U6>::boundary_layer(&tsm), Some(0.037));
        for c in [
            ControllerConfig::TransposePd(PdGains::default()),
            ControllerConfig::ComputedTorque(PdGains::default()),
        ] {
            let any = c.build().unwrap();
            assert_eq!(Controller::<U6>::boundary_layer(&any), None);
            match any {
                AnyController::TransposePd(b) => {
                    assert_eq!(Controller::<U6>::boundary_layer(&b), None)
                }
                AnyController::ComputedTorque(b) => {
                    assert_eq!(Controller::<U6>::boundary_layer(&b), None)
                }
                AnyController::Tsm(_) => unreachable!(),
            }
        }
    }
}
