//! The peers on Table 1 rigid at rtol 1e-10 against the exact engine
//! (`cargo test --manifest-path peers/Cargo.toml`; the root tests do not
//! run it).

use stickslip::scenario::{EngineKind, ModelKind};
use stickslip::verify::{CompareTol, compare};
use stickslip::{Report, Scenario};
use stickslip_peers::Peer;

const RTOL: f64 = 1e-10;

fn table1_rigid() -> Scenario {
    let mut scenario = Scenario::table1();
    scenario.model = ModelKind::Rigid;
    scenario.drive.cycles = 20;
    scenario.solver.rtol = RTOL;
    scenario
}

fn exact(scenario: &Scenario) -> Report {
    let mut scenario = scenario.clone();
    scenario.solver.engine = EngineKind::Exact;
    stickslip::run(&scenario).expect("the exact engine runs Table 1")
}

/// Each peer's events are the exact engine's, to its root finder's
/// tolerance, and its steady step is the exact one to rtol and to rounding.
fn assert_matches_exact(peer: Peer) {
    let scenario = table1_rigid();
    let reference = exact(&scenario);
    let report = peer.run(&scenario).expect("the peer runs Table 1 rigid");
    let c = compare(&reference, &report, &CompareTol::default());
    assert!(
        c.missed.is_empty() && c.extra.is_empty(),
        "{}: missed {:?}, extra {:?}",
        peer.method(),
        c.missed,
        c.extra
    );
    assert_eq!(c.matched.len(), reference.events.len());
    // diffsol stops its secant search at 100 eps (|t1| + |t1 - t0|) of
    // local time (each below the period T): 200 eps T, plus the exact
    // engine's own 4 ulp of the time within the cycle.
    let period = reference.period;
    let event_bound = 204.0 * f64::EPSILON * period;
    assert!(
        c.max_event_dt <= event_bound,
        "{}: event times {:e} s off, bound {event_bound:e} s",
        peer.method(),
        c.max_event_dt
    );
    // The rigid slip has `p' = const` (MODEL.md §4): its solution is a
    // polynomial any Runge-Kutta method integrates exactly, so beyond
    // rtol's promise the steady step is the exact one to rounding (the
    // engines' 64-ulp rounding bound of a velocity, `ROUNDING_ULPS`).
    let rel = c.steady_step.rel;
    assert!(
        rel <= RTOL,
        "{}: steady step {rel:e} off, rtol {RTOL:e}",
        peer.method()
    );
    let rounding = stickslip::internals::engine::transitions::ROUNDING_ULPS * f64::EPSILON;
    assert!(
        rel <= rounding,
        "{}: steady step {rel:e} off, rounding bound {rounding:e}",
        peer.method()
    );
}

#[test]
fn diffsol_tsit45_finds_the_exact_engines_events_on_table1_rigid() {
    assert_matches_exact(Peer::DiffsolTsit45);
}

/// Fails on differential-equations 0.7.0, whose event location returns
/// points that are no roots (see `dop853_event_location_loses_its_bracket`):
/// its events are off by up to a whole slip, its steady step by 1e-2.
#[test]
#[ignore = "differential-equations 0.7.0: its Brent search loses the bracket"]
fn de_dop853_finds_the_exact_engines_events_on_table1_rigid() {
    assert_matches_exact(Peer::DeDop853);
}

/// The defect the ignored test above waits on: on `y = 1 - t^3` (a
/// polynomial DOP853 integrates exactly) the crate's `Event` of `g = y`
/// is reported at 0.87, not 1 (its Brent search overwrites the bracket's
/// far end with the previous iterate). When this fails, the crate's event
/// location is fixed: drop the `#[ignore]` above, rerun the benchmark.
#[test]
fn dop853_event_location_loses_its_bracket() {
    let t = stickslip_peers::de::cubic_event_time(1e-12);
    assert!(
        (t - 1.0).abs() > 0.1,
        "the event of 1 - t^3 at {t}: the defect is fixed"
    );
}

/// A second defect, of the dense output the events are located on: on
/// `y'' = -y` at rtol 1e-12 the interpolant inside a step is 1e3 times
/// further from `cos t` than the steps' ends (Hairer's `contd8` is as
/// close inside as at the ends). When this fails, it is fixed.
#[test]
fn dop853_dense_output_is_far_less_accurate_than_its_steps() {
    let (ends, inside) = stickslip_peers::de::oscillator_dense_errors(1e-12);
    assert!(ends < 1e-11, "step ends {ends:e} off cos t");
    assert!(
        inside > 1e3 * ends,
        "the interpolant is {inside:e} off, the step ends {ends:e}: the defect is fixed"
    );
}
