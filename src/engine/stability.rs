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

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DMatrix, DefaultAllocator, Dim, OMatrix, OVector, SMatrix};

/// Entries up to this size have squares whose sums over a row or column
/// (of up to 1e7 entries) stay finite, which the balancing's norms need.
const SQUARE_SAFE: f64 = 1e150;

/// Sweeps of the balancing before it stops where it is: it converges in a
/// handful; the cap only makes termination certain (a partly balanced
/// matrix is still an exact similarity).
const MAX_BALANCING_SWEEPS: usize = 200;

/// The power of two that brings the largest entry of `m` down to about
/// `2^480` (so squares stay finite, and small entries' squares do not
/// underflow, which would leave their rows unbalanced), or 1 where
/// every square is already finite (then nothing is scaled, so results on
/// ordinary matrices are those of the unscaled algorithm, bit for bit).
/// Powers of two scale exactly, and so do the eigenvalues.
fn prescale<'a>(entries: impl Iterator<Item = &'a f64>) -> f64 {
    let largest = entries.fold(0.0f64, |a, v| a.max(v.abs()));
    if largest <= SQUARE_SAFE {
        1.0
    } else {
        2f64.powi(480 - largest.log2().floor() as i32)
    }
}

/// Parlett-Reinsch balancing of `m` in place (`m <- D^-1 m D`, `D` powers
/// of two), returning `D`: nalgebra's `balance_parlett_reinsch`, step for
/// step, made total. nalgebra's loops forever once a row's squared norm
/// overflows (`inf / 2 = inf`), as with a stack stiffness of 1e200; here
/// such a matrix is balanced at a power-of-two scale and scaled back, a
/// non-finite matrix is left alone (`D = 1`), and the sweeps are capped.
pub(crate) fn balance<D: Dim>(m: &mut OMatrix<f64, D, D>) -> OVector<f64, D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let dim = m.shape_generic().0;
    let mut d = OVector::from_element_generic(dim, nalgebra::Const::<1>, 1.0);
    if !m.iter().all(|v| v.is_finite()) {
        return d;
    }
    let scale = prescale(m.iter());
    if scale != 1.0 {
        *m *= scale;
    }
    for _ in 0..MAX_BALANCING_SWEEPS {
        if balancing_sweep(m, &mut d) {
            break;
        }
    }
    if scale != 1.0 {
        *m /= scale;
    }
    d
}

/// One sweep of nalgebra's modified Parlett-Reinsch balancing (2-norm,
/// radix 2, <https://arxiv.org/pdf/1401.5766.pdf>); true when it changed
/// nothing.
fn balancing_sweep<D: Dim>(m: &mut OMatrix<f64, D, D>, d: &mut OVector<f64, D>) -> bool
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    const RADIX: f64 = 2.0;
    let mut converged = true;
    for i in 0..m.nrows() {
        let mut n_col = m.column(i).norm_squared();
        let mut n_row = m.row(i).norm_squared();
        let mut f = 1.0;
        let s = n_col + n_row;
        n_col = n_col.sqrt();
        n_row = n_row.sqrt();
        // Also a norm that is not finite (cannot happen after the prescale,
        // but the loops below would not end on one).
        if n_col == 0.0 || n_row == 0.0 || !s.is_finite() {
            continue;
        }
        while n_col < n_row / RADIX {
            n_col *= RADIX;
            n_row /= RADIX;
            f *= RADIX;
        }
        while n_col >= n_row * RADIX {
            n_col /= RADIX;
            n_row *= RADIX;
            f /= RADIX;
        }
        if n_col * n_col + n_row * n_row < 0.95 * s {
            converged = false;
            d[i] *= f;
            m.column_mut(i).scale_mut(f);
            m.row_mut(i).unscale_mut(f);
        }
    }
    converged
}

