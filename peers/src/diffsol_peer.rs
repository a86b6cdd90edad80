//! diffsol's explicit `tsit45` with root functions: one problem per leg
//! (its right-hand side, its guards as the root function, the leg's start
//! as the initial condition), stepped to the piece's end with
//! `set_stop_time` until a root is found.

use diffsol::{NalgebraMat, NalgebraVec, OdeBuilder, OdeSolverMethod, OdeSolverStopReason, Vector};
use nalgebra::SVector;
use stickslip::internals::model::HybridModel;

use crate::hybrid::{Leg, LegEnd, PeerSolver};

type Mat = NalgebraMat<f64>;

fn svector<const N: usize>(v: &NalgebraVec<f64>) -> SVector<f64, N> {
    SVector::from_fn(|i, _| v.get_index(i))
}

/// diffsol 0.20's `tsit45` (Tsitouras 5(4), used as order 4 by its step
/// control), with its own root finder (the SUNDIALS modified secant).
#[derive(Debug, Default, Clone, Copy)]
pub struct DiffsolTsit45;

impl PeerSolver for DiffsolTsit45 {
    fn integrate<M: HybridModel<N>, const N: usize>(
        &mut self,
        leg: &Leg<'_, M, N>,
    ) -> Result<LegEnd<N>, String> {
        let (mut s, mut y, mut h0) = (leg.s0, leg.y0, leg.h0);
        loop {
            match stretch(leg, s, &y, h0)? {
                Stretch::End(end) => return Ok(end),
                // diffsol reports sign changes both ways: a guard rising
                // through zero does not end the mode. Its root finder does
                // not take stepping on after a root (it then interpolates
                // outside the step and panics), so it restarts there.
                Stretch::Rising { s: sr, y: yr, h } => (s, y, h0) = (sr, yr, Some(h)),
            }
        }
    }
}

/// How one diffsol solve of a leg ended.
enum Stretch<const N: usize> {
    /// The leg's end or a falling root.
    End(LegEnd<N>),
    /// A guard rising through zero at `s`.
    Rising { s: f64, y: SVector<f64, N>, h: f64 },
}

/// One diffsol problem for `leg` from `(s0, y0)`, solved until the leg's
/// end or a root.
fn stretch<M: HybridModel<N>, const N: usize>(
    leg: &Leg<'_, M, N>,
    s0: f64,
    y0: &SVector<f64, N>,
    h0: Option<f64>,
) -> Result<Stretch<N>, String> {
    let err = |e: diffsol::DiffsolError| format!("diffsol: {e}");
    let guards = leg.guards().len();
    let y0 = *y0;
    let problem = OdeBuilder::<Mat>::new()
        .t0(s0)
        .rtol(leg.rtol)
        .atol(leg.atol.iter().copied())
        .rhs(|x: &[f64], _p: &[f64], s: f64, dy: &mut [f64]| {
            let f = leg.rhs(s, &SVector::from_column_slice(x));
            dy.copy_from_slice(f.as_slice());
        })
        .root(
            |x: &[f64], _p: &[f64], s: f64, g: &mut [f64]| {
                let y = SVector::from_column_slice(x);
                for (k, g) in g.iter_mut().enumerate() {
                    *g = leg.guard(k, s, &y);
                }
            },
            guards,
        )
        .init(
            move |_p: &[f64], _s: f64, y: &mut [f64]| y.copy_from_slice(y0.as_slice()),
            N,
        )
        .build()
        .map_err(err)?;
    let mut solver = problem.tsit45().map_err(err)?;
    if let Some(h) = h0 {
        *solver.state_mut().h = h;
    }
    // stickslip's `solver.max_steps`, not diffsol's default 5000 a solve.
    solver.config_mut().maximum_number_timesteps =
        usize::try_from(leg.max_steps).unwrap_or(usize::MAX);
    solver.set_stop_time(leg.s_end).map_err(err)?;
    let end = loop {
        match solver.step().map_err(err)? {
            OdeSolverStopReason::InternalTimestep => {}
            OdeSolverStopReason::TstopReached => {
                break Stretch::End(LegEnd::End {
                    y: svector(solver.state().y),
                });
            }
            OdeSolverStopReason::RootFound(s, guard) => {
                let y = svector(&solver.interpolate(s).map_err(err)?);
                let h = solver.state().h;
                if leg.guard(guard, s, &y) > 0.0 {
                    break Stretch::Rising { s, y, h };
                }
                break Stretch::End(LegEnd::Root { s, guard, y, h });
            }
        }
    };
    let stats = solver.get_statistics();
    leg.counters().add_steps(
        stats.number_of_steps as u64,
        stats.number_of_error_test_failures as u64,
    );
    Ok(end)
}
