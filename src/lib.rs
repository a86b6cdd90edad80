//! Exact hybrid simulation of piezoelectric inertial stick-slip drives.
//!
//! A scenario ([`Scenario`], the JSON file of `docs/MODEL.md` §9) describes
//! the device, the drive and the solver; [`run`] simulates it and returns a
//! [`Report`]: each cycle's step, the velocities, every event (impulse,
//! stick to slip, slip to stick, reversal) with its time and state, and
//! statistics. Every stick/slip switch is an event located exactly; a
//! scenario outside an engine's domain is refused with a [`SimError`] that
//! names the range left and what to change.
//!
//! ```
//! use stickslip::{Scenario, scenario::EngineKind, vocabulary::EventKind};
//!
//! // The paper's Table 1 device, 20 cycles, on the exact engine.
//! let mut scenario = Scenario::table1();
//! scenario.drive.cycles = 20;
//! scenario.solver.engine = EngineKind::Exact;
//! let report = stickslip::run(&scenario)?;
//!
//! // Each cycle starts with the edge's impulse: v2 jumps by m1/M n d33 U / tau.
//! assert_eq!(report.events[0].kind, EventKind::Impulse);
//! // The adaptive engine integrates the rigid slip exactly too: the same step to 1e-14.
//! scenario.solver.engine = EngineKind::Adaptive;
//! let adaptive = stickslip::run(&scenario)?;
//! assert!((report.steady_step - adaptive.steady_step).abs() < 1e-14 * report.steady_step);
//! # Ok::<(), stickslip::SimError>(())
//! ```
//!
//! To watch a long run without holding it, hand an [`engine::Observer`] to
//! [`run_streamed`]; [`run_with_trajectory`] also returns the trajectory.
//! The command line (`stickslip run`) is the `cli` feature, on by default.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod error;
pub mod report;
pub mod scenario;
pub mod vocabulary;

// The machinery under `run`: its items are for the crate itself, and for
// its own tests and benches through [`internals`].
pub(crate) mod drive;
pub(crate) mod engine;
pub(crate) mod friction;
pub(crate) mod integrators;
pub(crate) mod model;

pub use engine::{Collect, CycleBoundary, NoTrajectory, Observer, RunEnd, RunOutput, Tee};
pub use error::SimError;
pub use report::{Report, Trajectory};
pub use scenario::{Scenario, ScenarioError};

/// Not part of the public API: the engines' parts, for this crate's own
/// integration tests, conformance suite and benches. Anything here may
/// change without notice.
#[doc(hidden)]
pub mod internals {
    /// The drive and its pieces.
    pub mod drive {
        pub use crate::drive::{Drive, Jump, Piece};
    }
    /// The contact.
    pub mod friction {
        pub use crate::friction::Friction;
    }
    /// The models, their guards and linear forms.
    pub mod model {
        pub use crate::model::{Compliant, Guard, GuardForm, HybridModel, LinearForm, Rigid};
    }
    /// The integrators and what a conformance test drives them by.
    pub mod integrators {
        pub use crate::integrators::{
            DenseProjection, Dop853, Dopri5, Integrator, LADDER_PER_OCTAVE, Ladder, OdeSystem,
            StepOutcome, Tolerance, Tsit5, Vern7,
        };
    }
    /// The adaptive engine's loop and constants, the exact engine's domain.
    pub mod engine {
        pub use crate::engine::{
            EngineConfig, GUARD_SAMPLES_PER_STEP, NoTrajectory, Observer, RunEnd, RunOutput,
            STEP_FLOOR_ULPS, Tee, simulate,
        };
        /// Bracketed root location.
        pub mod locate {
            pub use crate::engine::locate::locate;
        }
        /// The exact engine.
        pub mod exact {
            /// Its domain checks.
            pub mod domain {
                pub use crate::engine::exact::domain::{
                    BASIS_ROUNDING, EDGE_ROUNDING, EDGE_ULPS, transient_resolution,
                };
            }
        }
    }
}

/// The README's examples, run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

use drive::Drive;
use engine::budget::{self, Work};
use engine::{EngineConfig, simulate_streamed};
use integrators::{Dop853, Dopri5, Integrator, Tsit5, Vern7};
use model::{Compliant, HybridModel, Rigid};
use report::{Header, Keep, MethodUsed, ReportBuilder};
use scenario::{EngineKind, Method, ModelKind};

/// Simulates a validated scenario and returns its report.
pub fn run(scenario: &Scenario) -> Result<Report, SimError> {
    run_observed(scenario, &mut NoTrajectory)
}

/// Simulates a validated scenario and also returns its trajectory.
pub fn run_with_trajectory(scenario: &Scenario) -> Result<(Report, Trajectory), SimError> {
    let mut trajectory = Trajectory::default();
    let report = run_observed(scenario, &mut trajectory)?;
    Ok((report, trajectory))
}

