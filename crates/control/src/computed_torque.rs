//! Inverse-Jacobian computed torque, a model-based baseline on the TSM law's interface.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimMin, OVector};

use crate::{Command, ControlInput, Controller, Error, PdGains, RegisteredLaw};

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

impl RegisteredLaw for ComputedTorque {
    const KIND: &'static str = "computed-torque";
    type Settings = PdGains;

    fn validate(settings: &PdGains) -> Result<(), Error> {
        settings.validate()
    }

    fn with(settings: PdGains) -> Result<Self, Error> {
        Self::new(settings)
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

    /// [`Controller::control`] into `out`, bit for bit: the same partial-pivoting LU of
    /// `Ĵ` as nalgebra's (the same pivots and operations), on the stack for `nv ≤`
    /// `STACK_NV` = 32 (on the heap beyond), with `v̇*` in `out.s` until `τ` is formed.
    ///
    /// # Errors
    /// As [`Controller::control`].
    #[inline(never)]
    fn control_into(
        &self,
        _start: &(),
        _z: &OVector<f64, N>,
        input: &ControlInput<'_, N>,
        out: &mut Command<N>,
    ) -> Result<(), Error> {
        let (kp, kd) = (self.gains.kp, self.gains.kd);
        let n = input.e.len();
        let qdd = &mut out.s;
        for i in 0..n {
            qdd[i] = input.pdd_d[i] - input.e_dot[i] * kd - input.e[i] * kp - input.bias[i];
        }
        let mut stack = [0.0; STACK_NV * STACK_NV];
        let mut swaps = [0usize; STACK_NV];
        let mut heap: (Vec<f64>, Vec<usize>);
        let (lu, perm) = if n <= STACK_NV {
            (&mut stack[..n * n], &mut swaps[..n])
        } else {
            heap = (vec![0.0; n * n], vec![0; n]);
            (&mut heap.0[..], &mut heap.1[..])
        };
        if !lu_solve(input.j_hat, lu, perm, qdd) {
            // |det Ĵ|: the product of U's pivots, as nalgebra's `determinant`.
            let det = (0..n).fold(1.0, |d, i| d * lu[i * n + i]);
            return Err(Error::SingularJacobian { det: det.abs() });
        }
        input.mass.mul_to(qdd, &mut out.y);
        out.y += input.nle;
        out.u.copy_from(&out.y);
        out.s.fill(0.0);
        out.scale = 1.0;
        out.w_bound = 0.0;
        out.z_dot.fill(0.0);
        Ok(())
    }
}

/// The largest `nv` whose LU [`ComputedTorque`]'s `control_into` keeps on the stack.
const STACK_NV: usize = 32;

/// `b ← A⁻¹ b` by the LU with partial pivoting of nalgebra's `Matrix::lu` and `LU::solve`,
/// operation for operation (first largest pivot of each column, elimination by the
/// pivot's reciprocal, row-oriented substitutions as column updates), with `A` (n × n)
/// copied into `lu` (column-major, n²) and the row swaps into `perm` (n); `false` if a pivot
/// of `U` is zero (the factors stay in `lu`).
fn lu_solve<N: Dim>(
    a: &nalgebra::OMatrix<f64, N, N>,
    lu: &mut [f64],
    perm: &mut [usize],
    b: &mut OVector<f64, N>,
) -> bool
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    let n = b.len();
    lu.copy_from_slice(a.as_slice());
    let at = |r: usize, c: usize| r + c * n;
    for i in 0..n {
        let mut piv = i;
        for r in i + 1..n {
            if lu[at(r, i)].abs() > lu[at(piv, i)].abs() {
                piv = r;
            }
        }
        perm[i] = piv;
        let diag = lu[at(piv, i)];
        if diag == 0.0 {
            continue;
        }
        if piv != i {
            for c in 0..n {
                lu.swap(at(i, c), at(piv, c));
            }
        }
        let inv = 1.0 / diag;
        for r in i + 1..n {
            lu[at(r, i)] *= inv;
        }
        for c in i + 1..n {
            let p = lu[at(i, c)];
            for r in i + 1..n {
                lu[at(r, c)] = -p * lu[at(r, i)] + lu[at(r, c)];
            }
        }
    }
    for (i, &p) in perm.iter().enumerate() {
        b.swap_rows(i, p);
    }
    for i in 0..n {
        let coeff = b[i];
        for r in i + 1..n {
            b[r] += -coeff * lu[at(r, i)];
        }
    }
    for i in (0..n).rev() {
        let diag = lu[at(i, i)];
        if diag == 0.0 {
            return false;
        }
        let coeff = b[i] / diag;
        b[i] = coeff;
        for r in 0..i {
            b[r] += -coeff * lu[at(r, i)];
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector, Dyn, SMatrix, SVector, U6};

    /// A control input of dimension `n` from smooth, non-symmetric fills.
    fn input_parts(n: usize, seed: f64) -> (DMatrix<f64>, DMatrix<f64>, [DVector<f64>; 5]) {
        let m = |k: f64| DMatrix::from_fn(n, n, |r, c| ((r * n + c) as f64 * 0.37 + k).sin());
        let v = |k: f64| DVector::from_fn(n, |i, _| ((i as f64 + 1.0) * 0.61 + k).cos());
        let mut mass = m(seed + 1.0);
        mass = &mass * mass.transpose() + DMatrix::identity(n, n);
        (
            m(seed),
            mass,
            [0.1, 0.2, 0.3, 0.4, 0.5].map(|k| v(seed + k)),
        )
    }

    fn input<'a, N: Dim>(
        j: &'a nalgebra::OMatrix<f64, N, N>,
        mass: &'a nalgebra::OMatrix<f64, N, N>,
        v: &'a [OVector<f64, N>; 5],
    ) -> ControlInput<'a, N>
    where
        DefaultAllocator: Allocator<N> + Allocator<N, N>,
    {
        ControlInput {
            e: &v[0],
            e_dot: &v[1],
            pdd_d: &v[2],
            bias: &v[3],
            v_norm_sq: 0.3,
            disturbance_gain: 1.0,
            j_hat: j,
            mass,
            nle: &v[4],
            bound_rate: None,
        }
    }

