//! The engine's guard screen (`Integrator::dense_screen`: a cheap
//! interpolant decides that a step is far from every guard, and DOP853's
//! dense-output stages are then never evaluated) must change no result.
//! Each run here is repeated with the same DOP853 behind a wrapper that
//! offers no cheap interpolant, so that every step is scanned on the full
//! dense output as before; events, cycle positions and the final state must
//! agree bit for bit.
//!
//! The models' ODEs are linear, and DOP853 steps them by precomputed maps
//! whose dense output needs no screen (`model::LinearForm`). So both
//! runs here go without (`step_maps: false`): the screen is tested on the
//! evaluated stages it exists for, as any non-linear model would use them.

use nalgebra::SVector;

use stickslip::internals::drive::Drive;
use stickslip::internals::engine::{EngineConfig, NoTrajectory, RunOutput, simulate};
use stickslip::internals::integrators::{
    DenseProjection, Dop853, Integrator, OdeSystem, StepOutcome, Tolerance,
};
use stickslip::internals::model::{Compliant, HybridModel, Rigid};
use stickslip::scenario::{ModelKind, Shape};
use stickslip::{Scenario, SimError};

/// DOP853 with every step's dense output completed at once and no screen.
struct Unscreened<const N: usize>(Dop853<N>);

impl<const N: usize> Integrator<N> for Unscreened<N> {
    fn name(&self) -> &'static str {
        "dop853-unscreened"
    }
    fn order(&self) -> u32 {
        self.0.order()
    }
    fn reset(&mut self) {
        self.0.reset();
    }
    fn initial_step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        h_max: f64,
        tol: &Tolerance<N>,
    ) -> f64 {
        self.0.initial_step(sys, t, y, h_max, tol)
    }
    fn try_step<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t0: f64,
        y0: &SVector<f64, N>,
        t1: f64,
        tol: &Tolerance<N>,
    ) -> StepOutcome<N> {
        self.0.try_step(sys, t0, y0, t1, tol)
    }
    fn dense(&self, t: f64) -> SVector<f64, N> {
        self.0.dense(t)
    }
    fn dense_along(&self, c: &SVector<f64, N>) -> DenseProjection {
        self.0.dense_along(c)
    }
    fn trusted_radius(&self) -> f64 {
        self.0.trusted_radius()
    }
    fn rhs_evaluations(&self) -> u64 {
        self.0.rhs_evaluations()
    }
}

fn simulate_with<M: HybridModel<N>, I: Integrator<N>, const N: usize>(
    model: &M,
    s: &Scenario,
    integrator: &mut I,
) -> Result<RunOutput, SimError> {
    let config = EngineConfig {
        rtol: s.solver.rtol,
        atol: s.solver.atol,
        max_steps: s.solver.max_steps,
        step_maps: false,
        events: s.solver.events,
    };
    simulate(
        model,
        &Drive::new(&s.drive, &s.piezo),
        integrator,
        &config,
        &mut NoTrajectory,
    )
}

/// Runs `s` screened and unscreened; returns the screened run's event count
/// and the share of rhs evaluations it saved.
fn compare(s: &Scenario) -> (usize, f64) {
    s.validate().unwrap();
    let (screened, unscreened) = match s.model {
        ModelKind::Compliant => {
            let m = Compliant::of(s);
            (
                simulate_with(&m, s, &mut Dop853::<4>::new()),
                simulate_with(&m, s, &mut Unscreened(Dop853::<4>::new())),
            )
        }
        ModelKind::Rigid => {
            let m = Rigid::of(s);
            (
                simulate_with(&m, s, &mut Dop853::<2>::new()),
                simulate_with(&m, s, &mut Unscreened(Dop853::<2>::new())),
            )
        }
    };
    let (a, b) = (screened.unwrap(), unscreened.unwrap());
    assert_eq!(a.events, b.events, "events differ");
    assert_eq!(a.cycle_x2, b.cycle_x2, "cycle positions differ");
    assert_eq!(a.final_mode, b.final_mode);
    assert_eq!(a.final_state, b.final_state);
    assert_eq!(a.stats.steps_accepted, b.stats.steps_accepted);
    assert_eq!(a.stats.steps_rejected, b.stats.steps_rejected);
    let saved = 1.0 - a.stats.rhs_evaluations as f64 / b.stats.rhs_evaluations as f64;
    (a.events.len(), saved)
}

fn compliant() -> Scenario {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.cycles = 3;
    s
}

#[test]
fn screening_changes_nothing_on_compliant_table1() {
    for rtol in [1e-6, 1e-8, 1e-10, 1e-12] {
        let mut s = compliant();
        s.solver.rtol = rtol;
        let (events, saved) = compare(&s);
        assert!(events > 100, "rtol {rtol}: {events} events");
        // The screen must actually take effect where it is meant to.
        if rtol <= 1e-10 {
            assert!(saved > 0.05, "rtol {rtol}: saved {saved}");
        }
    }
}

#[test]
fn screening_changes_nothing_near_the_stick_threshold() {
    // Amplitudes from well below to just above the one at which the
    // slider first slips (a few mV held against mu = 0.3; see the grazing
    // test in tests/compliant.rs): brief touches of the static limit.
    for amplitude in [
        0.005, 0.008, 0.009, 0.0095, 0.01, 0.011, 0.013, 0.02, 0.05, 1.0,
    ] {
        let mut s = compliant();
        s.drive.amplitude = amplitude;
        s.drive.cycles = 2;
        compare(&s);
    }
}

#[test]
fn screening_changes_nothing_on_other_drives_and_models() {
    let mut cases = Vec::new();
    for shape in [Shape::Sawtooth, Shape::Step] {
        for rise in [0.0, 0.05] {
            let mut s = compliant();
            s.drive.shape = shape;
            s.drive.rise_fraction = rise;
            cases.push(s);
        }
    }
    // Friction on the verge of holding the slider through the ramp.
    for spring in [20.0, 40.0, 80.0] {
        let mut s = compliant();
        s.friction.spring_compression = spring * 1e-3;
        cases.push(s);
    }
    let mut rigid = Scenario::table1();
    rigid.drive.cycles = 5;
    cases.push(rigid);
    for s in &cases {
        compare(s);
    }
}
