//! The classic transposed-Jacobian PD law, a baseline on the TSM law's interface.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector};

use crate::{Command, ControlInput, Controller, Error, PdGains};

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
        _start: &(),
        _z: &OVector<f64, N>,
        input: &ControlInput<'_, N>,
    ) -> Result<Command<N>, Error> {
        let u = -input.e * self.gains.kp - input.e_dot * self.gains.kd;
        let zero = u.map(|_| 0.0);
        Ok(Command {
            y: input.j_hat.tr_mul(&u),
            scale: 1.0,
            u,
            s: zero.clone(),
            w_bound: 0.0,
            z_dot: zero,
        })
    }
}
