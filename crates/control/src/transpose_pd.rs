//! The classic transposed-Jacobian PD law, a baseline on the TSM law's interface.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector};

use crate::{Command, ControlInput, Controller, Error, PdGains, RegisteredLaw};

/// Transposed-Jacobian PD: `u = −K_p e − K_d ė`, `y = Ĵᵀ u` (then `v = B̂⁺ y`, (9)).
/// Stateless; no model of the dynamics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransposePd {
    gains: PdGains,
}

impl TransposePd {
    /// Validates `gains`.
    ///
    /// # Errors
    /// [`Error::InvalidGain`] as [`PdGains::validate`].
    pub fn new(gains: PdGains) -> Result<Self, Error> {
        gains.validate()?;
        Ok(Self { gains })
    }

    /// The gains.
    pub fn gains(&self) -> &PdGains {
        &self.gains
    }
}

impl RegisteredLaw for TransposePd {
    const KIND: &'static str = "transpose-pd";
    type Settings = PdGains;

    fn validate(settings: &PdGains) -> Result<(), Error> {
        settings.validate()
    }

    fn with(settings: PdGains) -> Result<Self, Error> {
        Self::new(settings)
    }
}

impl<N: Dim> Controller<N> for TransposePd
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    type Start = ();

    fn name(&self) -> &'static str {
        "transpose-pd"
    }

    fn start(&self, _input: &ControlInput<'_, N>) {}

    fn control(
        &self,
        start: &(),
        z: &OVector<f64, N>,
        input: &ControlInput<'_, N>,
    ) -> Result<Command<N>, Error> {
        let mut out = Command::zeros_generic(z.shape_generic().0);
        self.control_into(start, z, input, &mut out)?;
        Ok(out)
    }

    fn control_into(
        &self,
        _start: &(),
        _z: &OVector<f64, N>,
        input: &ControlInput<'_, N>,
        out: &mut Command<N>,
    ) -> Result<(), Error> {
        let (kp, kd) = (self.gains.kp, self.gains.kd);
        out.u
            .zip_zip_apply(input.e, input.e_dot, |u, e, ed| *u = -e * kp - ed * kd);
        input.j_hat.tr_mul_to(&out.u, &mut out.y);
        out.scale = 1.0;
        out.s.fill(0.0);
        out.w_bound = 0.0;
        out.z_dot.fill(0.0);
        Ok(())
    }

    fn reads_model(&self) -> bool {
        false
    }
}
