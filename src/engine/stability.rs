//! The step-size cap that keeps every mode of a linear ODE inside the
//! integrator's trusted region: stable, and with an error estimate that
//! sees the step's error.
//!
//! The error estimate of a step is proportional to what the step carries of
//! each mode of `y' = A y`. A mode that has died out (the stack's ringing
//! during a long quiet slip) carries rounding only, so the controller grows
//! the step until `h lambda` leaves the stability region, where each step
//! multiplies that rounding by `|R(h lambda)| > 1`; the estimate sees the
//! mode only once it has grown to the tolerance, and by then the solution
//! has taken it in. Seen: a compliant slip stepped at `h |lambda|` up to
//! 12.7 against DOP853's 5.96 ended with `v2` off by 1.3e-9 m/s, its
//! reversal 1.3e-12 s late (`tests/exact.rs`). Near the stability boundary
//! DOP853's estimate also falls below the true error (68 times at the
//! boundary), so its cap is the smaller trusted radius.

use nalgebra::{DMatrix, SMatrix};

/// The longest step with `h |lambda| <= radius` for every eigenvalue of
/// `a` (`radius` the integrator's [`crate::integrators::Integrator::trusted_radius`]):
/// infinite where `a` has no non-zero eigenvalue, or its eigenvalues do not
/// converge (then no cap is better than a wrong one).
pub(super) fn stable_step<const N: usize>(a: &SMatrix<f64, N, N>, radius: f64) -> f64 {
    let mut m = DMatrix::from_iterator(N, N, a.iter().copied());
    if !m.iter().all(|v| v.is_finite()) {
        return f64::INFINITY;
    }
    // Balanced first: the models' matrices mix positions and velocities,
    // entries from 1 to 1e11.
    nalgebra::linalg::balancing::balance_parlett_reinsch(&mut m);
    let Some(schur) = nalgebra::linalg::Schur::try_new(m, f64::EPSILON, 10_000) else {
        return f64::INFINITY;
    };
    let largest = schur
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0f64, f64::max);
    if largest > 0.0 {
        radius / largest
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn a_damped_oscillator_is_capped_by_its_frequency() {
        // x'' = -w^2 x - 2 zeta w x': eigenvalues of modulus w.
        let (w, zeta) = (3.4e5f64, 0.05);
        let a = Matrix2::new(0.0, 1.0, -w * w, -2.0 * zeta * w);
        let h = stable_step(&a, 6.0);
        assert!((h * w - 6.0).abs() <= 1e-9 * 6.0, "{}", h * w);
    }

    #[test]
    fn a_free_mass_is_not_capped() {
        let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        assert_eq!(stable_step(&a, 6.0), f64::INFINITY);
    }
}
