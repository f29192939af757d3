//! Inverse-Jacobian computed torque, a model-based baseline on the TSM law's interface.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimMin, OVector};

use crate::{Command, ControlInput, Controller, Error, PdGains};

/// Computed torque with the law's model `M̂`, `Ĉv` and the estimate `Ĵ`:
/// `v̇* = Ĵ⁻¹(p̈_d − K_d ė − K_p e − J̇v)`, `y = τ = M̂ v̇* + Ĉv` (then `v = B̂⁺ y`, (9)).
/// It cancels the modelled dynamics but not the unknown force. Stateless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComputedTorque {
    gains: PdGains,
}

impl ComputedTorque {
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

impl<N: Dim + DimMin<N, Output = N>> Controller<N> for ComputedTorque
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    type Start = ();

    fn name(&self) -> &'static str {
        "computed-torque"
    }

    fn start(&self, _input: &ControlInput<'_, N>) {}

    /// # Errors
    /// [`Error::SingularJacobian`] if `Ĵ` cannot be inverted.
    // Kept out of line: a baseline's solve inlined into the loop's pass slows the TSM
    // law's path that shares it (`AnyController`).
    #[inline(never)]
    fn control(
        &self,
        _start: &(),
        _z: &OVector<f64, N>,
        input: &ControlInput<'_, N>,
    ) -> Result<Command<N>, Error> {
        let (kp, kd) = (self.gains.kp, self.gains.kd);
        let a_task = input.pdd_d - input.e_dot * kd - input.e * kp - input.bias;
        let lu = input.j_hat.clone().lu();
        let qdd = lu.solve(&a_task).ok_or_else(|| Error::SingularJacobian {
            det: lu.determinant().abs(),
        })?;
        let tau = input.mass * qdd + input.nle;
        let zero = tau.map(|_| 0.0);
        Ok(Command {
            y: tau.clone(),
            scale: 1.0,
            u: tau,
            s: zero.clone(),
            w_bound: 0.0,
            z_dot: zero,
        })
    }
}