/// The eigenvalues of `a`, or `None` where `a` is not finite or they do
/// not converge.
pub(crate) fn eigenvalues<const N: usize>(a: &SMatrix<f64, N, N>) -> Option<Vec<Complex<f64>>> {
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    // Schur's own norms overflow as the balancing's would: it works on the
    // matrix at a power-of-two scale where the entries are huge.
    let scale = prescale(a.iter());
    let mut m = DMatrix::from_iterator(N, N, a.iter().map(|v| v * scale));
    // Balanced first: the models' matrices mix positions and velocities,
    // entries from 1 to 1e11.
    balance(&mut m);
    let schur = nalgebra::linalg::Schur::try_new(m, f64::EPSILON, 10_000)?;
    Some(
        schur
            .complex_eigenvalues()
            .iter()
            .map(|l| l / scale)
            .collect(),
    )
}

/// The longest step with `h |lambda| <= radius` for every eigenvalue of
/// `a` (`radius` the integrator's [`crate::integrators::Integrator::trusted_radius`]):
/// infinite where `a` has no non-zero eigenvalue, or its eigenvalues do not
/// converge (then no cap is better than a wrong one).
pub(super) fn stable_step<const N: usize>(a: &SMatrix<f64, N, N>, radius: f64) -> f64 {
    let Some(eigenvalues) = eigenvalues(a) else {
        return f64::INFINITY;
    };
    let largest = eigenvalues.iter().map(|l| l.norm()).fold(0.0f64, f64::max);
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
    use proptest::prelude::*;

    #[test]
    fn a_damped_oscillator_is_capped_by_its_frequency() {
        // x'' = -w^2 x - 2 zeta w x': eigenvalues of modulus w.
        let (w, zeta) = (3.4e5f64, 0.05);
        let a = Matrix2::new(0.0, 1.0, -w * w, -2.0 * zeta * w);
        let h = stable_step(&a, 6.0);
        assert!((h * w - 6.0).abs() <= 1e-9 * 6.0, "{}", h * w);
    }

    #[test]
    fn a_matrix_whose_squares_overflow_is_balanced_and_keeps_its_eigenvalues() {
        // nalgebra's balancing loops forever on this (the stack of 1e200 N/m).
        let w2 = 1e200 / 3.14e-3;
        let a = Matrix2::new(0.0, 1.0, -w2, -61.1 / 3.14e-3);
        let mut b = DMatrix::from_iterator(2, 2, a.iter().copied());
        let d = balance(&mut b);
        // D^-1 A D, entry by entry (D powers of two: exact).
        for i in 0..2 {
            for j in 0..2 {
                assert_eq!(b[(i, j)], a[(i, j)] * d[j] / d[i]);
            }
        }
        // |lambda| = w; the scaled Schur finds it.
        let largest = eigenvalues(&a)
            .expect("converges")
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        assert!((largest / w2.sqrt() - 1.0).abs() < 1e-14, "{largest:e}");
    }

    #[test]
    fn a_non_finite_matrix_is_left_alone() {
        let mut m = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, f64::INFINITY, 0.0]);
        let d = balance(&mut m);
        assert_eq!((d[0], d[1]), (1.0, 1.0));
        assert_eq!(
            stable_step(&Matrix2::new(0.0, 1.0, f64::NAN, 0.0), 6.0),
            f64::INFINITY
        );
    }

    /// An entry from 1e-40 to 1e40 in size, either sign, or 0.
    fn entry() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(0.0),
            (-40.0..40.0f64, proptest::bool::ANY).prop_map(|(e, s)| {
                let x = 10f64.powf(e);
                if s { x } else { -x }
            }),
        ]
    }

    proptest! {
        /// On matrices whose squares are finite the balancing is nalgebra's,
        /// bit for bit (so no report changes).
        #[test]
        fn ordinary_matrices_are_balanced_as_nalgebra_does(
            entries in proptest::collection::vec(entry(), 16)
        ) {
            let m = DMatrix::from_row_slice(4, 4, &entries);
            let (mut ours, mut theirs) = (m.clone(), m);
            let d = balance(&mut ours);
            let e = nalgebra::linalg::balancing::balance_parlett_reinsch(&mut theirs);
            prop_assert_eq!(d, e);
            prop_assert_eq!(ours, theirs);
        }
    }

    #[test]
    fn a_free_mass_is_not_capped() {
        let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        assert_eq!(stable_step(&a, 6.0), f64::INFINITY);
    }
}
