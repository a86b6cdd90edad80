//! The built-in suite and the reference each case is measured against.

use super::Case;
use crate::error::SimError;
use crate::report::Report;
use crate::scenario::{EngineKind, Initial, Method, ModelKind, Scenario};
use crate::studies::rigid_threshold;

/// How far above the stick threshold `near-threshold` drives: 2%, so each
/// corner's slip is short (`2 eps tau`, 0.4 us) yet its speed, some
/// `(Fs/M) eps^2 tau / 2 = 1e-6` m/s, is far above rounding.
const ABOVE_THRESHOLD: f64 = 0.02;

/// The built-in suite: table1-rigid, table1-compliant, smooth-edge
/// (rise_fraction 0.05), near-threshold (a drive 2% above the stick
/// threshold), den-hartog (the free Coulomb oscillator), loaded-compliant
/// (compliant, supports, incline, load). Their cycle counts keep the
/// whole suite, every method at every tolerance with and without step
/// maps, to about a minute on 2 cores (docs/benchmarks.md).
///
/// ```
/// let suite = stickslip::bench::builtin_suite();
/// assert_eq!(suite.len(), 6);
/// assert!(suite.iter().all(|c| c.scenario.validate().is_ok()));
/// ```
pub fn builtin_suite() -> Vec<Case> {
    let case = |name: &str, scenario: Scenario| Case {
        name: name.to_string(),
        scenario,
    };
    vec![
        case("table1-rigid", cycles(Scenario::table1(), 1000)),
        case(
            "table1-compliant",
            cycles(compliant(Scenario::table1()), 50),
        ),
        case("smooth-edge", cycles(smooth_edge(), 1000)),
        case("near-threshold", cycles(near_threshold(), 500)),
        case("den-hartog", den_hartog()),
        case("loaded-compliant", cycles(loaded_compliant(), 50)),
    ]
}

fn cycles(mut s: Scenario, n: u64) -> Scenario {
    s.drive.cycles = n;
    s
}

fn compliant(mut s: Scenario) -> Scenario {
    s.model = ModelKind::Compliant;
    s
}

/// Table 1 with a rounded edge: 5% of the period rising, no impulse.
fn smooth_edge() -> Scenario {
    let mut s = Scenario::table1();
    s.drive.rise_fraction = 0.05;
    s
}

/// Table 1's symmetric ramp (rise 0.5) 2% above its forward stick
/// threshold: one short forward slip per cycle, then stick
/// (tests/threshold.rs). Both corners kick the slider equally hard, so
/// with symmetric friction their slips would cancel to a net step at
/// rounding; a backward friction 4/3 the forward one keeps the backward
/// corner stuck, and the step is the forward slip's.
fn near_threshold() -> Scenario {
    let mut s = Scenario::table1();
    s.drive.rise_fraction = 0.5;
    s.friction.mu_static_backward = Some(0.4);
    s.friction.mu_kinetic_backward = Some(0.4);
    let threshold = rigid_threshold(&s).expect("rigid Table 1 at rest has a threshold");
    s.drive.amplitude = threshold * (1.0 + ABOVE_THRESHOLD);
    s
}

/// Den Hartog's free Coulomb oscillator: rigid, undriven, released at rest
/// 2 mm out on a 100 N/m support; it rings for 5 half-cycles of
/// `pi sqrt(M/k3)` (27 ms) and sticks (tests/closed_forms.rs). The
/// "cycles" are 20 periods of a 100 Hz drive at zero amplitude.
fn den_hartog() -> Scenario {
    let mut s = Scenario::table1();
    s.drive.amplitude = 0.0;
    s.drive.frequency = 100.0;
    s.drive.cycles = 20;
    s.supports.k3 = 100.0;
    s.initial = Some(Initial {
        x2: 2e-3,
        ..Default::default()
    });
    s
}

/// The compliant model with everything that adds terms: springs and
/// dampers to ground on both masses, a 0.1 rad incline and a load
/// against the motion.
fn loaded_compliant() -> Scenario {
    let mut s = compliant(Scenario::table1());
    s.supports.k1 = 1e3;
    s.supports.c1 = 0.05;
    s.supports.k3 = 50.0;
    s.supports.c3 = 0.01;
    s.environment.incline = 0.1;
    s.environment.load = 2e-3;
    s
}

/// The reference of a case and what it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// The reference run (complete: every event and cycle).
    pub report: Report,
    /// What ran it: `exact`, or the adaptive method (see [`Reference::rtol`]).
    pub method: String,
    /// The adaptive reference's `rtol`; 0 for the exact engine.
    pub rtol: f64,
    /// Why the exact engine is not the reference, where it is not.
    pub why: Option<String>,
}

/// The adaptive method and tolerance that stand in where the exact engine
/// refuses a case: Verner's 7(6) at `rtol` 1e-14, two decades below the
/// suite's tightest, with events to about 1e-14 s on compliant Table 1
/// (docs/benchmarks.md).
pub const FALLBACK: (Method, &str, f64) = (Method::Vern7, "vern7", 1e-14);

/// The reference report of a case: the exact engine where its domain
/// admits the case, else [`FALLBACK`] (see [`reference_with_reason`]),
/// with the same `drive.cycles`.
pub fn reference(case: &Case) -> Result<Report, SimError> {
    reference_with_reason(case).map(|r| r.report)
}

/// [`reference()`], with which engine it is and why.
pub fn reference_with_reason(case: &Case) -> Result<Reference, SimError> {
    let mut exact = case.scenario.clone();
    exact.solver.engine = EngineKind::Exact;
    match crate::run(&exact) {
        Ok(report) => Ok(Reference {
            report,
            method: "exact".into(),
            rtol: 0.0,
            why: None,
        }),
        Err(refusal @ SimError::ExactDomain { .. }) => {
            let (method, name, rtol) = FALLBACK;
            let mut adaptive = case.scenario.clone();
            adaptive.solver.engine = EngineKind::Adaptive;
            adaptive.solver.method = method;
            adaptive.solver.rtol = rtol;
            Ok(Reference {
                report: crate::run(&adaptive)?,
                method: name.into(),
                rtol,
                why: Some(format!("the exact engine refuses it: {refusal}")),
            })
        }
        Err(e) => Err(e),
    }
}

/// The window within which a candidate's event matches the reference's:
/// [`crate::verify::unambiguous_event_tol`], so a candidate's late event
/// counts as late, however late, and only an event with no counterpart as
/// missed or extra.
pub fn event_tol(reference: &Report) -> f64 {
    crate::verify::unambiguous_event_tol(reference)
}
