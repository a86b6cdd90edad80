//! Adaptive integrators behind one trait, so each of them runs the same
//! engine and passes the same conformance tests (`tests/conformance.rs`):
//! Dormand-Prince 5(4) (`Dopri5`), Tsitouras 5(4) (`Tsit5`), Verner 7(6)
//! (`Vern7`) and Dormand-Prince 8(5,3) (`Dop853`).

//!
//! Each method is data, its Butcher tableau (`tableau.rs`) and its
//! controller's parameters (`controller.rs`), plus what it has beyond them
//! (its dense output; DOP853's error estimate and step maps), all run by
//! one generic explicit Runge-Kutta stepper (`erk.rs`); DOP853 steps linear
//! systems by precomputed maps (`step_maps.rs`).

mod controller;
mod dense;
mod dop853;
mod dopri5;
mod erk;
mod linear;
mod step_maps;
mod tableau;
mod tsit5;
mod vern7;

pub use dense::DenseProjection;
pub use dop853::Dop853;
pub use dopri5::Dopri5;

pub use linear::drive_change;
pub use step_maps::{LADDER_PER_OCTAVE, Ladder};
pub use tsit5::Tsit5;
pub use vern7::Vern7;

use nalgebra::SVector;

use crate::model::LinearForm;

/// `sum_j w[j] k[j]` over the stages that `w` covers, in stage order,
/// skipping zero weights (a stage a row does not use cannot spoil it).
/// Always inlined: with a constant row the loop unrolls and the zero tests
/// fold away. The stepper forms every stage and weighted sum by it.
#[inline(always)]
pub(crate) fn combine<const N: usize>(w: &[f64], k: &[SVector<f64, N>]) -> SVector<f64, N> {
    let mut acc = SVector::zeros();
    for (&wj, kj) in w.iter().zip(k) {
        if wj != 0.0 {
            acc += kj * wj;
        }
    }
    acc
}

/// An ODE `y' = f(t, y)` on one (mode, drive piece).
pub trait OdeSystem<const N: usize> {
    /// The right-hand side.
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;

    /// The system as `y' = A y + F w(t)` with drive terms, where it is one
    /// (and equal to [`OdeSystem::rhs`] to rounding): an integrator may then
    /// step it by precomputed maps ([`LinearForm`]). `None` by default.
    fn linear(&self) -> Option<&LinearForm<N>> {
        None
    }
}

impl<const N: usize, F> OdeSystem<N> for F
where
    F: Fn(f64, &SVector<f64, N>) -> SVector<f64, N>,
{
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        self(t, y)
    }
}

/// Error tolerance: component `i` is accepted when its local error is
/// below `atol[i] + rtol * |y[i]|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance<const N: usize> {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance per component, in that component's units.
    pub atol: SVector<f64, N>,
}

impl<const N: usize> Tolerance<N> {
    /// The weighted RMS norm of an error estimate `e` of a step from `y0` to `y1`.
    pub fn error_norm(
        &self,
        e: &SVector<f64, N>,
        y0: &SVector<f64, N>,
        y1: &SVector<f64, N>,
    ) -> f64 {
        let mut sum = 0.0;
        for i in 0..N {
            let sk = self.atol[i] + self.rtol * y0[i].abs().max(y1[i].abs());
            let r = if sk > 0.0 {
                e[i] / sk
            } else if e[i] == 0.0 {
                0.0
            } else {
                f64::INFINITY
            };
            sum += r * r;
        }
        (sum / N as f64).sqrt()
    }
}

/// What became of one attempted step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepOutcome<const N: usize> {
    /// The step met the tolerance; the dense output covers it.
    Accepted {
        /// The state at the step's end.
        y: SVector<f64, N>,
        /// Proposed next step size.
        h_next: f64,
    },
    /// The step failed the tolerance; nothing moved.
    Rejected {
        /// Smaller step size to try.
        h_next: f64,
    },
}

/// An embedded Runge-Kutta pair with dense output.
pub trait Integrator<const N: usize> {
    /// Short name, as in `solver.method`.
    fn name(&self) -> &'static str;

    /// Order of the propagated solution.
    fn order(&self) -> u32;

    /// The radius `r` of the largest left half-disc `{|z| <= r, Re z <= 0}`
    /// on which the method, applied to `y' = lambda y` with `z = h lambda`,
    /// is stable (`|R(z)| <= 1`, to a growth of 1e-9 a step) and its error
    /// estimate is no smaller than the step's true error. The engine keeps
    /// `h |lambda| <= r` for every eigenvalue of a linear mode: beyond it a
    /// dead mode's rounding regrows, or a live mode's error passes unseen.
    /// `tests/conformance.rs` checks it.
    fn trusted_radius(&self) -> f64;

    /// Order of the dense output (its local error is `O(h^(dense_order + 1))`):
    /// one below [`Integrator::order`] unless the method says otherwise.
    fn dense_order(&self) -> u32 {
        self.order() - 1
    }

    /// Forgets state carried between steps (FSAL derivative, controller
    /// memory): call it when the ODE changes (new mode or drive piece).
    fn reset(&mut self);

