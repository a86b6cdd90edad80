//! The one explicit Runge-Kutta stepper: a [`Method`] (its [`Tableau`], its
//! [`Control`] and a few hooks) run on any [`OdeSystem`], one step at a time
//! with its dense output, for a caller that owns the event loop.
//!
//! Every method forms its stages here, by [`combine`] over its tableau's
//! rows in stage order, so the methods compare as methods, not as codes.

use std::marker::PhantomData;

use nalgebra::SVector;

use super::controller::{Control, Controller, meets_tolerance};
use super::dense::{basis_value, hermite_value};
use super::step_maps::MapState;
use super::tableau::{Fsal, Tableau};
use super::{
    DenseProjection, Integrator, LinearForm, OdeSystem, StepOutcome, Tolerance, combine,
    starting_step,
};

/// An explicit Runge-Kutta method of `S` stages.
pub trait Method<const S: usize>: Sized {
    /// Short name, as in `solver.method`.
    const NAME: &'static str;
    /// [`Integrator::order`].
    const ORDER: u32;
    /// [`Integrator::dense_order`].
    const DENSE_ORDER: u32;
    /// [`Integrator::trusted_radius`].
    const TRUSTED_RADIUS: f64;
    /// The coefficients.
    const TABLEAU: Tableau<S>;
    /// The step-size controller's parameters.
    const CONTROL: Control;
    /// How many of the coefficients `Step::rcont` the dense output has: 5, the DOPRI5
    /// form `(r1 + r2 s) + (r3 + r4 s) p + r5 p^2`, or all 8.
    const DENSE_TERMS: usize;
    /// Whether a linear system is stepped on the ladder, by precomputed
    /// maps ([`Method::mapped_step`]) where it can be.
    const STEP_MAPS: bool = false;

    /// The error norm of a step from `y0` to `y1` with stages `k`, whose
    /// solution's sum is `increment` (`y1 = y0 + h increment`): by default
    /// the RMS norm of `h sum e[j] k[j]`.
    #[inline(always)]
    fn error<const N: usize>(
        tol: &Tolerance<N>,
        k: &[SVector<f64, N>; S],
        increment: &SVector<f64, N>,
        h: f64,
        (y0, y1): (&SVector<f64, N>, &SVector<f64, N>),
    ) -> f64 {
        let _ = increment;
        tol.error_norm(&(combine(Self::TABLEAU.e, k) * h), y0, y1)
    }

    /// The dense output that an accepted step has at once, `step` already
    /// recorded; `before` is the step recorded before it.
    fn start_dense<const N: usize>(step: &mut Step<N, S>, before: &Before<N>);

    /// The rest of the dense output, once the stages it defers are in `step.k`.
    fn finish_dense<const N: usize>(step: &mut Step<N, S>) {
        let _ = step;
    }

    /// A step of a linear system by precomputed maps, where the method has
    /// them (`step_maps.rs`); `None` steps it by its stages.
    fn mapped_step<const N: usize>(
        erk: &mut Erk<Self, N, S>,
        form: &LinearForm<N>,
        (t0, t1): (f64, f64),
        y0: &SVector<f64, N>,
        tol: &Tolerance<N>,
    ) -> Option<StepOutcome<N>> {
        let _ = (erk, form, t0, t1, y0, tol);
        None
    }
}

/// The last accepted step, as its dense output needs it.
#[derive(Debug, Clone)]
pub struct Step<const N: usize, const S: usize> {
    /// Its start.
    pub t0: f64,
    /// Its length, `t1 - t0`.
    pub h: f64,
    /// Its end; `NAN` after a reset (no step of this ODE yet).
    pub t1: f64,
    /// The state at its start.
    pub y0: SVector<f64, N>,
    /// The state at its end.
    pub y1: SVector<f64, N>,
    /// Its stages (those the dense output defers once completed).
    pub k: [SVector<f64, N>; S],
    /// The dense output in [`DenseProjection`]'s basis.
    pub rcont: [SVector<f64, N>; 8],
    /// Whether the dense output is complete.
    pub dense_ready: bool,
    /// The correction of the cheap screening interpolant, where the method
    /// has one ([`Integrator::dense_screen`]).
    pub screen: Option<[SVector<f64, N>; 2]>,
}