/// Simulates a validated scenario, handing every trajectory point to `observer`.
///
/// The scenario is validated again first, so a scenario built in code gets
/// the same checks as one read from a file.
pub fn run_observed<O: Observer>(
    scenario: &Scenario,
    observer: &mut O,
) -> Result<Report, SimError> {
    run_kept(scenario, Keep::default(), observer)
}

/// [`run_observed`] with a report that keeps only what `keep` asks (a
/// thinned report says what it left out). The report is held in memory:
/// for long runs, stream it ([`report::ReportWriter`], [`run_streamed`]).
pub fn run_kept<O: Observer>(
    scenario: &Scenario,
    keep: Keep,
    observer: &mut O,
) -> Result<Report, SimError> {
    let mut builder = ReportBuilder::in_memory(header(scenario)?, keep);
    let end = run_streamed(scenario, &mut Tee(&mut builder, observer))?;
    Ok(builder.finish(end))
}

/// What the report of `scenario` says before it runs (model, engine,
/// method, period); validates the scenario.
pub fn header(scenario: &Scenario) -> Result<Header, SimError> {
    scenario.validate()?;
    let method = match scenario.solver.engine {
        EngineKind::Exact => MethodUsed::ClosedForm,
        EngineKind::Adaptive => match scenario.solver.method.resolve(scenario.model) {
            Method::Dopri5 | Method::Auto => MethodUsed::Dopri5,
            Method::Tsit5 => MethodUsed::Tsit5,
            Method::Vern7 => MethodUsed::Vern7,
            Method::Dop853 => MethodUsed::Dop853,
        },
    };
    Ok(Header {
        model: scenario.model,
        engine: scenario.solver.engine,
        method,
        period: Drive::new(&scenario.drive, &scenario.piezo).period(),
    })
}

/// Simulates a validated scenario, handing its trajectory, events and
/// cycle boundaries to `observer` as they happen: nothing of the run's
/// length is held (a [`report::ReportWriter`] observer writes the report
/// as it goes). The scenario is validated again first.
pub fn run_streamed<O: Observer>(
    scenario: &Scenario,
    observer: &mut O,
) -> Result<RunEnd, SimError> {
    scenario.validate()?;
    let drive = Drive::new(&scenario.drive, &scenario.piezo);
    let config = EngineConfig::of(&scenario.solver);
    // Before any engine's own refusals: no engine can run a frictionless contact.
    friction::check_frictional(scenario)?;
    match scenario.solver.engine {
        EngineKind::Exact => engine::exact::domain::check(scenario)?,
        EngineKind::Adaptive => {
            if let Some(e) = engine::exact::domain::edge_rounding(scenario) {
                return Err(SimError::SharpEdge {
                    reason: e.reason,
                    remedy: e.remedy,
                });
            }
            if let Some(e) = engine::exact::domain::transient_resolution(scenario) {
                return Err(SimError::TransientUnresolved {
                    reason: e.reason,
                    remedy: e.remedy,
                });
            }
        }
    }
    match (scenario.solver.engine, scenario.model) {
        (EngineKind::Adaptive, ModelKind::Rigid) => {
            with_method(&Rigid::of(scenario), scenario, &drive, observer)
        }
        (EngineKind::Adaptive, ModelKind::Compliant) => {
            with_method(&Compliant::of(scenario), scenario, &drive, observer)
        }
        (EngineKind::Exact, ModelKind::Rigid) => {
            let model = Rigid::of(scenario);
            budget::check(&model, &drive, Work::Exact, config.max_steps)?;
            engine::exact::simulate_exact_streamed::<_, _, 2, 5>(&model, &drive, &config, observer)
        }
        (EngineKind::Exact, ModelKind::Compliant) => {
            let model = Compliant::of(scenario);
            budget::check(&model, &drive, Work::Exact, config.max_steps)?;
            engine::exact::simulate_exact_streamed::<_, _, 4, 7>(&model, &drive, &config, observer)
        }
    }
}

/// Runs `model` with the integrator that `solver.method` names.
fn with_method<M: HybridModel<N>, O: Observer, const N: usize>(
    model: &M,
    scenario: &Scenario,
    drive: &Drive,
    observer: &mut O,
) -> Result<RunEnd, SimError> {
    let config = EngineConfig::of(&scenario.solver);
    fn go<M: HybridModel<N>, I: Integrator<N>, O: Observer, const N: usize>(
        model: &M,
        drive: &Drive,
        mut integrator: I,
        config: &EngineConfig,
        observer: &mut O,
    ) -> Result<RunEnd, SimError> {
        budget::check(model, drive, Work::of(&integrator), config.max_steps)?;
        simulate_streamed(model, drive, &mut integrator, config, observer)
    }
    match scenario.solver.method.resolve(scenario.model) {
        Method::Dopri5 | Method::Auto => go(model, drive, Dopri5::<N>::new(), &config, observer),
        Method::Tsit5 => go(model, drive, Tsit5::<N>::new(), &config, observer),
        Method::Vern7 => go(model, drive, Vern7::<N>::new(), &config, observer),
        Method::Dop853 => go(model, drive, Dop853::<N>::new(), &config, observer),
    }
}
