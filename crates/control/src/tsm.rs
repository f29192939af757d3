//! The TSM law: the surface (12), the bound (14), the laws (15)/(20), the gain of
//! Theorem 1, as a [`Controller`].

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector};

use crate::{Command, ControlInput, Controller, Cusp, Error};
use spacemanip_settings::InvalidConfig;

/// Which law of the paper turns `s` into `u`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum Law {
    /// Eq. (15): `u = −(c/a)(W + c0) s/‖s‖` for `s ≠ 0`, else 0. Chatters (Remark 1).
    Sign,
    /// Eq. (20): as (15) for `‖s‖ ≥ ε`, `−(c/a)(W + c0) s/ε` inside the boundary layer.
    /// The default, and what the paper simulates.
    #[default]
    BoundaryLayer,
}

/// Gains and estimates of the controller (9), (12), (14), (20). [`Gains::paper`] holds the
/// values of Section 4.
///
/// With the `serde` feature these are the keys of a scenario's `[controller]` section for
/// `kind = "tsm"`, every key optional (its value in [`Gains::paper`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct Gains {
    /// Which law, (15) or (20). By default (20).
    pub law: Law,
    /// `ω0` in (12) `[1/s²]`-scaled weight on `sig(e)^α1`. Paper: 2.
    pub omega0: f64,
    /// `ω1` in (12), weight on `sig(ė)^α2`. Paper: 6.
    pub omega1: f64,
    /// `α1 = a1/a2 ∈ (0, 1)`; `α2 = 2α1/(1 + α1)` is derived. Paper: 3/5.
    pub alpha1: f64,
    /// Boundary-layer width `ε` of (20). Paper: 0.01.
    pub eps: f64,
    /// `c' > 1` of Theorem 1. Paper: 2.4.
    pub c_prime: f64,
    /// `c0 > 0` of (15). Paper: 0.77.
    pub c0: f64,
    /// Lower bound `a` of (7). Paper: 0.1.
    pub a: f64,
    /// Bound `b1` of (8). Paper: 0.03.
    pub b1: f64,
    /// Bound `b2` of (8). Paper: 0.06.
    pub b2: f64,
    /// Weight `w1` of `‖q̇‖²` in (14). Paper: 1.
    pub w1: f64,
    /// Weight `w2` of the disturbance bound `α` in (14). Paper: 0.02.
    pub w2: f64,
    /// The force bound `F_bound` of the disturbance bound (2), `α = ‖J_dᵀ‖₂ F_bound` `[N]`
    /// (not given by the paper: docs/interpretation.md). By default 1.
    pub f_bound: f64,
}

impl Gains {
    /// The gains of the paper's Section 4 (`c = 2.4 / (1 − 0.9) = 24`).
    pub const fn paper() -> Self {
        Self {
            omega0: 2.0,
            omega1: 6.0,
            alpha1: 0.6,
            eps: 0.01,
            c_prime: 2.4,
            c0: 0.77,
            a: 0.1,
            b1: 0.03,
            b2: 0.06,
            w1: 1.0,
            w2: 0.02,
            law: Law::BoundaryLayer,
            f_bound: 1.0,
        }
    }

    /// Checks Theorem 1's conditions and the law's: `ω0, ω1, c0 > 0`, `c' > 1`,
    /// `a > 0`, `b1, b2 ≥ 0`, `0 ≤ b1 + b2 < a`, `ε > 0`, `0 < α1 < 1`, `w1, w2 ≥ 0`,
    /// `F_bound ≥ 0`, all finite.
    ///
    /// # Errors
    /// [`Error::InvalidGain`] naming the first offending gain.
    pub fn validate(&self) -> Result<(), Error> {
        let check = |name, value: f64, ok: bool, expected: &str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(Error::InvalidGain(InvalidConfig::number(
                    name, value, expected,
                )))
            }
        };
        check("omega0", self.omega0, self.omega0 > 0.0, "> 0")?;
        check("omega1", self.omega1, self.omega1 > 0.0, "> 0")?;
        check(
            "alpha1",
            self.alpha1,
            self.alpha1 > 0.0 && self.alpha1 < 1.0,
            "0 < alpha1 < 1",
        )?;
        check("eps", self.eps, self.eps > 0.0, "> 0")?;
        check("c_prime", self.c_prime, self.c_prime > 1.0, "> 1")?;
        check("c0", self.c0, self.c0 > 0.0, "> 0")?;
        check("a", self.a, self.a > 0.0, "> 0")?;
        check("b1", self.b1, self.b1 >= 0.0, ">= 0")?;
        check("b2", self.b2, self.b2 >= 0.0, ">= 0")?;
        let sum = self.b1 + self.b2;
        if !(sum.is_finite() && sum < self.a) {
            return Err(Error::InvalidGain(InvalidConfig::number(
                "b2",
                self.b2,
                format!("0 <= b1 + b2 < a (b1 + b2 = {sum:?}, a = {:?})", self.a),
            )));
        }
        check("w1", self.w1, self.w1 >= 0.0, ">= 0")?;
        check("w2", self.w2, self.w2 >= 0.0, ">= 0")?;
        check(
            "f_bound",
            self.f_bound,
            self.f_bound >= 0.0,
            "a finite force bound >= 0 [N]",
        )?;
        Ok(())
    }

    /// The gain `c = c' / (1 − (b1 + b2)/a)` of Theorem 1.
    pub fn c(&self) -> f64 {
        self.c_prime / (1.0 - (self.b1 + self.b2) / self.a)
    }

    /// `α2 = 2α1 / (1 + α1)` of (12).
    pub fn alpha2(&self) -> f64 {
        2.0 * self.alpha1 / (1.0 + self.alpha1)
    }
}

impl Default for Gains {
    fn default() -> Self {
        Self::paper()
    }
}

/// Element-wise sign-preserving power `sig(x)^a = sign(x) |x|^a` (required, not a style
/// choice: `α2 = 3/4` has an even denominator; docs/interpretation.md). `sig(0)^a = 0`.
pub fn sig<N: Dim>(x: &OVector<f64, N>, a: f64) -> OVector<f64, N>
where
    DefaultAllocator: Allocator<N>,
{
    let mut out = x.clone();
    Power::of(a).sig_into(x.as_slice(), out.as_mut_slice());
    out
}