/// What [`Method::start_dense`] may use of the step recorded before.
#[derive(Debug, Clone, Copy)]
pub struct Before<const N: usize> {
    /// Its start.
    pub t0: f64,
    /// Its end (`NAN` after a reset).
    pub t1: f64,
    /// Its state at its start.
    pub y0: SVector<f64, N>,
    /// Its first stage, `f(t0, y0)`.
    pub f0: SVector<f64, N>,
}

impl<const N: usize, const S: usize> Default for Step<N, S> {
    fn default() -> Self {
        Self {
            t0: 0.0,
            h: 0.0,
            t1: f64::NAN,
            y0: SVector::zeros(),
            y1: SVector::zeros(),
            k: [SVector::zeros(); S],
            rcont: [SVector::zeros(); 8],
            dense_ready: true,
            screen: None,
        }
    }
}

impl<const N: usize, const S: usize> Step<N, S> {
    /// Records an accepted step from `(t0, y0)` to `(t1, y1)` whose first
    /// stage is `f0`; returns the step it replaces, for the dense output.
    pub fn record(
        &mut self,
        (t0, t1): (f64, f64),
        (y0, y1): (&SVector<f64, N>, &SVector<f64, N>),
        f0: SVector<f64, N>,
    ) -> Before<N> {
        let before = Before {
            t0: self.t0,
            t1: self.t1,
            y0: self.y0,
            f0: self.k[0],
        };
        (self.t0, self.h, self.t1) = (t0, t1 - t0, t1);
        (self.y0, self.y1) = (*y0, *y1);
        self.k[0] = f0;
        before
    }

    /// The cubic Hermite part of a dense output in the Hermite form (from
    /// `y0`, `y1` and the derivatives there) at `s` in step units, and its
    /// `s`-derivative.
    pub fn hermite(&self, s: f64) -> (SVector<f64, N>, SVector<f64, N>) {
        let s1 = 1.0 - s;
        let [r1, r2, r3, r4, ..] = &self.rcont;
        let inner = r3 + r4 * s;
        let p = r2 + inner * s1;
        let p_dot = r4 * s1 - inner;
        (r1 + p * s, p + p_dot * s)
    }
}

/// Stages `from..to` of a step from `(t0, y0)` of length `h` ending at
/// `t1`, the earlier ones in `k`: stage `i` at `t0 + c_i h` (at `t1` where
/// `c_i = 1`) and `y0 + h sum_j a_ij k_j`. Unrolled, so that with a
/// constant tableau each row is a constant (see [`combine`]).
#[inline(always)]
pub(super) fn stages<Sys: OdeSystem<N>, const N: usize, const S: usize>(
    sys: &Sys,
    tableau: &Tableau<S>,
    (t0, t1, h): (f64, f64, f64),
    y0: &SVector<f64, N>,
    k: &mut [SVector<f64, N>; S],
    (from, to): (usize, usize),
) {
    // Slices: an index past `S` is then a branch never taken, not a
    // compile-time error.
    let (c, a, k): (&[f64], &[&[f64]], &mut [SVector<f64, N>]) = (&tableau.c, &tableau.a, k);
    macro_rules! unrolled {
        ($($i:literal)*) => {$(
            if $i >= from && $i < to {
                let t = if c[$i] == 1.0 { t1 } else { t0 + c[$i] * h };
                let y = y0 + combine(a[$i], k) * h;
                k[$i] = sys.rhs(t, &y);
            }
        )*};
    }
    const { assert!(S <= 16, "stages beyond 16 are not unrolled") };
    unrolled!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
}

