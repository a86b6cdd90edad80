//! Error types of the library: bad input, and simulations that fail.

use thiserror::Error;

use crate::scenario::ScenarioError;
use crate::vocabulary::{Mode, PhysState};

/// A simulation that started but could not finish to its tolerance.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// The scenario does not validate.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Mode switches without end: too many events in too short a window.
    #[error(
        "chattering (Zeno) run: {count} mode switches within {window:e} s at t = {t:e} s, mode {mode}, state {state}"
    )]
    Zeno {
        /// Time of the last switch.
        t: f64,
        /// Switches counted in the window.
        count: usize,
        /// Length of the window in s.
        window: f64,
        /// Mode at the last switch.
        mode: Mode,
        /// State at the last switch.
        state: PhysState,
    },
    /// Mode switches too dense to follow one by one, but evenly spaced: a
    /// slider ringing on a stiff mode (a reversal every half period), not
    /// chattering.
    #[error(
        "events too dense to follow: {count} mode switches {spacing:.3e} s apart at t = {t:e} s, evenly spaced, so no chattering but a mode ringing at about pi/spacing = {omega:.3e} rad/s (a reversal every half period); to run it: a softer or more damped device (supports.k1, supports.k3, supports.c1, supports.c3, piezo.stiffness, piezo.damping), mode {mode}, state {state}",
        omega = std::f64::consts::PI / spacing
    )]
    Ringing {
        /// Time of the last switch.
        t: f64,
        /// Switches counted.
        count: usize,
        /// Their mean spacing, s.
        spacing: f64,
        /// Mode at the last switch.
        mode: Mode,
        /// State at the last switch.
        state: PhysState,
    },
    /// The step size fell below what the time resolution allows.
    #[error("step size underflow (h = {h:e} s) at t = {t:e} s, mode {mode}, state {state}")]
    StepSizeUnderflow {
        /// Time reached.
        t: f64,
        /// The step size that was too small.
        h: f64,
        /// Mode there.
        mode: Mode,
        /// State there.
        state: PhysState,
    },
    /// The run used up `solver.max_steps`.
    #[error(
        "too many steps ({steps}) at t = {t:e} s, mode {mode}, state {state}; to run it: a larger solver.max_steps, fewer drive.cycles, a larger solver.rtol, or a softer or more damped device (supports, piezo.stiffness)"
    )]
    TooManySteps {
        /// Steps taken.
        steps: u64,
        /// Time reached.
        t: f64,
        /// Mode there.
        mode: Mode,
        /// State there.
        state: PhysState,
    },
    /// The exact engine cannot carry this scenario: a range of its domain was left.
    #[error("outside the exact engine's domain: {reason}; {remedy}")]
    ExactDomain {
        /// Which range was left, with the numbers.
        reason: String,
        /// What to change.
        remedy: String,
    },
    /// An ideal edge so sharp against the period that the rounding of the
    /// velocity jump at the breakpoint shows in a step (both engines).
    #[error("edge too sharp for the breakpoint's rounding: {reason}; {remedy}")]
    SharpEdge {
        /// Which range was left, with the numbers.
        reason: String,
        /// What to change.
        remedy: String,
    },
    /// An RC transient too short for the adaptive engine's time resolution
    /// at the breakpoint that starts it (refused before the run).
    #[error("RC transient shorter than the time resolution at its breakpoint: {reason}; {remedy}")]
    TransientUnresolved {
        /// Which range was left, with the numbers.
        reason: String,
        /// What to change.
        remedy: String,
    },
    /// The drive's closed form cancels beyond the stick test's resolution:
    /// a ramp so steep against `tau` that `b tau` dwarfs the voltage.
    #[error(
        "drive too steep for the RC time constant: on the drive piece from t = {t:e} s the ramp of {slope:.3e} V/s through tau = {tau:.3e} s gives the closed form of V terms of {offset:.3e} V that cancel, leaving {rounding:.3e} N of rounding in the slider's force, over {fraction:.2e} of the smallest static limit {static_limit:.3e} N, so stick and slip cannot be told apart; to run it: a longer rise or fall (drive.rise_fraction, drive.frequency), a shorter tau (piezo.resistance, piezo.capacitance), or more friction"
    )]
    DriveRounding {
        /// Start of the piece.
        t: f64,
        /// The piece's slope of `u`, V/s.
        slope: f64,
        /// The RC time constant, s.
        tau: f64,
        /// `|b| tau`, V: the size of the terms that cancel.
        offset: f64,
        /// The force's rounding, N.
        rounding: f64,
        /// The fraction of the static limit the rounding may reach.
        fraction: f64,
        /// The smallest static limit, N.
        static_limit: f64,
    },
    /// No friction at all on a slider with dynamics of its own: its
    /// velocity zeros, the events, are decided by rounding.
    #[error(
        "no friction: the static limit is 0 N in both directions (normal force {normal_force:e} N, mu_static {mu_static:e}, mu_static_backward {mu_static_backward:e}); stick holds only at exactly zero force, and the slider, with dynamics of its own (a compliant stack or supports), slides on and settles towards rest with velocity zeros set by rounding, so the stick-slip events are undefined; to run it: a normal force (environment.g, environment.incline, friction.spring_stiffness and spring_compression) and mu_static > 0, or the rigid model without supports"
    )]
    Frictionless {
        /// `N`, N.
        normal_force: f64,
        /// Forward static coefficient.
        mu_static: f64,
        /// Backward static coefficient.
        mu_static_backward: f64,
    },
    /// The state or a guard became NaN or infinite.
    #[error("non-finite state at t = {t:e} s, mode {mode}, state {state}")]
    NonFinite {
        /// Time reached.
        t: f64,
        /// Mode there.
        mode: Mode,
        /// State there.
        state: PhysState,
    },
    /// The steps the run needs, bounded from below before it starts
    /// (`engine::budget`), exceed `solver.max_steps`: the device moves on
    /// time scales far below the drive's.
    #[error(
        "work estimate: the {engine} needs at least {steps:.3e} steps for drive.cycles = {cycles}, over solver.max_steps = {max_steps}: in every mode the device moves on a time scale of {scale:.3e} s or less ({mode} the slowest); to run it: {advice}"
    )]
    WorkEstimate {
        /// The engine (and integrator) the bound is for.
        engine: String,
        /// The lower bound on the steps.
        steps: f64,
        /// The cycles asked for.
        cycles: u64,
        /// The budget.
        max_steps: u64,
        /// The mode whose time scale is longest (it sets the bound).
        mode: Mode,
        /// That time scale, s.
        scale: f64,
        /// What would run the scenario.
        advice: String,
    },
    /// A mode moves faster than the engine can resolve at the time it is
    /// entered: its time scale is below the time resolution there.
    #[error(
        "unresolvable dynamics: mode {mode} moves on a time scale of {scale:.3e} s, which the {engine} would step by {step:.3e} s at t = {t:e} s, where it resolves no less than {resolution:.3e} s; to run it: a softer or more damped device (supports.k1, supports.k3, supports.c1, supports.c3, piezo.stiffness, piezo.damping), state {state}"
    )]
    Unresolvable {
        /// The engine.
        engine: &'static str,
        /// Time the mode was entered.
        t: f64,
        /// The mode.
        mode: Mode,
        /// Its time scale (the inverse of its spectral radius), s.
        scale: f64,
        /// The step the engine would take, s.
        step: f64,
        /// The shortest step the engine can take there, s.
        resolution: f64,
        /// State there.
        state: PhysState,
    },
}