/// How close (absolute) an exponent must be to `3/4` or `3/5` to be taken as that fraction:
/// a few ulp, the rounding of `α2 = 2α1/(1 + α1)` (which gives `0.7499999999999999` for
/// `α1 = 0.6`) and of the decimal `0.6` itself.
const EXPONENT_ULPS: f64 = 4.0 * f64::EPSILON;

/// An exponent of `sig(·)^a`, classified once. The paper's exponents take fast paths, exact
/// to a few ulp and several times cheaper than `powf`: `3/4` (its `α2`) through two square
/// roots, `3/5` (its `α1`) through [`pow_3_5`]; an `a` within [`EXPONENT_ULPS`] of either is
/// that fraction.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Power {
    ThreeQuarters,
    ThreeFifths,
    General(f64),
}

impl Power {
    fn of(a: f64) -> Self {
        if (a - 0.75).abs() <= EXPONENT_ULPS {
            Self::ThreeQuarters
        } else if (a - 0.6).abs() <= EXPONENT_ULPS {
            Self::ThreeFifths
        } else {
            Self::General(a)
        }
    }

    /// Scalar `sig(x)^a`.
    #[inline]
    fn sig(self, x: f64) -> f64 {
        if x == 0.0 {
            return 0.0;
        }
        let m = x.abs();
        let p = match self {
            Self::ThreeQuarters => {
                let r = m.sqrt();
                r * r.sqrt()
            }
            Self::ThreeFifths => pow_3_5(m),
            Self::General(a) => m.powf(a),
        };
        p.copysign(x)
    }

    /// [`Power::sig`] of every lane of `x` into `out` (of the same length), bit for bit: the
    /// exponent dispatched once and the lanes free of branches (zero by a select; for `3/5`,
    /// one test of all lanes for an input off [`pow_3_5`]'s fast path, which sends the set
    /// lane by lane to `sig`), so that the compiler evaluates them side by side in vector
    /// registers (for a fixed-size vector the length is a constant after inlining).
    #[inline(always)]
    fn sig_into(self, x: &[f64], out: &mut [f64]) {
        let odd = |p: f64, x: f64| if x == 0.0 { 0.0 } else { p.copysign(x) };
        let out = &mut out[..x.len()];
        match self {
            Self::ThreeQuarters => {
                // Stage by stage over all lanes, so that each stage is one vector operation
                // (the square roots are the bottleneck: scalar, they issue one at a time).
                for (o, v) in out.iter_mut().zip(x) {
                    *o = v.abs().sqrt();
                }
                for (o, &v) in out.iter_mut().zip(x) {
                    let r = *o;
                    *o = odd(r * r.sqrt(), v);
                }
            }
            Self::ThreeFifths if x.iter().fold(true, |ok, v| ok & pow_3_5_fast(v.abs())) => {
                for (o, &v) in out.iter_mut().zip(x) {
                    *o = odd(pow_3_5_normal(v.abs()), v);
                }
            }
            _ => {
                for (o, &v) in out.iter_mut().zip(x) {
                    *o = self.sig(v);
                }
            }
        }
    }
}

/// Scalar `sig(x)^a` (see [`Power`]).
#[cfg(test)]
fn sig_scalar(x: f64, a: f64) -> f64 {
    Power::of(a).sig(x)
}

/// `x^{3/5}` for finite `x > 0`, within a few ulp of the exact power (note: `x.powf(0.6)`
/// raises to the double nearest 0.6, which is `3/5 − 2.2e-17`; the two differ by up to
/// `2.2e-17 |ln x|` relative).
///
/// With `x = 2^e f`, `f ∈ [1, 2)` and `e = 5k + r`: `x^{3/5} = 2^{3k} · 2^{3r/5} · f · g²`
/// with `g = f^{−1/5}`. `g` starts from a degree-4 relative-least-squares polynomial (error
/// < 2.1e-5) and takes two Newton steps on `g⁻⁵ = f`, `g ← g + g (1 − f g⁵)/5`, which need
/// no division (quadratic: error < 1e-17 before rounding); `2^{3r/5}` is a correctly rounded
/// table and `2^{3k}` is exact. Other inputs (0, subnormals, ∞, NaN) go to `powf`.
#[inline]
fn pow_3_5(x: f64) -> f64 {
    if !pow_3_5_fast(x) {
        return x.powf(0.6);
    }
    pow_3_5_normal(x)
}

/// Whether `x` is a positive normal number (the domain of [`pow_3_5_normal`]).
#[inline(always)]
fn pow_3_5_fast(x: f64) -> bool {
    let biased = (x.to_bits() >> 52) & 0x7ff;
    biased != 0 && biased != 0x7ff
}

/// [`pow_3_5`] for a positive normal `x`.
#[inline(always)]
fn pow_3_5_normal(x: f64) -> f64 {
    /// `2^{3r/5}`, r = 0..5, correctly rounded.
    const TWO_POW: [f64; 5] = [
        1.0,
        1.515_716_566_510_398,
        2.297_396_709_994_07,
        3.482_202_253_184_496_5,
        5.278_031_643_091_577,
    ];
    let bits = x.to_bits();
    let biased = (bits >> 52) & 0x7ff;
    let f = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    // e = biased − 1023 = 5k + r: with u = e + 1025 = biased + 2 > 0 (1025 = 5 · 205), an
    // unsigned division by the constant 5 (a multiplication) gives k + 205 and r.
    let u = biased + 2;
    let (k205, r) = (u / 5, (u % 5) as usize);
    // Every expression below is grouped for a short chain of dependent operations (this
    // power sits on the law's critical path): the polynomial by Estrin's scheme, `f g` beside
    // `g²` in the Newton steps, the scale beside `g²` at the end.
    let f2 = f * f;
    let mut g = (1.379_061_812_530_283 - 0.643_397_418_533_276_1 * f)
        + f2 * ((0.362_880_480_280_046_77 - 0.112_977_739_037_264_03 * f)
            + f2 * 0.014_412_302_621_873_546);
    for _ in 0..2 {
        // In correction form, which rounds better than `g (1.2 − 0.2 f g⁵)` (exact at f = 1).
        let (g2, fg) = (g * g, f * g);
        g += (0.2 * g) * (1.0 - fg * (g2 * g2));
    }
    // 2^{3k}, 3k + 1023 = 3 (k + 205) + 408: |3k| ≤ 3·205, a normal power of two.
    let scale = f64::from_bits((3 * k205 + 408) << 52);
    (f * TWO_POW[r] * scale) * (g * g)
}