/// An explicit Runge-Kutta method `M` of `S` stages on `N` coordinates.
#[derive(Debug, Clone)]
pub struct Erk<M, const N: usize, const S: usize> {
    /// Derivative at the start of the next step (first same as last).
    pub(super) k1: Option<SVector<f64, N>>,
    pub(super) control: Controller,
    pub(super) step: Step<N, S>,
    /// Step maps of the linear systems met so far (methods that have them).
    pub(super) maps: MapState<N>,
    pub(super) rhs_evals: u64,
    method: PhantomData<M>,
}

impl<M, const N: usize, const S: usize> Default for Erk<M, N, S> {
    fn default() -> Self {
        Self {
            k1: None,
            control: Controller::default(),
            step: Step::default(),
            maps: MapState::default(),
            rhs_evals: 0,
            method: PhantomData,
        }
    }
}

impl<M: Method<S>, const N: usize, const S: usize> Erk<M, N, S> {
    /// A fresh integrator.
    pub fn new() -> Self {
        Self::default()
    }

    fn eval<Sys: OdeSystem<N>>(
        &mut self,
        sys: &Sys,
        t: f64,
        y: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.rhs_evals += 1;
        sys.rhs(t, y)
    }

    /// A step by the stages, its dense output deferred where the method
    /// defers it.
    #[inline(always)]
    fn evaluated_step<Sys: OdeSystem<N>>(
        &mut self,
        sys: &Sys,
        (t0, t1): (f64, f64),
        y0: &SVector<f64, N>,
        tol: &Tolerance<N>,
    ) -> StepOutcome<N> {
        let tableau = &M::TABLEAU;
        let h = t1 - t0;
        let mut k = [SVector::<f64, N>::zeros(); S];
        k[0] = match self.k1 {
            Some(f) => f,
            None => {
                let f = self.eval(sys, t0, y0);
                self.k1 = Some(f);
                f
            }
        };
        stages(sys, tableau, (t0, t1, h), y0, &mut k, (1, tableau.stages));
        self.rhs_evals += tableau.stages as u64 - 1;
        let increment = combine(tableau.b, &k);
        let y1 = y0 + increment * h;
        if tableau.fsal == Fsal::InError {
            k[tableau.stages] = self.eval(sys, t1, &y1);
        }
        let err = M::error(tol, &k, &increment, h, (y0, &y1));
        if !meets_tolerance(err) {
            let h_next = self.control.rejected(&M::CONTROL, err, h);
            return StepOutcome::Rejected {
                h_next: self.propose(h_next, sys),
            };
        }
        let h_next = self.control.accepted(&M::CONTROL, err, h);
        let h_next = self.propose(h_next, sys);
        if tableau.fsal == Fsal::OnAccept {
            k[tableau.stages] = self.eval(sys, t1, &y1);
        }
        self.accept(&k, (t0, t1), (y0, &y1));
        StepOutcome::Accepted { y: y1, h_next }
    }

    /// A proposed step size as it is handed on: on the ladder for a linear
    /// system, where the method has step maps.
    #[inline(always)]
    fn propose<Sys: OdeSystem<N>>(&mut self, h: f64, sys: &Sys) -> f64 {
        if M::STEP_MAPS {
            self.maps.propose(h, sys.linear().is_some())
        } else {
            h
        }
    }

    /// Records an accepted step with stages `k` and starts its dense output.
    #[inline(always)]
    fn accept(
        &mut self,
        k: &[SVector<f64, N>; S],
        (t0, t1): (f64, f64),
        (y0, y1): (&SVector<f64, N>, &SVector<f64, N>),
    ) {
        let tableau = &M::TABLEAU;
        let before = self.step.record((t0, t1), (y0, y1), k[0]);
        let solved = tableau.stages + usize::from(tableau.fsal != Fsal::WithDense);
        self.step.k[..solved].copy_from_slice(&k[..solved]);
        self.step.dense_ready = !tableau.defers_dense();
        M::start_dense(&mut self.step, &before);
        // The next step's first stage, where it is evaluated yet.
        self.k1 = (tableau.fsal != Fsal::WithDense).then(|| k[tableau.stages]);
    }
}

