//! Linear systems: every mode of both models is a linear ODE with drive
//! terms, `y' = A y + F w(s)`, `w(s) = (1, s, gamma exp(-s/tau))` (MODEL.md's
//! pieces; [`crate::exact::drive_terms`]), which an integrator may step by
//! precomputed maps ([`super::step_maps`]).

use nalgebra::{SMatrix, SVector};

/// `y' = A y + F w(s)` on a drive piece, `s` piece-local time, with the
/// drive terms `w(s) = (1, s, gamma exp(-s/tau))`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearForm<const N: usize> {
    /// The state matrix `A`.
    pub a: SMatrix<f64, N, N>,
    /// The drive matrix `F`.
    pub f: SMatrix<f64, N, 3>,
    /// `1/tau` (0 for an ideal drive, `tau = 0`).
    pub inv_tau: f64,
    /// The amplitude of the RC transient on this piece (0 when `tau = 0`).
    /// It enters `w(s)` only, not the step maps: pieces that differ in it
    /// alone share their maps.
    pub gamma: f64,
}

impl<const N: usize> LinearForm<N> {
    /// The drive terms `w(s)`.
    #[inline]
    pub fn drive_terms(&self, s: f64) -> [f64; 3] {
        // Kept however far it has decayed, as the model's forces keep it:
        // past `SATURATED_X` it leaves `V` but not `V'`, `V''`.
        let e = if self.gamma == 0.0 {
            0.0
        } else {
            self.gamma * (-s * self.inv_tau).exp()
        };
        [1.0, s, e]
    }

    /// `A y + F w`.
    #[inline]
    pub fn rhs(&self, y: &SVector<f64, N>, w: &[f64; 3]) -> SVector<f64, N> {
        self.a * y + self.f * SVector::<f64, 3>::from(*w)
    }

    /// Whether `other` has the same step maps: `A`, the ramp's and the
    /// transient's columns of `F` and `tau` equal, bit for bit (NaN never
    /// is, so a broken form is never shared). The constant column of `F`
    /// (friction, load, weight) and `gamma` enter a step through `f0` and
    /// `e0` only, so a slip's two directions share their maps.
    pub(super) fn same_maps(&self, other: &Self) -> bool {
        let same = |x: &[f64], y: &[f64]| {
            x.iter()
                .zip(y)
                .all(|(a, b)| a.to_bits() == b.to_bits() && !a.is_nan())
        };
        same(&[self.inv_tau], &[other.inv_tau])
            && same(&self.f.as_slice()[N..], &other.f.as_slice()[N..])
            && same(self.a.as_slice(), other.a.as_slice())
    }
}

/// The drive's change over `u` from a step's start, `F (w(s0 + u) - w(s0))`,
/// as columns: the ramp's part (`u F[:,1]`) for `j = 0`, the transient's per
/// unit `e0` (`(exp(-u/tau) - 1) F[:,2]`) for `j = 1`.
#[inline]
pub fn drive_change<const N: usize>(form: &LinearForm<N>, j: usize, u: f64) -> SVector<f64, N> {
    if j == 0 {
        form.f.column(1) * u
    } else {
        form.f.column(2) * (-u * form.inv_tau).exp_m1()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drive_terms_shift_as_phi_says() {
        // w(s0 + u) = (w1, w2 + u w1, w3 exp(-u/tau)): the identity the maps rest on.
        let form = LinearForm::<1> {
            a: SMatrix::zeros(),
            f: SMatrix::zeros(),
            inv_tau: 1.0 / 1.08e-5,
            gamma: -150.0,
        };
        let (s0, u) = (3.1e-6, 0.7e-6);
        let [w1, w2, w3] = form.drive_terms(s0);
        let [v1, v2, v3] = form.drive_terms(s0 + u);
        assert_eq!((v1, w1), (1.0, 1.0));
        assert!((v2 - (w2 + u * w1)).abs() <= f64::EPSILON * v2);
        let shifted = w3 * (-u * form.inv_tau).exp();
        assert!(
            (v3 - shifted).abs() <= 4.0 * f64::EPSILON * v3.abs(),
            "{v3} {shifted}"
        );
        // Past 38 tau the term is kept, as the model's forces keep it.
        let late = form.drive_terms(40.0 / form.inv_tau)[2];
        assert!((late - form.gamma * (-40f64).exp()).abs() <= 4.0 * f64::EPSILON * late.abs());
    }
}