/// What the TSM law fixes at the start of a run: `ė(0)`, so that `s(0) = 0` (12).
#[derive(Debug, Clone, PartialEq)]
pub struct TsmStart<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    /// `ė(0)`.
    pub e_dot0: OVector<f64, N>,
}

/// The TSM controller (9), (12), (14), (15)/(20) with validated gains, for any number of
/// task coordinates. Immutable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tsm {
    gains: Gains,
    c: f64,
    alpha2: f64,
    /// `α1`, `α2` classified for `sig`.
    power1: Power,
    power2: Power,
}

impl crate::RegisteredLaw for Tsm {
    const KIND: &'static str = "tsm";
    type Settings = Gains;

    fn validate(settings: &Gains) -> Result<(), Error> {
        settings.validate()
    }

    fn with(settings: Gains) -> Result<Self, Error> {
        Self::new(settings)
    }
}

impl Tsm {
    /// Validates `gains` and derives `c` and `α2`.
    ///
    /// # Errors
    /// [`Error::InvalidGain`] as [`Gains::validate`].
    pub fn new(gains: Gains) -> Result<Self, Error> {
        gains.validate()?;
        Ok(Self {
            c: gains.c(),
            alpha2: gains.alpha2(),
            power1: Power::of(gains.alpha1),
            power2: Power::of(gains.alpha2()),
            gains,
        })
    }

    /// The gains.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The derived gain `c` of Theorem 1.
    pub fn c(&self) -> f64 {
        self.c
    }

    /// The derived exponent `α2`.
    pub fn alpha2(&self) -> f64 {
        self.alpha2
    }

    /// `ż = ω0 sig(e)^α1 + ω1 sig(ė)^α2`, the integrand of (12).
    // Inlined into the caller's pass where that measured faster: by 5–8 % for the x86-64
    // baseline and with AVX2; with AVX-512 it measured 7 % slower (docs/results.md).
    #[cfg_attr(not(target_feature = "avx512f"), inline(always))]
    pub fn z_rate<N: Dim>(&self, e: &OVector<f64, N>, e_dot: &OVector<f64, N>) -> OVector<f64, N>
    where
        DefaultAllocator: Allocator<N>,
    {
        let (w0, w1) = (self.gains.omega0, self.gains.omega1);
        let (mut a, mut b) = (e.clone(), e_dot.clone());
        self.power1.sig_into(e.as_slice(), a.as_mut_slice());
        self.power2.sig_into(e_dot.as_slice(), b.as_mut_slice());
        a.zip_map(&b, |a, b| a * w0 + b * w1)
    }

    /// The slopes of the integrand: `(∂ż_i/∂e_i, ∂ż_i/∂ė_i) = (ω0 α1 |e_i|^{α1−1},
    /// ω1 α2 |ė_i|^{α2−1})` (`ż` is element-wise, so these are the diagonals of `∂ż/∂e` and
    /// `∂ż/∂ė`). They grow without bound at the cusps `e_i, ė_i → 0`; `|e_i|` and `|ė_i|` are
    /// floored at `floor` to keep them finite. An implicit integrator needs them exactly:
    /// a finite difference over a perturbation wider than `|e_i|` sees only the secant.
    pub fn z_rate_slopes<N: Dim>(
        &self,
        e: &OVector<f64, N>,
        e_dot: &OVector<f64, N>,
        floor: f64,
    ) -> (OVector<f64, N>, OVector<f64, N>)
    where
        DefaultAllocator: Allocator<N>,
    {
        let g = &self.gains;
        // m^{α−1} = sig(m)^α / m on the fast paths of `sig`.
        let slope = |x: &OVector<f64, N>, a: f64, w: f64| {
            let m = x.map(|v| v.abs().max(floor));
            sig(&m, a).component_div(&m) * (w * a)
        };
        (
            slope(e, g.alpha1, g.omega0),
            slope(e_dot, self.alpha2, g.omega1),
        )
    }

    /// Sliding vector (12) `s = ė − ė(0) + z`.
    pub fn sliding<N: Dim>(
        &self,
        start: &TsmStart<N>,
        z: &OVector<f64, N>,
        e_dot: &OVector<f64, N>,
    ) -> OVector<f64, N>
    where
        DefaultAllocator: Allocator<N>,
    {
        e_dot - &start.e_dot0 + z
    }

    /// Bound (14) `W = w1 ‖v‖² + w2 α + ‖ż − p̈_d‖`.
    pub fn bound<N: Dim>(
        &self,
        v_norm_sq: f64,
        alpha: f64,
        z_dot: &OVector<f64, N>,
        pdd_d: &OVector<f64, N>,
    ) -> f64
    where
        DefaultAllocator: Allocator<N>,
    {
        self.gains.w1 * v_norm_sq + self.gains.w2 * alpha + (z_dot - pdd_d).norm()
    }

    /// The norm that `s` is divided by: `‖s‖` under (15) (`None` at `s = 0`, where `u = 0`),
    /// `max(‖s‖, ε)` under (20).
    fn denominator<N: Dim>(&self, s: &OVector<f64, N>) -> Option<f64>
    where
        DefaultAllocator: Allocator<N>,
    {
        let s_norm = s.norm();
        match self.gains.law {
            Law::Sign if s_norm == 0.0 => None,
            Law::Sign => Some(s_norm),
            Law::BoundaryLayer => Some(s_norm.max(self.gains.eps)),
        }
    }

