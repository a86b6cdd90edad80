//! Linear systems: every mode of both models is a linear ODE with drive
//! terms, `y' = A y + F w(s)`, `w(s) = (1, s, gamma exp(-s/tau))` (MODEL.md's
//! pieces; [`crate::model::drive_terms`]), which an integrator may step by
//! precomputed maps ([`super::step_maps`]).

use nalgebra::SVector;

use crate::model::LinearForm;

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
            a: nalgebra::SMatrix::zeros(),
            f: nalgebra::SMatrix::zeros(),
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