impl<M: Method<S>, const N: usize, const S: usize> Integrator<N> for Erk<M, N, S> {
    fn name(&self) -> &'static str {
        M::NAME
    }

    fn order(&self) -> u32 {
        M::ORDER
    }

    fn dense_order(&self) -> u32 {
        M::DENSE_ORDER
    }

    fn trusted_radius(&self) -> f64 {
        M::TRUSTED_RADIUS
    }

    fn reset(&mut self) {
        self.k1 = None;
        self.control.reset();
        self.step.t1 = f64::NAN;
        self.maps.reset();
    }

    fn initial_step<Sys: OdeSystem<N>>(
        &mut self,
        sys: &Sys,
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

    fn try_step<Sys: OdeSystem<N>>(
        &mut self,
        sys: &Sys,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        tol: &Tolerance<N>,
    ) -> StepOutcome<N> {
        let outcome = self.try_step_deferred(sys, t0, y0, t1, tol);
        self.complete_dense(sys);
        outcome
    }

    fn try_step_deferred<Sys: OdeSystem<N>>(
        &mut self,
        sys: &Sys,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        tol: &Tolerance<N>,
    ) -> StepOutcome<N> {
        if M::STEP_MAPS
            && let Some(form) = sys.linear()
            && let Some(outcome) = M::mapped_step(self, form, (t0, t1), y0, tol)
        {
            return outcome;
        }
        self.evaluated_step(sys, (t0, t1), y0, tol)
    }

    fn complete_dense<Sys: OdeSystem<N>>(&mut self, sys: &Sys) {
        if self.step.dense_ready {
            return;
        }
        let tableau = &M::TABLEAU;
        let (t0, h, y0, y1) = (self.step.t0, self.step.h, self.step.y0, self.step.y1);
        if tableau.fsal == Fsal::WithDense {
            // At `t0 + h`, as the other dense stages, not at `t1`: the two
            // may differ by an ulp.
            let f1 = self.eval(sys, t0 + h, &y1);
            self.step.k[tableau.stages] = f1;
            self.k1 = Some(f1);
        }
        let dense = (tableau.stages + 1, S);
        stages(sys, tableau, (t0, t0 + h, h), &y0, &mut self.step.k, dense);
        self.rhs_evals += (S - dense.0) as u64;
        M::finish_dense(&mut self.step);
        self.step.dense_ready = true;
    }

    fn can_screen(&self) -> bool {
        self.step.screen.is_some()
    }

    fn dense_screen(&self, t: f64) -> Option<(SVector<f64, N>, SVector<f64, N>)> {
        let [a, b] = self.step.screen?;
        let s = (t - self.step.t0) / self.step.h;
        let w = s * s * (1.0 - s) * (1.0 - s);
        Some((self.step.hermite(s).0, (a + b * s) * w))
    }

    fn dense(&self, t: f64) -> SVector<f64, N> {
        assert!(
            self.step.dense_ready,
            "{}: dense output used before complete_dense",
            M::NAME
        );
        let s = (t - self.step.t0) / self.step.h;
        if M::DENSE_TERMS == 5 {
            hermite_value(&self.step.rcont, s)
        } else {
            basis_value(&self.step.rcont, s)
        }
    }

    fn dense_along(&self, c: &SVector<f64, N>) -> DenseProjection {
        assert!(
            self.step.dense_ready,
            "{}: dense output used before complete_dense",
            M::NAME
        );
        let (t0, h, rcont) = (self.step.t0, self.step.h, &self.step.rcont);
        match rcont.first_chunk::<5>() {
            Some(five) if M::DENSE_TERMS == 5 => DenseProjection::of(t0, h, five, c),
            _ => DenseProjection::of(t0, h, rcont, c),
        }
    }

    fn rhs_evaluations(&self) -> u64 {
        self.rhs_evals
    }
}