    /// Task-space control `u(s, W)`, law (15) or (20) as the gains select.
    pub fn task_control<N: Dim>(&self, s: &OVector<f64, N>, w_bound: f64) -> OVector<f64, N>
    where
        DefaultAllocator: Allocator<N>,
    {
        s * self.task_gain(s, w_bound)
    }

    /// The scalar `κ` of [`Tsm::task_control`]: both laws are `u = κ s`, with
    /// `κ = −(c/a)(W + c0)/‖s‖` under (15) (0 at `s = 0`) and `−(c/a)(W + c0)/max(‖s‖, ε)`
    /// under (20). The division needs `s` only, so it does not wait for `W`.
    pub fn task_gain<N: Dim>(&self, s: &OVector<f64, N>, w_bound: f64) -> f64
    where
        DefaultAllocator: Allocator<N>,
    {
        let g = &self.gains;
        match self.denominator(s) {
            Some(denom) => (-(self.c / g.a) / denom) * (w_bound + g.c0),
            None => 0.0,
        }
    }

    /// `∂u/∂W` of [`Tsm::task_control`] (which is affine in `W`): `−(c/a) s / max(‖s‖, ε)`
    /// under (20), `−(c/a) s/‖s‖` (0 at `s = 0`) under (15).
    pub fn task_control_rate<N: Dim>(&self, s: &OVector<f64, N>) -> OVector<f64, N>
    where
        DefaultAllocator: Allocator<N>,
    {
        match self.denominator(s) {
            Some(denom) => s * (-(self.c / self.gains.a) / denom),
            None => s.map(|_| 0.0),
        }
    }

    /// [`Tsm::task_control_rate`] into `out`.
    pub fn task_control_rate_into<N: Dim>(&self, s: &OVector<f64, N>, out: &mut OVector<f64, N>)
    where
        DefaultAllocator: Allocator<N>,
    {
        match self.denominator(s) {
            Some(denom) => {
                let k = -(self.c / self.gains.a) / denom;
                out.zip_apply(s, |o, s| *o = s * k);
            }
            None => out.fill(0.0),
        }
    }

    /// [`Tsm::z_rate`] into `out`, with `scratch` (of the same length) for `sig(ė)^α2`.
    #[cfg_attr(not(target_feature = "avx512f"), inline(always))]
    pub fn z_rate_into<N: Dim>(
        &self,
        e: &OVector<f64, N>,
        e_dot: &OVector<f64, N>,
        out: &mut OVector<f64, N>,
        scratch: &mut OVector<f64, N>,
    ) where
        DefaultAllocator: Allocator<N>,
    {
        let (w0, w1) = (self.gains.omega0, self.gains.omega1);
        self.power1.sig_into(e.as_slice(), out.as_mut_slice());
        self.power2
            .sig_into(e_dot.as_slice(), scratch.as_mut_slice());
        out.zip_apply(scratch, |a, b| *a = *a * w0 + b * w1);
    }

    /// [`Tsm::z_rate_slopes`] into `out_e`, `out_e_dot` (lane by lane: `Power::sig` equals
    /// its vector form bit for bit).
    pub fn z_rate_slopes_into<N: Dim>(
        &self,
        e: &OVector<f64, N>,
        e_dot: &OVector<f64, N>,
        floor: f64,
        out_e: &mut OVector<f64, N>,
        out_e_dot: &mut OVector<f64, N>,
    ) where
        DefaultAllocator: Allocator<N>,
    {
        let g = &self.gains;
        let slope = |x: &OVector<f64, N>, a: f64, w: f64, out: &mut OVector<f64, N>| {
            let p = Power::of(a);
            out.zip_apply(x, |o, v| {
                let m = v.abs().max(floor);
                *o = (p.sig(m) / m) * (w * a);
            });
        };
        slope(e, g.alpha1, g.omega0, out_e);
        slope(e_dot, self.alpha2, g.omega1, out_e_dot);
    }

    /// [`Tsm::sliding`] into `out`.
    #[inline(always)]
    pub fn sliding_into<N: Dim>(
        &self,
        start: &TsmStart<N>,
        z: &OVector<f64, N>,
        e_dot: &OVector<f64, N>,
        out: &mut OVector<f64, N>,
    ) where
        DefaultAllocator: Allocator<N>,
    {
        for i in 0..out.len() {
            out[i] = e_dot[i] - start.e_dot0[i] + z[i];
        }
    }

    /// [`Tsm::bound`] with `scratch` (of the same length) for `ż − p̈_d`.
    #[inline(always)]
    pub fn bound_into<N: Dim>(
        &self,
        v_norm_sq: f64,
        alpha: f64,
        z_dot: &OVector<f64, N>,
        pdd_d: &OVector<f64, N>,
        scratch: &mut OVector<f64, N>,
    ) -> f64
    where
        DefaultAllocator: Allocator<N>,
    {
        scratch.zip_zip_apply(z_dot, pdd_d, |r, a, b| *r = a - b);
        self.gains.w1 * v_norm_sq + self.gains.w2 * alpha + scratch.norm()
    }
}

