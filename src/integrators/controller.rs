//! The one step-size controller of the Runge-Kutta steppers: Hairer's, with
//! the parameters of his codes. Each method names its [`Control`]; the
//! two laws are Hairer's own formulas, kept as he wrote them (the PI law
//! divides by an inverted factor, the elementary one multiplies), so that a
//! method's steps round as they did in its own code.
//!
//! On the step-size ladder of a linear system ([`super::Ladder`]) the
//! elementary law is also taken in whole rungs ([`rung_offset`]).

/// How `err^(-1/q)` is taken for the elementary law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Root {
    /// `err.powf(exponent)`.
    Powf(f64),
    /// `1 / sqrt(sqrt(sqrt(err)))`: `err^(-1/8)` by three correctly rounded
    /// roots, far cheaper than `powf`.
    InverseEighth,
}

impl Root {
    #[inline]
    fn of(self, err: f64) -> f64 {
        match self {
            Self::Powf(exponent) => err.powf(exponent),
            // 0 gives infinity, infinity gives 0, NaN stays NaN.
            Self::InverseEighth => 1.0 / err.sqrt().sqrt().sqrt(),
        }
    }
}

/// The control law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// Hairer's DOPRI5 PI controller: `h / (err^(1/5 - 0.75 beta) /
    /// err_old^beta / safety)`, the factor clamped in `[1/fac_max,
    /// 1/fac_min]`.
    Pi {
        /// The weight of the previous step's error.
        beta: f64,
    },
    /// Hairer's DOP853 law: `h safety err^(-1/q)`, the factor clamped in
    /// `[fac_min, fac_max]`.
    Elementary {
        /// `err^(-1/q)`.
        root: Root,
    },
}

/// A method's controller parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Control {
    /// The safety factor.
    pub safety: f64,
    /// The smallest step factor.
    pub fac_min: f64,
    /// The largest step factor.
    pub fac_max: f64,
    /// The law.
    pub law: Law,
}

/// Hairer's defaults for DOPRI5 (Dormand-Prince and Tsitouras 5(4)).
pub const DOPRI5: Control = Control {
    safety: 0.9,
    fac_min: 0.2,
    fac_max: 10.0,
    law: Law::Pi { beta: 0.04 },
};

/// Hairer's defaults for DOP853 (no PI term).
pub const DOP853: Control = Control {
    safety: 0.9,
    fac_min: 0.333,
    fac_max: 6.0,
    law: Law::Elementary {
        root: Root::InverseEighth,
    },
};

/// DOP853's factors with the exponent of a 6th-order estimate (Verner 7(6)).
pub const VERN7: Control = Control {
    law: Law::Elementary {
        root: Root::Powf(-1.0 / 7.0),
    },
    ..DOP853
};

/// The controller's memory between steps of one ODE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controller {
    /// The error of the last accepted step (PI law), at least 1e-4.
    err_old: f64,
    /// Whether the last attempt was rejected: the next accepted step then
    /// may not grow.
    last_rejected: bool,
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            err_old: 1e-4,
            last_rejected: false,
        }
    }
}

/// Whether a step with the error norm `err` (or its square) is accepted
/// (NaN never is).
#[inline]
pub fn meets_tolerance(err: f64) -> bool {
    err <= 1.0
}

impl Controller {
    /// Forgets the memory (a new ODE).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The next step size after an accepted step of length `h` (`err <= 1`).
    /// Always inlined: with a method's constant `control` the law's match
    /// folds away.
    #[inline(always)]
    pub fn accepted(&mut self, control: &Control, err: f64, h: f64) -> f64 {
        let mut h_next = match control.law {
            Law::Pi { beta } => {
                // PI controller: damp growth by the previous error.
                let fac11 = err.powf(0.2 - beta * 0.75);
                let fac = (fac11 / self.err_old.powf(beta) / control.safety)
                    .clamp(1.0 / control.fac_max, 1.0 / control.fac_min);
                self.err_old = err.max(1e-4);
                h / fac
            }
            // err = 0 gives an infinite factor, clamped to fac_max.
            Law::Elementary { root } => {
                h * (control.safety * root.of(err)).clamp(control.fac_min, control.fac_max)
            }
        };
        if self.last_rejected {
            h_next = h_next.min(h);
        }
        self.last_rejected = false;
        h_next
    }

    /// The step size to retry a rejected step of length `h` with (`err > 1`
    /// or NaN).
    #[inline(always)]
    pub fn rejected(&mut self, control: &Control, err: f64, h: f64) -> f64 {
        self.last_rejected = true;
        match control.law {
            Law::Pi { beta } => {
                // NaN compares false in `min`, which then keeps the finite bound.
                let shrink =
                    (err.powf(0.2 - beta * 0.75) / control.safety).min(1.0 / control.fac_min);
                h / shrink
            }
            // NaN compares false in `max`, which then keeps fac_min; an
            // infinite error gives 0, also raised to fac_min.
            Law::Elementary { root } => h * (control.safety * root.of(err)).max(control.fac_min),
        }
    }

    /// The rung of the next step on the ladder after a step on rung `rung`
    /// whose factor is `offset` rungs ([`rung_offset`]): down by it after a
    /// rejection, and after an accepted step up by it, but not up right
    /// after a rejection.
    #[inline]
    pub fn next_rung(&mut self, rung: i32, offset: i32, accepted: bool) -> i32 {
        let step = if accepted && self.last_rejected {
            offset.min(0)
        } else {
            offset
        };
        self.last_rejected = !accepted;
        rung + step
    }
}

