//! The 7-stage FSAL 5(4) pairs, Dormand-Prince's ([`super::Dopri5`]) and
//! Tsitouras's ([`super::Tsit5`]): one stepper with Hairer's PI step-size
//! control, each pair its tableau ([`Pair54`]) and its 4th-order dense
//! output, so that the two compare as methods, not as controllers.
//!
//! Written by hand: the Rust ODE crates do not expose a single step with
//! its dense output to a caller that owns the event loop, which the hybrid
//! engine needs.

use std::marker::PhantomData;

use nalgebra::SVector;

use super::{
    DenseProjection, Integrator, OdeSystem, StepOutcome, Tolerance, combine, starting_step,
};

/// A 7-stage FSAL 5(4) pair: stage 7 is `f(t1, y1)`, the next step's first.
pub trait Pair54 {
    /// Short name, as in `solver.method`.
    const NAME: &'static str;
    /// Nodes of stages 1-6 (stage 7 is at `t1`).
    const C: [f64; 6];
    /// Row `i`: stage `i + 1`'s weights of stages `1..=i`; row 6 is the
    /// solution's weights (stage 7 has none).
    const A: [[f64; 6]; 7];
    /// Error weights: the solution's minus the embedded 4th-order ones.
    const E: [f64; 7];
    /// [`Integrator::trusted_radius`].
    const TRUSTED_RADIUS: f64;

    /// The dense output of an accepted step from `y0` to `y1` with stages
    /// `k`, in [`DenseProjection`]'s basis `1, s, p, s p, p^2` (`p = s (1 -
    /// s)`), its `s` coefficient `y1 - y0` so that it ends on `y1`.
    fn dense<const N: usize>(
        y0: &SVector<f64, N>,
        y1: &SVector<f64, N>,
        h: f64,
        k: &[SVector<f64, N>; 7],
    ) -> [SVector<f64, N>; 5];
}

// Step-size controller (Hairer's defaults for DOPRI5).
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;

/// A 7-stage FSAL 5(4) pair `P` with its dense output.
#[derive(Debug, Clone)]
pub struct Rk54<P, const N: usize> {
    /// Derivative at the start of the next step (first same as last).
    k1: Option<SVector<f64, N>>,
    /// Error of the last accepted step, for the PI controller.
    err_old: f64,
    last_rejected: bool,
    // Dense output of the last accepted step.
    t0: f64,
    h: f64,
    rcont: [SVector<f64, N>; 5],
    rhs_evals: u64,
    pair: PhantomData<P>,
}

impl<P, const N: usize> Default for Rk54<P, N> {
    fn default() -> Self {
        Self {
            k1: None,
            err_old: 1e-4,
            last_rejected: false,
            t0: 0.0,
            h: 0.0,
            rcont: [SVector::zeros(); 5],
            rhs_evals: 0,
            pair: PhantomData,
        }
    }
}

impl<P: Pair54, const N: usize> Rk54<P, N> {
    /// A fresh integrator.
    pub fn new() -> Self {
        Self::default()
    }

    fn eval<S: OdeSystem<N>>(&mut self, sys: &S, t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        self.rhs_evals += 1;
        sys.rhs(t, y)
    }
}

impl<P: Pair54, const N: usize> Integrator<N> for Rk54<P, N> {
    fn name(&self) -> &'static str {
        P::NAME
    }

    fn order(&self) -> u32 {
        5
    }

    fn reset(&mut self) {
        self.k1 = None;
        self.err_old = 1e-4;
        self.last_rejected = false;
    }

    fn initial_step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        h_max: f64,
        tol: &Tolerance<N>,
    ) -> f64 {
        let order = self.order();
        let (h, f0) = starting_step(|t, y| self.eval(sys, t, y), t, y, h_max, tol, order);
        self.k1 = Some(f0);
        h
    }

    fn try_step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        tol: &Tolerance<N>,
    ) -> StepOutcome<N> {
        let h = t1 - t0;
        let mut k = [SVector::<f64, N>::zeros(); 7];
        k[0] = match self.k1 {
            Some(f) => f,
            None => {
                let f = self.eval(sys, t0, y0);
                self.k1 = Some(f);
                f
            }
        };
        for i in 1..6 {
            let t = if P::C[i] == 1.0 { t1 } else { t0 + P::C[i] * h };
            let y = y0 + combine(&P::A[i][..i], &k[..i]) * h;
            k[i] = self.eval(sys, t, &y);
        }
        let y1 = y0 + combine(&P::A[6], &k[..6]) * h;
        k[6] = self.eval(sys, t1, &y1);
        let e = combine(&P::E, &k) * h;
        let err = tol.error_norm(&e, y0, &y1);

        let expo = 0.2 - BETA * 0.75;
        let fac11 = err.powf(expo);
        if err <= 1.0 {
            // PI controller: damp growth by the previous error.
            let fac =
                (fac11 / self.err_old.powf(BETA) / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
            let mut h_next = h / fac;
            if self.last_rejected {
                h_next = h_next.min(h);
            }
            self.err_old = err.max(1e-4);
            self.last_rejected = false;
            self.rcont = P::dense(y0, &y1, h, &k);
            self.t0 = t0;
            self.h = h;
            self.k1 = Some(k[6]);
            StepOutcome::Accepted { y: y1, h_next }
        } else {
            self.last_rejected = true;
            // NaN compares false in `min`, which then keeps the finite bound.
            let shrink = (fac11 / SAFETY).min(1.0 / FAC_MIN);
            StepOutcome::Rejected { h_next: h / shrink }
        }
    }

    fn dense(&self, t: f64) -> SVector<f64, N> {
        let s = (t - self.t0) / self.h;
        let p = s * (1.0 - s);
        let [c0, c1, c2, c3, c4] = &self.rcont;
        (c0 + c1 * s) + (c2 + c3 * s) * p + c4 * (p * p)
    }

    fn dense_along(&self, c: &SVector<f64, N>) -> DenseProjection {
        DenseProjection::of(self.t0, self.h, &self.rcont, c)
    }

    fn trusted_radius(&self) -> f64 {
        P::TRUSTED_RADIUS
    }

    fn rhs_evaluations(&self) -> u64 {
        self.rhs_evals
    }
}
