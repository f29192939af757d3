//! Physical parameters of the space manipulator (paper, Section 4).

use crate::{Error, ThrusterMode};
use spacemanip_settings::InvalidConfig;

/// Kinematic and dynamic parameters of the planar free-flying manipulator of the paper's
/// Section 4 (Fig. 1): a spacecraft (body 0) carrying a three-link revolute arm.
///
/// All values are SI: lengths in `[m]`, masses in `[kg]`, inertias in `[kg·m²]`.
/// [`Params::default`] holds the paper's values; `lc` (link centre of mass) is not given by
/// the paper and defaults to mid-link, `lc_i = l_i / 2` (docs/interpretation.md).
///
/// With the `serde` feature this is the `[plant]` section of a scenario file, every key
/// optional (its default here).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct Params {
    /// Arm mounting point `(p1, p2)` in the spacecraft frame `[m]`. By default `(0.377, −0.001)`.
    pub mount: [f64; 2],
    /// Link lengths `l_i` `[m]`. By default `(0.449, 0.449, 0.3103)`.
    pub l: [f64; 3],
    /// Distance from joint `i` to the centre of mass of link `i`, along the link `[m]`.
    /// By default `l_i / 2`.
    pub lc: [f64; 3],
    /// Spacecraft mass `m0` `[kg]`. By default 58.7.
    pub m0: f64,
    /// Spacecraft inertia `I0` about its centre of mass `[kg·m²]`. By default 2.42.
    pub i0: f64,
    /// Link masses `m_i` `[kg]`. By default `(2.82, 2.82, 4.64)`.
    pub m: [f64; 3],
    /// Link inertias `I_i` about each link's own centre of mass `[kg·m²]`.
    /// By default `(0.06, 0.06, 0.05)`.
    pub i: [f64; 3],
    /// Thruster moment arm `ω` in `B_spacecraft`, eq. (25) `[m]`. By default `w = 0.2`
    /// (docs/interpretation.md; `0.2/√2` if the thrusters push along the edges of a square
    /// body).
    pub thruster_arm: f64,
    /// How the commanded thruster forces `v1..v8` are applied. By default
    /// [`ThrusterMode::ClipAndDouble`] (Section 4).
    pub thrusters: ThrusterMode,
}

impl Default for Params {
    fn default() -> Self {
        let l = [0.449, 0.449, 0.3103];
        Self {
            mount: [0.377, -0.001],
            l,
            lc: [l[0] / 2.0, l[1] / 2.0, l[2] / 2.0],
            m0: 58.7,
            i0: 2.42,
            m: [2.82, 2.82, 4.64],
            i: [0.06, 0.06, 0.05],
            thruster_arm: 0.2,
            thrusters: ThrusterMode::ClipAndDouble,
        }
    }
}

impl Params {
    /// Checks every field: all finite; masses, inertias, lengths and the thruster arm
    /// strictly positive; `0 ≤ lc_i ≤ l_i`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending field and its value.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |name: String, value: f64, expected: &'static str| {
            Err(Error::InvalidParameter(InvalidConfig::number(
                &name, value, expected,
            )))
        };
        for (k, &v) in self.mount.iter().enumerate() {
            if !v.is_finite() {
                return bad(format!("mount[{k}]"), v, "a finite coordinate [m]");
            }
        }
        let positive: [(&str, f64); 2] = [("m0", self.m0), ("i0", self.i0)];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(name.to_string(), v, "a finite value > 0");
            }
        }
        for (name, arr) in [("l", &self.l), ("m", &self.m), ("i", &self.i)] {
            for (k, &v) in arr.iter().enumerate() {
                if !(v.is_finite() && v > 0.0) {
                    return bad(format!("{name}[{k}]"), v, "a finite value > 0");
                }
            }
        }
        for k in 0..3 {
            let v = self.lc[k];
            if !(v.is_finite() && (0.0..=self.l[k]).contains(&v)) {
                return bad(format!("lc[{k}]"), v, "0 <= lc_i <= l_i");
            }
        }
        if !(self.thruster_arm.is_finite() && self.thruster_arm > 0.0) {
            return bad(
                "thruster_arm".to_string(),
                self.thruster_arm,
                "a finite value > 0 [m]",
            );
        }
        Ok(())
    }

    /// Total mass of the system `[kg]`.
    pub fn total_mass(&self) -> f64 {
        self.m0 + self.m.iter().sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_papers() {
        let p = Params::default();
        p.validate().unwrap();
        assert_eq!(p.lc, [0.2245, 0.2245, 0.15515]);
        assert!((p.total_mass() - 68.98).abs() < 1e-12);
    }

    /// Each range at its edge: the strict ones refuse 0, `lc` accepts both ends of `[0, l]`.
    #[test]
    fn ranges_are_checked_at_their_edges() {
        let name = |p: Params| match p.validate() {
            Err(Error::InvalidParameter(e)) => e.key,
            other => panic!("{other:?}"),
        };
        let d = Params::default();
        assert_eq!(name(Params { m0: 0.0, ..d }), "m0");
        assert_eq!(name(Params { i0: 0.0, ..d }), "i0");
        assert_eq!(
            name(Params {
                thruster_arm: 0.0,
                ..d
            }),
            "thruster_arm"
        );
        assert_eq!(
            name(Params {
                thruster_arm: f64::INFINITY,
                ..d
            }),
            "thruster_arm"
        );
        for (field, k) in [("l", 0), ("m", 1), ("i", 2)] {
            let mut p = d;
            match field {
                "l" => p.l[k] = 0.0,
                "m" => p.m[k] = 0.0,
                _ => p.i[k] = 0.0,
            }
            assert_eq!(name(p), format!("{field}[{k}]"));
        }
        let mut p = d;
        p.mount[1] = f64::NAN;
        assert_eq!(name(p), "mount[1]");
        let mut p = d;
        p.lc = [0.0, d.l[1], 0.5 * d.l[2]];
        assert_eq!(p.validate(), Ok(()));
        p.lc[0] = -1e-12;
        assert_eq!(name(p), "lc[0]");
    }

    #[test]
    fn errors_name_field_and_value() {
        let mut p = Params::default();
        p.m[1] = -2.0;
        let err = p.validate().unwrap_err().to_string();
        assert!(err.contains("m[1]") && err.contains("-2"), "{err}");
        let mut p = Params::default();
        p.lc[2] = 0.5;
        let err = p.validate().unwrap_err().to_string();
        assert!(err.contains("lc[2]") && err.contains("0.5"), "{err}");
        let p = Params {
            i0: f64::NAN,
            ..Params::default()
        };
        assert!(p.validate().unwrap_err().to_string().contains("i0"));
    }
}
