//! differential-equations' DOP853 with its `Event` trait: one solve per
//! leg, the mode's guards as one event function (their minimum, which
//! falls through zero where the first of them does), detected on
//! falling crossings only and terminal.

use differential_equations::methods::{DormandPrince, ExplicitRungeKutta, Ordinary};
use differential_equations::ode::{ODE, OrdinaryNumericalMethod, solve_ode};
use differential_equations::solout::{CrossingDirection, Event, EventConfig, EventSolout};
use differential_equations::status::Status;
use nalgebra::SVector;
use stickslip::internals::model::HybridModel;

use crate::hybrid::{Leg, LegEnd, PeerSolver};

/// differential-equations 0.7's DOP853 (Hairer's 8(5,3), with its 7th
/// order dense output), with its own event location (Brent-Dekker on the
/// dense output, to 1e-12 relative / 1e-14 absolute in time).
#[derive(Debug, Default, Clone, Copy)]
pub struct DeDop853;

type Dop853<const N: usize> = ExplicitRungeKutta<Ordinary, DormandPrince, f64, [f64; N], 8, 12, 16>;

/// The leg's ODE and its guards as the crate's traits see them.
struct Mode<'l, 'a, M, const N: usize>(&'l Leg<'a, M, N>);

impl<M: HybridModel<N>, const N: usize> ODE<f64, [f64; N]> for Mode<'_, '_, M, N> {
    fn diff(&self, s: f64, y: &[f64; N], dydt: &mut [f64; N]) {
        *dydt = self.0.rhs(s, &SVector::from(*y)).into();
    }
}

impl<M: HybridModel<N>, const N: usize> Event<f64, [f64; N]> for Mode<'_, '_, M, N> {
    fn config(&self) -> EventConfig {
        EventConfig::default()
            .direction(CrossingDirection::Negative)
            .terminal()
    }

    fn event(&self, s: f64, y: &[f64; N]) -> f64 {
        let y = SVector::from(*y);
        (0..self.0.guards().len())
            .map(|k| self.0.guard(k, s, &y))
            .fold(f64::INFINITY, f64::min)
    }
}

impl PeerSolver for DeDop853 {
    fn integrate<M: HybridModel<N>, const N: usize>(
        &mut self,
        leg: &Leg<'_, M, N>,
    ) -> Result<LegEnd<N>, String> {
        let system = Mode(leg);
        let mut method = Dop853::<N>::dop853()
            .rtol(leg.rtol)
            .atol(leg.atol.iter().copied().collect::<Vec<_>>())
            .max_steps(usize::try_from(leg.max_steps).unwrap_or(usize::MAX));
        if let Some(h) = leg.h0 {
            method = method.h0(h.min(leg.s_end - leg.s0));
        }
        let mut events = EventSolout::new(&system, leg.s0, leg.s_end);
        let y0: [f64; N] = leg.y0.into();
        let solution = solve_ode(&mut method, &system, leg.s0, leg.s_end, &y0, &mut events)
            .map_err(|e| format!("differential-equations: {e:?}"))?;
        leg.counters().add_steps(
            solution.steps.accepted as u64,
            solution.steps.rejected as u64,
        );
        match solution.status {
            Status::Interrupted => {
                let (Some(&s), Some(y)) = (solution.t.last(), solution.y.last()) else {
                    return Err("differential-equations: an event without its point".into());
                };
                let y = SVector::from(*y);
                // The guard that ends the mode: the lowest at the event.
                let guard = (0..leg.guards().len())
                    .map(|k| (k, leg.guard(k, s, &y)))
                    .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
                    .0;
                let h = method.h();
                Ok(LegEnd::Root { s, guard, y, h })
            }
            _ => Ok(LegEnd::End {
                y: SVector::from(*method.y()),
            }),
        }
    }
}

/// `y'' = -y` from `(1, 0)` over `[0, 10]` with DOP853 at `rtol` (= atol):
/// the largest error against `cos t` at its steps' ends, and inside its
/// steps (its dense output at a quarter, half and three quarters of each).
/// They show the crate's dense output, on which it locates events.
pub fn oscillator_dense_errors(rtol: f64) -> (f64, f64) {
    use differential_equations::control::ControlFlag;
    use differential_equations::interpolate::Interpolation;
    use differential_equations::solout::Solout;
    use differential_equations::solution::Solution;

    struct Oscillator;
    impl ODE<f64, [f64; 2]> for Oscillator {
        fn diff(&self, _t: f64, y: &[f64; 2], dydt: &mut [f64; 2]) {
            *dydt = [y[1], -y[0]];
        }
    }
    /// Watches every step: its end and three points inside.
    #[derive(Default)]
    struct Errors {
        ends: f64,
        inside: f64,
    }
    impl Solout<f64, [f64; 2]> for Errors {
        fn solout<I>(
            &mut self,
            t: f64,
            t_prev: f64,
            y: &[f64; 2],
            _y_prev: &[f64; 2],
            interpolator: &mut I,
            _solution: &mut Solution<f64, [f64; 2]>,
        ) -> ControlFlag<f64, [f64; 2]>
        where
            I: Interpolation<f64, [f64; 2]> + ?Sized,
        {
            if t > t_prev {
                for f in [0.25, 0.5, 0.75] {
                    let tm = t_prev + f * (t - t_prev);
                    if let Ok(ym) = interpolator.interpolate(tm) {
                        self.inside = self.inside.max((ym[0] - tm.cos()).abs());
                    }
                }
                self.ends = self.ends.max((y[0] - t.cos()).abs());
            }
            ControlFlag::Continue
        }
    }
    let mut method = Dop853::<2>::dop853().rtol(rtol).atol(rtol);
    let mut errors = Errors::default();
    match solve_ode(
        &mut method,
        &Oscillator,
        0.0,
        10.0,
        &[1.0, 0.0],
        &mut errors,
    ) {
        Ok(_) => (errors.ends, errors.inside),
        Err(_) => (f64::NAN, f64::NAN),
    }
}

/// `y' = -3 t^2` from `y(0) = 1` over `[0, 4]` with DOP853 at `rtol` (= atol),
/// with the crate's `Event` on `g = y` (falling, terminal): the event's
/// time, which is 1 exactly (`y = 1 - t^3`, a polynomial DOP853 and its
/// dense output reproduce). It shows the crate's event location.
pub fn cubic_event_time(rtol: f64) -> f64 {
    struct Cubic;
    impl ODE<f64, [f64; 1]> for Cubic {
        fn diff(&self, t: f64, _y: &[f64; 1], dydt: &mut [f64; 1]) {
            dydt[0] = -3.0 * t * t;
        }
    }
    impl Event<f64, [f64; 1]> for Cubic {
        fn config(&self) -> EventConfig {
            EventConfig::default()
                .direction(CrossingDirection::Negative)
                .terminal()
        }
        fn event(&self, _t: f64, y: &[f64; 1]) -> f64 {
            y[0]
        }
    }
    let mut method =
        ExplicitRungeKutta::<Ordinary, DormandPrince, f64, [f64; 1], 8, 12, 16>::dop853()
            .rtol(rtol)
            .atol(rtol);
    let mut events = EventSolout::new(&Cubic, 0.0, 4.0);
    match solve_ode(&mut method, &Cubic, 0.0, 4.0, &[1.0], &mut events) {
        Ok(solution) => solution.t.last().copied().unwrap_or(f64::NAN),
        Err(_) => f64::NAN,
    }
}