    /// A first step size for `sys` at `(t, y)`, at most `h_max` (Hairer's estimate).
    fn initial_step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        h_max: f64,
        tol: &Tolerance<N>,
    ) -> f64;

    /// Attempts a step from `(t0, y0)` to exactly `t1`.
    fn try_step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        tol: &Tolerance<N>,
    ) -> StepOutcome<N>;

    /// The dense output of the last accepted step, at `t` inside it.
    fn dense(&self, t: f64) -> SVector<f64, N>;

    /// The dense output of the last accepted step along the functional
    /// `c`: `c · y(t)` as a scalar polynomial, equal to `c · dense(t)` to
    /// rounding (after [`Integrator::complete_dense`], as `dense`).
    fn dense_along(&self, c: &SVector<f64, N>) -> DenseProjection;

    /// Like [`Integrator::try_step`], but an accepted step may leave the
    /// stages that only its dense output needs unevaluated: call
    /// [`Integrator::complete_dense`] with the same `sys` before
    /// [`Integrator::dense`]. The default is `try_step` itself.
    fn try_step_deferred<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        tol: &Tolerance<N>,
    ) -> StepOutcome<N> {
        self.try_step(sys, t0, y0, t1, tol)
    }

    /// Evaluates what the dense output of the last accepted step still
    /// lacks after [`Integrator::try_step_deferred`]; a no-op when complete.
    fn complete_dense<S: OdeSystem<N>>(&mut self, sys: &S) {
        let _ = sys;
    }

    /// A cheap interpolant of the last accepted step, for screening guards
    /// before the dense output is completed: its value at `t` inside the
    /// step and an estimate of that value's error (a higher-order
    /// interpolant minus it), or `None` where there is none (no earlier
    /// step of the same ODE to build the estimate from).
    fn dense_screen(&self, t: f64) -> Option<(SVector<f64, N>, SVector<f64, N>)> {
        let _ = t;
        None
    }

    /// Whether [`Integrator::dense_screen`] has an interpolant for the last
    /// accepted step (so that screening it may pay).
    fn can_screen(&self) -> bool {
        false
    }

    /// Right-hand-side evaluations so far.
    fn rhs_evaluations(&self) -> u64;
}

/// Hairer's starting step size (Solving ODEs I, II.4) for a method of
/// `order`, at most `h_max`; also returns `f(t, y)`, which the first step
/// can reuse. Floored at `1e-3 h_max`: a state that is zero to rounding
/// (momentum right after an edge) would otherwise give a step of 1e-20 s;
/// a zero tolerance on a moving component makes the norms infinite and the
/// estimates zero, so non-finite or zero estimates fall back too.
pub(crate) fn starting_step<const N: usize>(
    mut eval: impl FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    t: f64,
    y: &SVector<f64, N>,
    h_max: f64,
    tol: &Tolerance<N>,
    order: u32,
) -> (f64, SVector<f64, N>) {
    let scale = |v: &SVector<f64, N>| tol.error_norm(v, y, y);
    let f0 = eval(t, y);
    let (d0, d1) = (scale(y), scale(&f0));
    let fallback = 1e-3 * h_max;
    let usable = |h: f64| {
        if h > 0.0 && h.is_finite() {
            h
        } else {
            fallback
        }
    };
    let h = usable(if d0 <= 1e-5 || d1 <= 1e-5 {
        fallback
    } else {
        0.01 * d0 / d1
    })
    .clamp(fallback.min(h_max), h_max);
    let f1 = eval(t + h, &(y + f0 * h));
    let d12 = d1.max(scale(&(f1 - f0)) / h);
    // h^order max(|f0|, |f'|) = 0.01.
    let h1 = usable(if d12 <= 1e-15 {
        fallback.max(h * 1e-3)
    } else {
        (0.01 / d12).powf(1.0 / f64::from(order))
    });
    ((100.0 * h).min(h1).min(h_max), f0)
}

/// How a dense-output row of `method` rounds on a step whose stage
/// derivatives are `k_i = k0 + g c_i h` (a coordinate whose rate is
/// linear in time): each of the interpolant's coefficients is a recursive
/// sum `h sum_i w_i k_i` (or of `k_i - k1`) over a row of the tableau's
/// `dense`, which rounds by `u` of its partial sums and products
/// (`u sum_i |sum_(l<=i) w_l k_l| + |w_i k_i|`) and of the stages' own
/// rounding, however small the coefficient itself; the step's end
/// (`y1 - y0`) by `S u h |k|`. Returns `(P, Q)`: the coefficients together
/// round by at most `u h (P |k0| + Q |g| h)`. `verify::check` bounds an
/// interpolated row's rounding by it.
pub(crate) fn dense_rounding(method: crate::scenario::Method) -> (f64, f64) {
    use crate::scenario::Method as M;
    use erk::Method as _;
    fn sums<const S: usize>(t: &tableau::Tableau<S>) -> (f64, f64) {
        let (mut p, mut q) = (S as f64, S as f64);
        for row in t.dense {
            let (mut part_p, mut part_q) = (0.0, 0.0);
            for ((&w, &c), a) in row.iter().zip(&t.c).zip(&t.a) {
                // The stage `Y_i = y0 + h sum_l a_il k_l` rounds by `u |k0|`
                // and `S u h |g| sum_l |a_il|`; `k_i - k1` once more.
                let stage: f64 = a.iter().map(|x| x.abs()).sum::<f64>() * S as f64;
                part_p += w;
                part_q += w * c;
                p += part_p.abs() + 3.0 * w.abs();
                q += part_q.abs() + 2.0 * (w * c).abs() + stage * w.abs();
            }
        }
        (p, q)
    }
    match method {
        M::Dopri5 | M::Auto => sums(&dopri5::DormandPrince::TABLEAU),
        M::Tsit5 => sums(&tsit5::Tsitouras::TABLEAU),
        M::Vern7 => sums(&vern7::Verner7::TABLEAU),
        M::Dop853 => sums(&dop853::DormandPrince853::TABLEAU),
    }
}