impl<N: Dim> Controller<N> for Tsm
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    type Start = TsmStart<N>;

    fn name(&self) -> &'static str {
        "tsm"
    }

    fn start(&self, input: &ControlInput<'_, N>) -> TsmStart<N> {
        TsmStart {
            e_dot0: input.e_dot.clone(),
        }
    }

    /// `s` (12), `W` (14), `u = κ s` (15)/(20), `y = Ĵᵀ s` with `scale = κ` (the allocation
    /// (9) is linear, so the plant can allocate `s` while the long chain of the powers and
    /// `W` that `κ` waits for is still running), and `ż`.
    // Inlined into the caller's pass where that measured faster: by 5–8 % for the x86-64
    // baseline and with AVX2; with AVX-512 it measured 7 % slower (docs/results.md).
    #[cfg_attr(not(target_feature = "avx512f"), inline(always))]
    fn control(
        &self,
        start: &TsmStart<N>,
        z: &OVector<f64, N>,
        input: &ControlInput<'_, N>,
    ) -> Result<Command<N>, Error> {
        let mut out = Command::zeros_generic(z.shape_generic().0);
        self.control_into(start, z, input, &mut out)?;
        Ok(out)
    }

    /// [`Controller::control`] in `out`'s buffers: `u` holds `sig(ė)^α2` and `y` holds
    /// `ż − p̈_d` on the way (the same operations in the same order as the owned form).
    #[cfg_attr(not(target_feature = "avx512f"), inline(always))]
    fn control_into(
        &self,
        start: &TsmStart<N>,
        z: &OVector<f64, N>,
        input: &ControlInput<'_, N>,
        out: &mut Command<N>,
    ) -> Result<(), Error> {
        let alpha = input.disturbance_gain * self.gains.f_bound;
        if let Some(z_dot_fixed) = input.bound_rate {
            // (12), (14), (20) with the ż inside W held (finite differences of the smooth
            // part of the loop): u allocated as it is, not by the scaled s.
            self.z_rate_into(input.e, input.e_dot, &mut out.z_dot, &mut out.u);
            self.sliding_into(start, z, input.e_dot, &mut out.s);
            let w_bound =
                self.bound_into(input.v_norm_sq, alpha, z_dot_fixed, input.pdd_d, &mut out.y);
            let gain = self.task_gain(&out.s, w_bound);
            out.u.zip_apply(&out.s, |u, s| *u = s * gain);
            input.j_hat.tr_mul_to(&out.u, &mut out.y);
            out.scale = 1.0;
            out.w_bound = w_bound;
            return Ok(());
        }
        // `&`, not `&&`: no early exit, so the test is a branch-free reduction.
        let finite = input
            .e
            .iter()
            .chain(input.e_dot.iter())
            .fold(input.v_norm_sq.is_finite() & alpha.is_finite(), |ok, x| {
                ok & x.is_finite()
            });
        if !finite {
            return Err(Error::NonFinite {
                what: "task error, its rate or the bound's ingredients",
            });
        }
        self.z_rate_into(input.e, input.e_dot, &mut out.z_dot, &mut out.u);
        self.sliding_into(start, z, input.e_dot, &mut out.s);
        let w_bound = self.bound_into(input.v_norm_sq, alpha, &out.z_dot, input.pdd_d, &mut out.y);
        let gain = self.task_gain(&out.s, w_bound);
        input.j_hat.tr_mul_to(&out.s, &mut out.y);
        out.scale = gain;
        out.u.zip_apply(&out.s, |u, s| *u = s * gain);
        out.w_bound = w_bound;
        Ok(())
    }

    fn reads_model(&self) -> bool {
        false
    }

    /// The cusps of `sig(·)^α` in `ż` ([`Tsm::z_rate_slopes`], floored at `1e-15`) and the
    /// bound's dependence on `ż`: `W ∋ ‖ż − p̈_d‖`, `∂W/∂ż = (ż − p̈_d)/‖ż − p̈_d‖`,
    /// `∂y/∂W = Ĵᵀ ∂u/∂W` ([`Tsm::task_control_rate`]).
    fn cusp(
        &self,
        input: &ControlInput<'_, N>,
        s: &OVector<f64, N>,
        z_dot: &OVector<f64, N>,
    ) -> Option<Cusp<N>> {
        let mut out = Cusp::zeros_generic(s.shape_generic().0);
        self.cusp_into(input, s, z_dot, &mut out);
        Some(out)
    }

    /// [`Controller::cusp`] in `out`'s buffers (`z_e` holds `∂u/∂W` on the way).
    fn cusp_into(
        &self,
        input: &ControlInput<'_, N>,
        s: &OVector<f64, N>,
        z_dot: &OVector<f64, N>,
        out: &mut Cusp<N>,
    ) -> bool {
        out.dphi_dz
            .zip_zip_apply(z_dot, input.pdd_d, |r, a, b| *r = a - b);
        let r_norm = out.dphi_dz.norm();
        out.through_rate = r_norm != 0.0;
        if out.through_rate {
            self.task_control_rate_into(s, &mut out.z_e);
            input.j_hat.tr_mul_to(&out.z_e, &mut out.dy_dphi);
            out.dphi_dz.apply(|r| *r /= r_norm);
        }
        self.z_rate_slopes_into(input.e, input.e_dot, 1e-15, &mut out.z_e, &mut out.z_e_dot);
        true
    }

    fn boundary_layer(&self) -> Option<f64> {
        Some(self.gains.eps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::SVector;

    type V3 = SVector<f64, 3>;

    /// [`Power::sig_into`] on an array.
    fn sig_lanes<const K: usize>(p: Power, x: &[f64; K]) -> [f64; K] {
        let mut out = [0.0; K];
        p.sig_into(x, &mut out);
        out
    }

    #[test]
    fn paper_gains_derive_c_and_alpha2() {
        let g = Gains::paper();
        assert_relative_eq!(g.c(), 24.0, epsilon = 1e-12);
        assert_relative_eq!(g.alpha2(), 0.75, epsilon = 1e-15);
        // The law keeps its gains and derives the same numbers (other gains than the
        // default ones, so that a default in their place shows): α1 = 1/3 gives
        // α2 = (2/3)/(4/3) = 1/2; c = 2 / (1 − 0.05/0.1) = 4.
        let g = Gains {
            alpha1: 1.0 / 3.0,
            c_prime: 2.0,
            b1: 0.02,
            b2: 0.03,
            ..Gains::paper()
        };
        let law: Tsm = Tsm::new(g).unwrap();
        assert_eq!(law.gains(), &g);
        assert_relative_eq!(law.alpha2(), 0.5, epsilon = 1e-15);
        assert_relative_eq!(law.c(), 4.0, epsilon = 1e-12);
    }

    #[test]
    fn sig_is_sign_preserving() {
        let x = V3::new(-8.0, 0.0, 4.0);
        let y = sig(&x, 2.0 / 3.0);
        assert_relative_eq!(y[0], -4.0, epsilon = 1e-12);
        assert_eq!(y[1], 0.0);
        assert_relative_eq!(y[2], 4.0f64.powf(2.0 / 3.0), epsilon = 1e-12);
    }

    #[test]
    fn sig_lanes_are_sig_bit_for_bit() {
        for a in [0.6, 2.0 * 0.6 / 1.6, 0.7] {
            let p = Power::of(a);
            let mut x = 1e-12;
            while x < 1e3 {
                let lanes = [x, -x, 3.7 * x, -0.3 * x, x * x, -1.0 / x];
                let got = sig_lanes(p, &lanes);
                for i in 0..6 {
                    assert_eq!(
                        got[i].to_bits(),
                        p.sig(lanes[i]).to_bits(),
                        "{a} {:e}",
                        lanes[i]
                    );
                }
                x *= 1.37;
            }
            // A lane off the fast path (zero, subnormal, infinite, NaN) among normal ones.
            for odd in [0.0, -0.0, 5e-324, f64::INFINITY, f64::NAN] {
                let lanes = [0.25, odd, -2.0];
                let got = sig_lanes(p, &lanes);
                for i in 0..3 {
                    let want = p.sig(lanes[i]);
                    assert!(
                        got[i].to_bits() == want.to_bits() || (got[i].is_nan() && want.is_nan())
                    );
                }
            }
        }
    }

    #[test]
    fn pow_3_5_matches_powf_to_a_few_ulp() {
        // `powf(v, 0.6)` raises to fl(0.6) = 3/5 − 2.2e-17, `pow_3_5` to 3/5 exactly: they
        // differ by the factor v^(2.2e-17) = 1 + 2.2e-17 ln v on top of the rounding.
        let tol = |v: f64| 4.0 * f64::EPSILON + 2.3e-17 * v.ln().abs();
        // Deterministic sweep over 60 decades (every exponent residue mod 5), plus edges.
        let mut x = 1e-30_f64;
        while x < 1e30 {
            for t in [1.0, 1.1, 1.37, 1.5, 1.73, 1.999_999] {
                let v = x * t;
                let want = v.powf(0.6);
                assert!(((pow_3_5(v) - want) / want).abs() < tol(v), "{v:e}");
            }
            x *= 1.9;
        }
        for v in [1.0, 2.0, 32.0, 1.0 / 32.0, f64::MAX, f64::MIN_POSITIVE] {
            let want = v.powf(0.6);
            assert!(((pow_3_5(v) - want) / want).abs() < tol(v), "{v:e}");
        }
        // Exactly 3/5 where the answer is representable: 32^{3/5} = 8, 2^{-10·3/5} = 1/64.
        assert_eq!(pow_3_5(32.0), 8.0);
        assert_eq!(pow_3_5(2f64.powi(-10)), 1.0 / 64.0);
        // Subnormals, infinity and NaN take the powf path.
        assert_eq!(pow_3_5(5e-324), 5e-324f64.powf(0.6));
        assert_eq!(pow_3_5(f64::INFINITY), f64::INFINITY);
        assert!(pow_3_5(f64::NAN).is_nan());
        assert_eq!(sig_scalar(-32.0, 0.6), -8.0);
        // α2 = 2α1/(1 + α1) rounds to 0.7499999999999999 and still takes the 3/4 path.
        let alpha2 = Gains::paper().alpha2();
        assert_ne!(alpha2, 0.75);
        assert_eq!(sig_scalar(16.0, alpha2), 8.0);
    }

    #[test]
    fn z_rate_slopes_match_central_differences_away_from_the_cusps() {
        let law: Tsm = Tsm::new(Gains::paper()).unwrap();
        let e = V3::new(0.3, -2e-3, 1.5);
        let ed = V3::new(-0.7, 4e-2, 2e-4);
        let (d1, d2) = law.z_rate_slopes(&e, &ed, 1e-15);
        for i in 0..3 {
            let fd = |x: &V3, i: usize, first: bool| {
                let h = 1e-6 * x[i].abs();
                let (mut p, mut m) = (*x, *x);
                p[i] += h;
                m[i] -= h;
                let (zp, zm) = if first {
                    (law.z_rate(&p, &ed), law.z_rate(&m, &ed))
                } else {
                    (law.z_rate(&e, &p), law.z_rate(&e, &m))
                };
                (zp[i] - zm[i]) / (2.0 * h)
            };
            assert_relative_eq!(d1[i], fd(&e, i, true), max_relative = 1e-7);
            assert_relative_eq!(d2[i], fd(&ed, i, false), max_relative = 1e-7);
        }
        // Floored at the cusp: finite.
        let (d1, d2) = law.z_rate_slopes(&V3::zeros(), &V3::zeros(), 1e-15);
        assert_relative_eq!(d1[0], 2.0 * 0.6 * 1e-15f64.powf(-0.4), max_relative = 1e-12);
        assert_relative_eq!(
            d2[0],
            6.0 * 0.75 * 1e-15f64.powf(-0.25),
            max_relative = 1e-12
        );
    }

    #[test]
    fn law_20_by_hand() {
        // c = 24, a = 0.1: gain (c/a)(W + c0) = 240 (W + 0.77).
        let law: Tsm = Tsm::new(Gains::paper()).unwrap();
        let w = 0.23; // W + c0 = 1
        // Outside the layer: ‖s‖ = 0.05 ≥ ε: u = −240 s/‖s‖.
        let s = V3::new(0.03, 0.0, 0.04);
        let u = law.task_control(&s, w);
        assert_relative_eq!(u, V3::new(-144.0, 0.0, -192.0), epsilon = 1e-9);
        // Inside: ‖s‖ = 0.005 < ε: u = −240 s/0.01.
        let s = V3::new(0.003, 0.0, 0.004);
        let u = law.task_control(&s, w);
        assert_relative_eq!(u, V3::new(-72.0, 0.0, -96.0), epsilon = 1e-9);
        // Law (15) at s = 0 is 0 and otherwise unit direction.
        let sign: Tsm = Tsm::new(Gains {
            law: Law::Sign,
            ..Gains::paper()
        })
        .unwrap();
        assert_eq!(sign.task_control(&V3::zeros(), w), V3::zeros());
        assert_relative_eq!(
            sign.task_control(&s, w),
            V3::new(-144.0, 0.0, -192.0),
            epsilon = 1e-9
        );
    }

    #[test]
    fn task_control_rate_is_the_slope_in_w() {
        for law in [Law::BoundaryLayer, Law::Sign] {
            let tsm: Tsm = Tsm::new(Gains {
                law,
                ..Gains::paper()
            })
            .unwrap();
            for s in [V3::new(0.003, 0.0, 0.004), V3::new(0.3, -0.1, 0.2)] {
                let slope = tsm.task_control(&s, 1.7) - tsm.task_control(&s, 0.7);
                assert_relative_eq!(tsm.task_control_rate(&s), slope, epsilon = 1e-9);
            }
        }
    }

    #[test]
    fn bound_and_z_rate_by_hand() {
        let law: Tsm = Tsm::new(Gains::paper()).unwrap();
        let e = V3::new(1.0, -1.0, 0.0);
        let ed = V3::new(16.0, 0.0, -1.0);
        // ż = 2 sig(e)^0.6 + 6 sig(ė)^0.75 = (2 + 6·8, −2, −6).
        let zd = law.z_rate(&e, &ed);
        assert_relative_eq!(zd, V3::new(50.0, -2.0, -6.0), epsilon = 1e-12);
        let pdd = V3::new(50.0, 1.0, 2.0);
        // W = 1·4 + 0.02·10 + ‖(0, −3, −8)‖.
        let w = law.bound(4.0, 10.0, &zd, &pdd);
        assert_relative_eq!(w, 4.2 + 73.0f64.sqrt(), epsilon = 1e-12);
        // s = ė − ė(0) + z.
        let start = TsmStart {
            e_dot0: V3::new(16.0, 1.0, 1.0),
        };
        assert_relative_eq!(
            law.sliding(&start, &V3::new(1.0, 2.0, 3.0), &ed),
            V3::new(1.0, 1.0, 1.0),
            epsilon = 1e-12
        );
    }

    type M3 = nalgebra::SMatrix<f64, 3, 3>;

    /// One instant's inputs: `ė(0)` is fixed by `e_dot0`, `Ĵ` is not symmetric (so that
    /// `Ĵᵀ` and `Ĵ` differ) and the rest of the model is unused by the TSM.
    fn input<'a>(
        (e, e_dot, pdd_d): (&'a V3, &'a V3, &'a V3),
        j_hat: &'a M3,
        (v_norm_sq, disturbance_gain): (f64, f64),
        bound_rate: Option<&'a V3>,
    ) -> ControlInput<'a, nalgebra::U3> {
        ControlInput {
            e,
            e_dot,
            pdd_d,
            bias: pdd_d,
            v_norm_sq,
            disturbance_gain,
            j_hat,
            mass: j_hat,
            nle: pdd_d,
            bound_rate,
        }
    }

    fn j_hat() -> M3 {
        M3::new(1.0, 2.0, 0.0, -1.0, 3.0, 0.5, 0.0, 0.25, 2.0)
    }

    /// [`Controller::control`] by hand: (12), (14) with `α = ‖J_dᵀ‖₂ F_bound` (2), (20),
    /// `y = Ĵᵀ s` scaled by `κ`, with `F_bound ≠ 1` so that `α`'s product shows.
    #[test]
    fn control_is_12_14_and_20_by_hand() {
        let law: Tsm = Tsm::new(Gains {
            f_bound: 2.0,
            ..Gains::paper()
        })
        .unwrap();
        let (e, ed, pdd) = (
            V3::new(1.0, -1.0, 0.0),
            V3::new(16.0, 0.0, -1.0),
            V3::new(50.0, 1.0, 2.0),
        );
        let j = j_hat();
        // ‖v‖² = 4, ‖J_dᵀ‖₂ = 5: α = 5 · 2 = 10.
        let at = input((&e, &ed, &pdd), &j, (4.0, 5.0), None);
        let start = TsmStart {
            e_dot0: V3::new(16.0, 1.0, 1.0),
        };
        let cmd = law.control(&start, &V3::new(1.0, 2.0, 3.0), &at).unwrap();
        // ż = (50, −2, −6) (`bound_and_z_rate_by_hand`), s = (1, 1, 1),
        // W = 1·4 + 0.02·10 + ‖(0, −3, −8)‖, u = −(24/0.1)(W + 0.77) s/√3 (‖s‖ > ε).
        let w = 4.2 + 73.0f64.sqrt();
        let u = V3::repeat(-240.0 * (w + 0.77) / 3.0f64.sqrt());
        assert_relative_eq!(cmd.z_dot, V3::new(50.0, -2.0, -6.0), epsilon = 1e-12);
        assert_relative_eq!(cmd.s, V3::repeat(1.0), epsilon = 1e-12);
        assert_relative_eq!(cmd.w_bound, w, epsilon = 1e-12);
        assert_relative_eq!(cmd.u, u, max_relative = 1e-12);
        assert_relative_eq!(cmd.y * cmd.scale, j.transpose() * u, max_relative = 1e-12);
        // With ż held (`bound_rate`), u is allocated as it is.
        let held = V3::new(50.0, -2.0, -6.0);
        let at = input((&e, &ed, &pdd), &j, (4.0, 5.0), Some(&held));
        let fd = law.control(&start, &V3::new(1.0, 2.0, 3.0), &at).unwrap();
        assert_eq!(fd.scale, 1.0);
        assert_relative_eq!(fd.w_bound, w, epsilon = 1e-12);
        assert_relative_eq!(fd.y, j.transpose() * u, max_relative = 1e-12);
    }

    /// A non-finite task error, rate, `‖v‖²` or `α` is refused, alone or with another.
    #[test]
    fn control_refuses_non_finite_inputs() {
        let law: Tsm = Tsm::new(Gains::paper()).unwrap();
        let (pdd, j) = (V3::new(0.1, 0.2, 0.3), j_hat());
        let start = TsmStart {
            e_dot0: V3::zeros(),
        };
        let run = |e: V3, ed: V3, v_norm_sq: f64, gain: f64| {
            let at = input((&e, &ed, &pdd), &j, (v_norm_sq, gain), None);
            law.control(&start, &V3::zeros(), &at)
        };
        let (e, ed) = (V3::new(0.01, -0.02, 0.03), V3::new(0.1, 0.0, -0.1));
        assert!(run(e, ed, 0.5, 2.0).is_ok());
        let refused = |r: Result<Command<nalgebra::U3>, Error>| {
            assert!(matches!(r, Err(Error::NonFinite { .. })), "{r:?}")
        };
        for k in 0..3 {
            let mut bad = e;
            bad[k] = f64::NAN;
            refused(run(bad, ed, 0.5, 2.0));
            let mut bad = ed;
            bad[k] = f64::INFINITY;
            refused(run(e, bad, 0.5, 2.0));
        }
        refused(run(e, ed, f64::NAN, 2.0));
        refused(run(e, ed, 0.5, f64::INFINITY));
        refused(run(e, ed, f64::INFINITY, f64::NAN));
        // Two at once (an exclusive-or of the flags would pass an even number of them).
        let mut bad_e = e;
        bad_e[0] = f64::NAN;
        let mut bad_ed = ed;
        bad_ed[2] = f64::NEG_INFINITY;
        refused(run(bad_e, bad_ed, 0.5, 2.0));
    }

    /// [`Controller::cusp`]'s `through_rate` is the slope of `y` in the `ż` that the bound
    /// (14) holds (`bound_rate`): `∂y/∂ż = (∂y/∂W)(∂W/∂ż)ᵀ`, against central differences,
    /// with `p̈_d ≠ 0`.
    #[test]
    fn cusp_through_rate_is_the_slope_of_y_in_the_held_rate() {
        let (e, ed, pdd) = (
            V3::new(0.02, -0.01, 0.005),
            V3::new(0.3, 0.1, -0.2),
            V3::new(0.7, -0.4, 0.9),
        );
        let j = j_hat();
        let z = V3::new(0.01, 0.02, -0.03);
        for law in [Law::BoundaryLayer, Law::Sign] {
            let tsm: Tsm = Tsm::new(Gains {
                law,
                ..Gains::paper()
            })
            .unwrap();
            let start = TsmStart {
                e_dot0: V3::new(0.1, 0.2, 0.3),
            };
            let held = V3::new(1.1, 0.3, -0.5);
            let at = input((&e, &ed, &pdd), &j, (0.5, 2.0), Some(&held));
            let cmd = tsm.control(&start, &z, &at).unwrap();
            let cusp = Controller::<nalgebra::U3>::cusp(&tsm, &at, &cmd.s, &held).unwrap();
            assert!(cusp.through_rate, "ż ≠ p̈_d");
            let (dy_dw, dw_dz) = (cusp.dy_dphi, cusp.dphi_dz);
            let h = 1e-6;
            for k in 0..3 {
                let y_at = |d: f64| {
                    let mut r = held;
                    r[k] += d;
                    let at = input((&e, &ed, &pdd), &j, (0.5, 2.0), Some(&r));
                    tsm.control(&start, &z, &at).unwrap().y
                };
                let slope = (y_at(h) - y_at(-h)) / (2.0 * h);
                assert_relative_eq!(dy_dw * dw_dz[k], slope, max_relative = 1e-7);
            }
            // At ż = p̈_d the norm has no derivative: no through-rate.
            let at = input((&e, &ed, &pdd), &j, (0.5, 2.0), None);
            let none = Controller::<nalgebra::U3>::cusp(&tsm, &at, &cmd.s, &pdd).unwrap();
            assert!(!none.through_rate);
        }
    }

    #[test]
    fn gains_are_validated_by_name() {
        let bad = |g: Gains, name: &str| {
            let err = g.validate().unwrap_err().to_string();
            assert!(err.contains(name), "{err}");
        };
        let p = Gains::paper();
        bad(Gains { omega0: 0.0, ..p }, "omega0");
        bad(Gains { c_prime: 1.0, ..p }, "c_prime");
        bad(Gains { b2: 0.08, ..p }, "b1 + b2");
        bad(Gains { eps: -1.0, ..p }, "eps");
        bad(Gains { alpha1: 1.0, ..p }, "alpha1");
        bad(Gains { c0: f64::NAN, ..p }, "c0");
        // Each bound at its edge: the strict ones refuse it, the `>= 0` ones accept 0.
        let named = |g: Gains| match g.validate() {
            Err(Error::InvalidGain(e)) => e.key,
            other => panic!("{other:?}"),
        };
        assert_eq!(named(Gains { a: 0.0, ..p }), "a");
        assert_eq!(named(Gains { w1: -1e-12, ..p }), "w1");
        assert_eq!(named(Gains { w2: -1e-12, ..p }), "w2");
        assert_eq!(
            named(Gains {
                f_bound: -1e-12,
                ..p
            }),
            "f_bound"
        );
        let zeros = Gains {
            w1: 0.0,
            w2: 0.0,
            f_bound: 0.0,
            ..p
        };
        assert_eq!(zeros.validate(), Ok(()));
        bad(Gains { omega1: 0.0, ..p }, "omega1");
        bad(Gains { alpha1: 0.0, ..p }, "alpha1");
        bad(Gains { eps: 0.0, ..p }, "eps");
        bad(Gains { c0: 0.0, ..p }, "c0");
        bad(Gains { b1: -1e-12, ..p }, "b1");
        bad(Gains { b2: -1e-12, ..p }, "b2");
        bad(
            Gains {
                b1: 0.05,
                b2: 0.05,
                ..p
            },
            "b1 + b2",
        );
        assert_eq!(
            Gains {
                b1: 0.0,
                b2: 0.0,
                ..p
            }
            .validate(),
            Ok(())
        );
        assert_eq!(
            Gains {
                b1: 0.05,
                b2: 0.0499,
                ..p
            }
            .validate(),
            Ok(())
        );
    }
}
