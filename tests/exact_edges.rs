//! The exact engine at the edges of its domain: an RC time constant tiny
//! against the period, slides carried through drive impulses, long periods.
//! Every expected number comes from a closed form derived here or from the
//! adaptive engine.

mod common;

use common::{Tol, assert_close, prop_close};

use proptest::prelude::*;

use stickslip::internals::engine::exact::domain::{EDGE_ROUNDING, EDGE_ULPS};
use stickslip::scenario::{EngineKind, ModelKind};
use stickslip::vocabulary::Mode;
use stickslip::{Report, Scenario, SimError};

/// Table 1 (rigid) with `tau = R C` set through `C` (`R = 1`), on the exact engine.
fn sharp(tau: f64) -> Scenario {
    let mut s = Scenario::table1();
    s.piezo.resistance = 1.0;
    s.piezo.capacitance = tau;
    s.solver.engine = EngineKind::Exact;
    s
}

fn run(s: &Scenario) -> Report {
    stickslip::run(s).unwrap_or_else(|e| panic!("run failed: {e}"))
}

/// The slider's step at a sharp edge from stick, on a level guide:
/// `m1 n d33 U / M`, within a bound on what a finite `tau` and rounding add.
///
/// Over the slip `[0, s_e]` that the edge starts (stick before and after),
/// with momentum `p = M v2 - m1 xp'` and `q = M x2 - m1 xp` (`q' = p`,
/// `p' = -f`, `|f| = Fk`), and `p(0) = -m1 xp'(0-)` (held before):
/// `M dx2 = m1 dxp + p(0) s_e - int (s_e - s) f ds`. On the sawtooth's ramp
/// `V(s) - V(0) = U (1 - e^{-s/tau}) + b s` and `p(0) = -m1 n d33 b`, so the
/// ramp's terms cancel: `dx2 = (m1 n d33 U / M)(1 - e^{-s_e/tau}) + O(mu g s_e^2 / 2)`.
/// At the end `v2 = 0`: `(m1 n d33 U / M) e^{-s_e/tau} = J(s_e) tau / M <= mu g s_e tau`.
/// The slip is over once `m1 xp''` falls below `Fs` (at `tau ln(m1 n d33 U / (tau^2 Fs))`)
/// and the slider has stopped, as long again at most: `s_e <= 2 (lambda + 1) tau`.
/// Rounding: the step is a difference of positions up to `x2_max` (8 ulps),
/// and at the edge the slider's own velocity is kept to `e`, [`EDGE_ULPS`]
/// of its jump `m1 n d33 U / (M tau)`: friction (`mu g`) takes it out over
/// `e^2 / (2 mu g)`.
fn edge_bound(s: &Scenario, x2_max: f64) -> (f64, f64) {
    let (m1, total) = (s.masses.m1, s.masses.m1 + s.masses.m2);
    let lift = s.gain() * s.drive.amplitude;
    let step = m1 * lift / total;
    let tau = s.tau();
    let g = s.environment.g;
    let fs = s.friction.mu_static * total * g;
    let lambda = (m1 * lift / (tau * tau * fs)).ln();
    let slip = 2.0 * (lambda + 1.0) * tau;
    let deceleration = s.friction.mu_kinetic * g;
    let physics = deceleration * slip * (slip + tau);
    let e = EDGE_ULPS * f64::EPSILON * step / tau;
    let edge = e * e / (2.0 * deceleration) + e * slip;
    let rounding = 8.0 * f64::EPSILON * x2_max;
    (step, physics + edge + rounding)
}

/// Cycles before the edges meet a held slider. The first edge comes from
/// rest, with no ramp before it to cancel the ramp's drag after it: the
/// slider leaves it at `m1 n d33 b / M` (`b = -U f`) and slides back
/// until friction stops it, `m1 n d33 U f / (M mu g)` later.
fn startup_cycles(s: &Scenario) -> usize {
    let (m1, total) = (s.masses.m1, s.masses.m1 + s.masses.m2);
    let f = s.drive.frequency;
    let drag = m1 * s.gain() * s.drive.amplitude * f / total;
    let slide = drag / (s.friction.mu_kinetic * s.environment.g);
    1 + (slide * f).ceil() as usize
}

