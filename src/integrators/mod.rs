//! Adaptive integrators behind one trait, so each of them runs the same
//! engine and passes the same conformance tests (`tests/conformance.rs`):
//! Dormand-Prince 5(4) (`Dopri5`) and Dormand-Prince 8(5,3) (`Dop853`).

mod dop853;
mod dopri5;

pub use dop853::Dop853;
pub use dopri5::Dopri5;

use nalgebra::SVector;

/// An ODE `y' = f(t, y)` on one (mode, drive piece).
pub trait OdeSystem<const N: usize> {
    /// The right-hand side.
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;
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

    /// Right-hand-side evaluations so far.
    fn rhs_evaluations(&self) -> u64;
}
