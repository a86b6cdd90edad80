//! Running a scenario: the engine and integrator its `solver` names, with
//! the domain checks that come before any work, and the report built from
//! what the run streams.

use crate::drive::Drive;
use crate::engine::budget::{self, Work};
use crate::engine::{EngineConfig, simulate_streamed};
use crate::engine::{NoTrajectory, Observer, RunEnd, Tee};
use crate::error::SimError;
use crate::integrators::{Dop853, Dopri5, Integrator, Tsit5, Vern7};
use crate::model::{Compliant, HybridModel, Rigid};
use crate::report::{Header, Keep, MethodUsed, ReportBuilder};
use crate::report::{Report, Trajectory};
use crate::scenario::Scenario;
use crate::scenario::{EngineKind, Method, ModelKind};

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
/// for long runs, stream it ([`ReportWriter`](crate::report::ReportWriter), [`run_streamed`]).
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
        event_location: scenario.solver.events,
        period: Drive::new(&scenario.drive, &scenario.piezo).period(),
    })
}

/// Simulates a validated scenario, handing its trajectory, events and
/// cycle boundaries to `observer` as they happen: nothing of the run's
/// length is held (a [`ReportWriter`](crate::report::ReportWriter) observer writes the report
/// as it goes). The scenario is validated again first.
pub fn run_streamed<O: Observer>(
    scenario: &Scenario,
    observer: &mut O,
) -> Result<RunEnd, SimError> {
    scenario.validate()?;
    let drive = Drive::new(&scenario.drive, &scenario.piezo);
    let config = EngineConfig::of(&scenario.solver);
    // Before any engine's own refusals: no engine can run a frictionless contact.
    crate::friction::check_frictional(scenario)?;
    match scenario.solver.engine {
        EngineKind::Exact => crate::engine::exact::domain::check(scenario)?,
        EngineKind::Adaptive => {
            if let Some(e) = crate::engine::exact::domain::edge_rounding(scenario) {
                return Err(SimError::SharpEdge {
                    reason: e.reason,
                    remedy: e.remedy,
                });
            }
            if let Some(e) = crate::engine::exact::domain::transient_resolution(scenario) {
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
            crate::engine::exact::simulate_exact_streamed::<_, _, 2, 5>(
                &model, &drive, &config, observer,
            )
        }
        (EngineKind::Exact, ModelKind::Compliant) => {
            let model = Compliant::of(scenario);
            budget::check(&model, &drive, Work::Exact, config.max_steps)?;
            crate::engine::exact::simulate_exact_streamed::<_, _, 4, 7>(
                &model, &drive, &config, observer,
            )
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