fn assert_edge_steps(s: &Scenario, r: &Report) -> Result<(), TestCaseError> {
    let x2_max = r
        .cycles
        .iter()
        .map(|c| c.x2_start.abs())
        .fold(0.0, f64::max)
        + r.final_state.x2.abs();
    let (step, bound) = edge_bound(s, x2_max);
    for c in &r.cycles[startup_cycles(s)..] {
        prop_close(
            c.step,
            step,
            Tol::Abs(bound),
            format_args!(
                "tau = {:e}: cycle {} steps {:e}, closed form {step:e} +- {bound:e}",
                s.tau(),
                c.index,
                c.step
            ),
        )?;
    }
    prop_assert_eq!(r.final_mode, Mode::Stick);
    prop_assert!(r.settled, "tau = {:e}: not settled", s.tau());
    Ok(())
}

#[test]
fn a_sharp_edge_steps_the_slider_by_the_impulse_closed_form() {
    // The case: tau = 1 ohm * 1 pF. It gave 0.845 um in the last
    // cycle, unsettled, in slip_forward with v2 = -2.9e-3 m/s.
    let s = sharp(1e-12);
    let r = run(&s);
    assert_edge_steps(&s, &r).unwrap();
}

#[test]
fn a_slide_through_impulses_keeps_accelerating_down_the_incline() {
    // On an incline steeper than friction (tan 0.5 > 0.3) the slider slides
    // on between edges at a = g (sin - mu cos); an edge adds the same
    // displacement to every cycle, so consecutive steps differ by a T^2
    // once the slide no longer stops (from cycle 1 on). It gave 2.44, 4.82,
    // 3.38, 3.38, 3.38 um: the velocity was reset at edges that met a slide.
    let mut s = sharp(1e-12);
    s.environment.incline = -0.5;
    s.drive.cycles = 5;
    let r = run(&s);
    let theta = 0.5f64;
    let g = s.environment.g;
    let mu = s.friction.mu_kinetic;
    let period = 1.0 / s.drive.frequency;
    let expected = g * (theta.sin() - mu * theta.cos()) * period * period;
    // Each edge keeps the slider's velocity to EDGE_ULPS of its jump
    // m1 n d33 U / (M tau): a step differs from the one before by that over T.
    let (m1, total) = (s.masses.m1, s.masses.m1 + s.masses.m2);
    let jump = m1 * s.gain() * s.drive.amplitude / (total * s.tau());
    let x2_end = r.final_state.x2.abs();
    let bound = EDGE_ULPS * f64::EPSILON * jump * period + 16.0 * f64::EPSILON * x2_end;
    for w in r.cycles[1..].windows(2) {
        let gained = w[1].step - w[0].step;
        assert_close(
            gained,
            expected,
            Tol::Abs(bound),
            format_args!(
                "cycle {}: {gained:e} more than the one before, a T^2 = {expected:e} +- {bound:e}",
                w[1].index
            ),
        );
    }
    assert_eq!(r.final_mode, Mode::SlipForward);
}