/// `16 log2(DOP853.safety)`: the safety factor in rungs (the f64 nearest,
/// from a 200-bit evaluation).
const RUNG_SAFETY: f64 = -2.432_049_495_120_799_6;
/// `floor(16 log2(fac_min))` and `floor(16 log2(fac_max))` of [`DOP853`]:
/// the factor's clamps in rungs.
const RUNG_FAC_MIN: i32 = -26;
const RUNG_FAC_MAX: i32 = 41;

/// `log2(x)` of a positive normal `x` to within 0.0014: the exponent, and a
/// cubic (least squares on [1, 2)) in the mantissa.
fn rough_log2(x: f64) -> f64 {
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let f = f64::from_bits((bits & ((1 << 52) - 1)) | (1023 << 52)) - 1.0;
    e as f64
        + f * (1.423_490_241_072_171_3
            + f * (-0.587_753_466_195_648_6 + f * 0.165_576_077_560_078_2))
}

/// [`DOP853`]'s step factor `safety err^(-1/8)`, clamped to `[fac_min,
/// fac_max]`, as a whole number of rungs rounded down, from `err^2`:
/// `floor(16 log2(safety) - log2(err^2))`. For a step on the ladder this
/// is the rung of Hairer's proposal (to a rung where it falls within 0.0014
/// of a rung's edge), without the three roots and the search.
pub fn rung_offset(err2: f64) -> i32 {
    if err2.is_nan() || err2 == f64::INFINITY {
        return RUNG_FAC_MIN;
    }
    if !err2.is_normal() {
        // Zero or subnormal: as small an error as can be.
        return RUNG_FAC_MAX;
    }
    // Clamped first, so the cast is exact; `floor` by hand, as without
    // SSE4.1 it is a library call on every step.
    let x =
        (RUNG_SAFETY - rough_log2(err2)).clamp(f64::from(RUNG_FAC_MIN), f64::from(RUNG_FAC_MAX));
    let t = x as i32;
    if f64::from(t) > x { t - 1 } else { t }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rung_constants_and_offsets() {
        let (safety, fac_min, fac_max) = (DOP853.safety, DOP853.fac_min, DOP853.fac_max);
        assert!((RUNG_SAFETY - 16.0 * safety.log2()).abs() <= 4.0 * f64::EPSILON);
        assert_eq!(RUNG_FAC_MIN, (16.0 * fac_min.log2()).floor() as i32);
        assert_eq!(RUNG_FAC_MAX, (16.0 * fac_max.log2()).floor() as i32);
        // rough_log2 against log2 over many binades.
        let mut x = 1e-300;
        while x < 1e300 {
            assert!((rough_log2(x) - x.log2()).abs() < 0.0014, "{x}");
            x *= 1.37;
        }
        // The offset is the rung of Hairer's factor, away from rung edges.
        for err in [1e-9f64, 3.7e-4, 0.02, 0.5, 0.999, 1.0, 1.7, 40.0] {
            let exact = 16.0 * (safety * err.powf(-0.125)).clamp(fac_min, fac_max).log2();
            let offset = rung_offset(err * err);
            assert!(
                offset == exact.floor() as i32 || (exact - exact.round()).abs() < 0.01,
                "err {err}: {offset} vs {exact}"
            );
        }
        assert_eq!(rung_offset(0.0), RUNG_FAC_MAX);
        assert_eq!(rung_offset(f64::INFINITY), RUNG_FAC_MIN);
        assert_eq!(rung_offset(f64::NAN), RUNG_FAC_MIN);
    }

    #[test]
    fn inverse_eighth_root() {
        let root = Root::InverseEighth;
        assert_eq!(root.of(0.0), f64::INFINITY);
        assert_eq!(root.of(f64::INFINITY), 0.0);
        assert!(root.of(f64::NAN).is_nan());
        for err in [1e-300f64, 1e-12, 0.3, 1.0, 7.5, 1e250] {
            let want = err.powf(-1.0 / 8.0);
            let got = root.of(err);
            assert!(
                (got - want).abs() <= 4.0 * f64::EPSILON * want,
                "{err}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn rejected_steps_shrink_and_bad_errors_shrink_most() {
        // err > 1 shrinks by at least the safety factor; NaN and infinity by
        // the largest allowed factor (1/fac_min below h).
        for control in [DOPRI5, DOP853, VERN7] {
            let mut c = Controller::default();
            let h = c.rejected(&control, 2.0, 1.0);
            assert!(h < 0.9 && h >= control.fac_min, "{control:?}: {h}");
            for bad in [f64::NAN, f64::INFINITY] {
                let h = c.rejected(&control, bad, 1.0);
                assert!(
                    (h - control.fac_min).abs() <= f64::EPSILON,
                    "{control:?}: {h}"
                );
            }
        }
    }

    #[test]
    fn an_accepted_step_after_a_rejection_does_not_grow() {
        for control in [DOPRI5, DOP853, VERN7] {
            let mut c = Controller::default();
            assert!(c.accepted(&control, 1e-6, 1.0) > 1.0);
            c.rejected(&control, 4.0, 1.0);
            assert_eq!(c.accepted(&control, 1e-6, 1.0), 1.0, "{control:?}");
            // Zero error: the largest growth.
            let grown = c.accepted(&control, 0.0, 1.0);
            assert!(
                (grown - control.fac_max).abs() <= 1e-15 * grown,
                "{control:?}: {grown}"
            );
        }
        let mut c = Controller::default();
        c.next_rung(10, -3, false);
        assert_eq!(
            c.next_rung(7, 5, true),
            7,
            "no growth right after a rejection"
        );
        assert_eq!(c.next_rung(7, 5, true), 12);
    }
}