    /// `control_into` writes the owned `control`'s command to the bit, at a static and a
    /// run-time size, on the stack and past `STACK_NV`, and refuses a singular `Ĵ` with
    /// the same determinant.
    #[test]
    fn control_into_is_control_bit_for_bit() {
        let law = ComputedTorque::new(PdGains { kp: 3.0, kd: 2.5 }).unwrap();
        for (n, seed) in [(6, 0.0), (9, 1.0), (13, 2.0), (STACK_NV + 3, 3.0)] {
            let (j, mass, v) = input_parts(n, seed);
            let inp = input::<Dyn>(&j, &mass, &v);
            let z = DVector::zeros(n);
            let want = law.control(&(), &z, &inp).unwrap();
            let mut got = Command::zeros_generic(Dyn(n));
            got.s.fill(7.0);
            got.z_dot.fill(7.0);
            law.control_into(&(), &z, &inp, &mut got).unwrap();
            assert_eq!(got, want, "nv = {n}");
            // The static size takes the same path.
            if n == 6 {
                let js = SMatrix::<f64, 6, 6>::from_fn(|r, c| j[(r, c)]);
                let ms = SMatrix::<f64, 6, 6>::from_fn(|r, c| mass[(r, c)]);
                let vs = v.clone().map(|x| SVector::<f64, 6>::from_fn(|i, _| x[i]));
                let inp = input::<U6>(&js, &ms, &vs);
                let mut got = Command::zeros_generic(U6);
                law.control_into(&(), &SVector::zeros(), &inp, &mut got)
                    .unwrap();
                assert_eq!(got.y.as_slice(), want.y.as_slice());
            }
            // A singular Ĵ: two equal rows.
            let mut sing = j.clone();
            let row = sing.row(1).into_owned();
            sing.set_row(3, &row);
            let inp = input::<Dyn>(&sing, &mass, &v);
            let want = law.control(&(), &z, &inp);
            let got = law.control_into(&(), &z, &inp, &mut Command::zeros_generic(Dyn(n)));
            match (&want, &got) {
                (Err(_), Err(_)) => assert_eq!(want.unwrap_err(), got.unwrap_err()),
                (Ok(w), Err(e)) => panic!("nv = {n}: control {w:?}, control_into {e:?}"),
                _ => assert_eq!(got.map(|_| ()), want.map(|_| ()), "nv = {n}"),
            }
        }
    }
}