#[test]
fn an_edge_too_sharp_for_the_period_is_refused_with_the_tau_to_use() {
    // tau = 1e-25 s: the edge's velocity jump, 2.3e19 m/s, leaves the
    // slider's own velocity to a few ulps of it, 2e4 m/s (it gave 115 m a cycle).
    match stickslip::run(&sharp(1e-25)) {
        Err(e @ SimError::ExactDomain { .. }) => {
            let m = e.to_string();
            assert!(m.contains("tau = 1e-25 s"), "{m}");
            assert!(m.contains("period"), "{m}");
            assert!(m.contains("raise tau"), "{m}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

proptest! {
    #![proptest_config(common::fixed_seed())]

    /// Table 1 variants with `tau` from 1e-16 to 1e-9 s: every accepted run
    /// steps by the edge's closed form; a refusal is the exact engine's own
    /// (typed, naming tau) and only where the edge's rounding can show,
    /// below 1e-14 s for these masses and amplitudes: a slide that friction
    /// stops moves by `e^2 / (2 mu g)`, `e = EDGE_ULPS eps step / tau`, so the
    /// engine refuses only `tau < EDGE_ULPS eps sqrt(step / (2 mu g EDGE_ROUNDING))`,
    /// at most 3.5e-15 s here (step 4.9e-6 m, mu g 0.98 m/s^2).
    #[test]
    fn sharp_edges_step_by_the_closed_form_or_are_refused(
        log_tau in -16.0..-9.0f64,
        m1 in 1e-3..1e-2f64,
        m2 in 1e-3..1e-2f64,
        amplitude in 30.0..150.0f64,
        mu in 0.1..0.5f64,
    ) {
        let mut s = sharp(10f64.powf(log_tau));
        s.masses.m1 = m1;
        s.masses.m2 = m2;
        s.drive.amplitude = amplitude;
        s.friction.mu_static = mu;
        s.friction.mu_kinetic = mu;
        s.drive.cycles = 3 + startup_cycles(&s) as u64;
        match stickslip::run(&s) {
            Ok(r) => assert_edge_steps(&s, &r)?,
            Err(e @ SimError::ExactDomain { .. }) => {
                let (m1, total) = (s.masses.m1, s.masses.m1 + s.masses.m2);
                let step = m1 * s.gain() * amplitude / total;
                let a = mu * s.environment.g;
                let tau_min = EDGE_ULPS * f64::EPSILON * (step / (2.0 * a * EDGE_ROUNDING)).sqrt();
                prop_assert!(s.tau() < 1.01 * tau_min, "tau = {:e} refused: {e}", s.tau());
                prop_assert!(tau_min < 1e-14);
                prop_assert!(e.to_string().contains("tau"), "{e}");
            }
            Err(e) => prop_assert!(false, "tau = {:e}: {e}", s.tau()),
        }
    }
}

#[test]
fn a_long_period_costs_what_the_dynamics_need() {
    // The case: compliant, 1 Hz, tau = 1.8 ns, 2 cycles. The exact
    // engine walked each second in sub-steps of tau and ran out of steps
    // (1e8) after 6.4 s; 2e6 is some 20 times what the adaptive engine takes.
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.frequency = 1.0;
    s.piezo.resistance = 0.01;
    s.drive.cycles = 2;
    s.solver.max_steps = 2_000_000;
    let adaptive = |rtol: f64| {
        let mut a = s.clone();
        a.solver.rtol = rtol;
        run(&a)
    };
    let (loose, tight) = (adaptive(1e-10), adaptive(1e-12));
    let mut e = s.clone();
    e.solver.engine = EngineKind::Exact;
    let exact = run(&e);
    assert!(
        exact.stats.steps_accepted <= 5 * loose.stats.steps_accepted,
        "{} sub-steps against the adaptive engine's {} steps",
        exact.stats.steps_accepted,
        loose.stats.steps_accepted
    );
    // The adaptive error falls with rtol, so at 1e-12 it is below its
    // distance to the run at 1e-10; the exact engine's own is rounding.
    for ((x, t), l) in exact.cycles.iter().zip(&tight.cycles).zip(&loose.cycles) {
        let bound = (t.step - l.step).abs() + 8.0 * f64::EPSILON * t.x2_start.abs().max(t.step);
        assert_close(
            x.step,
            t.step,
            Tol::Abs(bound),
            format_args!(
                "cycle {}: exact {:e}, adaptive {:e} +- {bound:e}",
                x.index, x.step, t.step
            ),
        );
    }
}

proptest! {
    #![proptest_config(common::cases(32))]

    /// Compliant variants with `tau` from 1e-15 to 1e-6 s (the transient
    /// split off the stack's dynamics, and where it is not), edges ideal
    /// or ramped, level or steep: the exact engine matches the adaptive one
    /// at rtol 1e-12, whose error is below its distance to the run at 1e-10
    /// (it falls with rtol), over the run.
    #[test]
    fn compliant_runs_at_small_tau_match_the_adaptive_engine(
        log_tau in -15.0..-6.0f64,
        m1 in 1e-3..1e-2f64,
        m2 in 1e-3..1e-2f64,
        amplitude in 30.0..150.0f64,
        mu in 0.1..0.5f64,
        rise in prop::sample::select(vec![0.0, 0.05, 0.3]),
        incline in prop::sample::select(vec![0.0, 0.2, -0.5]),
    ) {
        let mut s = Scenario::table1();
        s.model = ModelKind::Compliant;
        s.piezo.resistance = 1.0;
        s.piezo.capacitance = 10f64.powf(log_tau);
        s.masses.m1 = m1;
        s.masses.m2 = m2;
        s.drive.amplitude = amplitude;
        s.friction.mu_static = mu;
        s.friction.mu_kinetic = mu;
        s.drive.rise_fraction = rise;
        s.environment.incline = incline;
        s.drive.cycles = 3;
        let adaptive = |rtol: f64| {
            let mut a = s.clone();
            a.solver.rtol = rtol;
            run(&a)
        };
        let (loose, tight) = (adaptive(1e-10), adaptive(1e-12));
        let mut e = s.clone();
        e.solver.engine = EngineKind::Exact;
        let exact = run(&e);
        let x2_max = tight.cycles.iter().map(|c| c.x2_start.abs()).fold(0.0, f64::max)
            + tight.final_state.x2.abs();
        let spread = tight
            .cycles
            .iter()
            .zip(&loose.cycles)
            .map(|(t, l)| (t.step - l.step).abs())
            .fold(0.0, f64::max);
        let bound = spread + 16.0 * f64::EPSILON * x2_max;
        for (x, t) in exact.cycles.iter().zip(&tight.cycles) {
            prop_close(x.step, t.step, Tol::Abs(bound), format_args!("tau = {:e}, cycle {}: exact {:e}, adaptive {:e} +- {bound:e}", s.tau(), x.index, x.step, t.step))?;
        }
    }
}

/// The compliant device (`tau = 1.8 ns`) at `frequency`, on the
/// exact engine, with an undamped stack: its ringing never dies, so it
/// sets the sub-step of every piece (a damped one's quiet rest is skipped).
fn slow_compliant(frequency: f64, max_steps: u64) -> Scenario {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.piezo.resistance = 0.01;
    s.piezo.damping = 0.0;
    s.drive.frequency = frequency;
    s.drive.cycles = 2;
    s.solver.engine = EngineKind::Exact;
    s.solver.max_steps = max_steps;
    s
}

#[test]
fn a_run_that_cannot_finish_is_refused_before_it_starts_with_its_cause() {
    // At 1 Hz the stick's sub-step is 2.2 us (the stack's 54 kHz mode):
    // two periods take at least 4.5e5 double sub-steps, so a budget of 3e5
    // cannot be met; it used to run it out, then say only "too many steps".
    // (The work estimate, a looser bound of 2.6e5 from the mode's
    // frequency alone, lets 3e5 through to the engine's own count.)
    match stickslip::run(&slow_compliant(1.0, 300_000)) {
        Err(e @ SimError::ExactDomain { .. }) => {
            let m = e.to_string();
            assert!(m.contains("at least"), "{m}");
            assert!(m.contains("solver.max_steps = 3e5"), "{m}");
            assert!(m.contains("frequency"), "{m}");
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[test]
fn a_run_out_of_steps_says_what_set_its_sub_step() {
    // One step short of what the run takes (just above the fewest it can
    // take, 4.5e5): it runs, and at the budget says why.
    let steps = run(&slow_compliant(1.0, 100_000_000)).stats.steps_accepted;
    match stickslip::run(&slow_compliant(1.0, steps - 1)) {
        Err(e @ SimError::ExactDomain { .. }) => {
            let m = e.to_string();
            assert!(
                m.contains(&format!("too many steps ({})", steps - 1)),
                "{m}"
            );
            assert!(m.contains("sub-steps of"), "{m}");
            assert!(m.contains("own rate"), "{m}");
        }
        other => panic!("expected the budget's error, got {other:?}"),
    }
}

/// The adaptive engine shares the breakpoint's rounding (the state crosses
/// it as `(x2, v2)`), and gave wrong steps with exit 0 where the exact
/// engine refuses: at `tau = 6e-20 s` (R = 60, C = 1e-21 .. 1e-19) 2.3306 um a
/// cycle, 0.6% above the ideal edge's `m1 n d33 U / M` = 2.3164 um. Both
/// engines now refuse that range, naming the tau to use and tau = 0.
#[test]
fn the_adaptive_engine_refuses_edges_too_sharp_for_the_breakpoint() {
    for c in [1e-17, 1e-19, 1e-20] {
        let mut s = Scenario::table1();
        s.piezo.capacitance = c;
        s.drive.cycles = 5;
        match stickslip::run(&s) {
            Err(SimError::SharpEdge { remedy, .. }) => {
                assert!(remedy.contains("piezo.resistance = 0"), "{remedy}");
            }
            other => panic!("C = {c:e}: {other:?}"),
        }
    }
    // Where the edge's rounding stays within its bound the adaptive step
    // meets the closed form within the bound derived above.
    let mut s = sharp(1e-12);
    s.solver.engine = EngineKind::Adaptive;
    s.drive.cycles = 3;
    let r = run(&s);
    let (step, bound) = edge_bound(&s, r.final_state.x2.abs());
    assert_close(
        r.steady_step,
        step,
        Tol::Abs(bound),
        format_args!("{:e} vs {step:e} (bound {bound:e})", r.steady_step),
    );
}
