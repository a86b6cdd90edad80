//! Dormand-Prince 5(4) (Hairer, Norsett & Wanner, Solving ODEs I, II.5) with
//! its 4th-order continuous extension and Hairer's PI step-size control.
//!
//! Written by hand: the Rust ODE crates do not expose a single step with
//! its dense output to a caller that owns the event loop, which the hybrid
//! engine needs.

use nalgebra::SVector;

use super::{DenseProjection, Integrator, OdeSystem, StepOutcome, Tolerance, starting_step};

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error weights: 5th-order minus embedded 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (Hairer's contd5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// Step-size controller (Hairer's defaults).
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;

/// Dormand-Prince 5(4) with dense output.
#[derive(Debug, Clone)]
pub struct Dopri5<const N: usize> {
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
}

impl<const N: usize> Default for Dopri5<N> {
    fn default() -> Self {
        Self {
            k1: None,
            err_old: 1e-4,
            last_rejected: false,
            t0: 0.0,
            h: 0.0,
            rcont: [SVector::zeros(); 5],
            rhs_evals: 0,
        }
    }
}

impl<const N: usize> Dopri5<N> {
    /// A fresh integrator.
    pub fn new() -> Self {
        Self::default()
    }

    fn eval<S: OdeSystem<N>>(&mut self, sys: &S, t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        self.rhs_evals += 1;
        sys.rhs(t, y)
    }
}

impl<const N: usize> Integrator<N> for Dopri5<N> {
    fn name(&self) -> &'static str {
        "dopri5"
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
        let k1 = match self.k1 {
            Some(k) => k,
            None => {
                let k = self.eval(sys, t0, y0);
                self.k1 = Some(k);
                k
            }
        };
        let k2 = self.eval(sys, t0 + C2 * h, &(y0 + k1 * (h * A21)));
        let k3 = self.eval(sys, t0 + C3 * h, &(y0 + (k1 * A31 + k2 * A32) * h));
        let k4 = self.eval(
            sys,
            t0 + C4 * h,
            &(y0 + (k1 * A41 + k2 * A42 + k3 * A43) * h),
        );
        let k5 = self.eval(
            sys,
            t0 + C5 * h,
            &(y0 + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h),
        );
        let k6 = self.eval(
            sys,
            t1,
            &(y0 + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h),
        );
        let y1 = y0 + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * h;
        let k7 = self.eval(sys, t1, &y1);
        let e = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;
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
            let dy = y1 - y0;
            let bspl = k1 * h - dy;
            self.rcont = [
                *y0,
                dy,
                bspl,
                dy - k7 * h - bspl,
                (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * h,
            ];
            self.t0 = t0;
            self.h = h;
            self.k1 = Some(k7);
            StepOutcome::Accepted { y: y1, h_next }
        } else {
            self.last_rejected = true;
            // NaN compares false in `min`, which then keeps the finite bound.
            let shrink = (fac11 / SAFETY).min(1.0 / FAC_MIN);
            StepOutcome::Rejected { h_next: h / shrink }
        }
    }

    fn dense(&self, t: f64) -> SVector<f64, N> {
        let theta = (t - self.t0) / self.h;
        let theta1 = 1.0 - theta;
        let [r1, r2, r3, r4, r5] = &self.rcont;
        r1 + (r2 + (r3 + (r4 + r5 * theta1) * theta) * theta1) * theta
    }

    fn dense_along(&self, c: &SVector<f64, N>) -> DenseProjection {
        DenseProjection::of(self.t0, self.h, &self.rcont, c)
    }

    fn trusted_radius(&self) -> f64 {
        // Measured by stepping y' = lambda y (tests/conformance.rs): on the
        // imaginary axis `|R(iy)| > 1` from `y = 0.997`; the estimate is at
        // least 1.6 times the true error inside.
        0.99
    }

    fn rhs_evaluations(&self) -> u64 {
        self.rhs_evals
    }
}
