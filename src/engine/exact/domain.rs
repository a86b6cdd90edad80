//! What the exact engine refuses before it runs.
//!
//! At an ideal edge (a jump of `u`, `tau > 0`) the rigid slider's velocity
//! jumps by `dv = m1 n d33 |du| / (M tau)`, and the state crosses the
//! breakpoint as `(x2, v2)`: the slider's own velocity is kept only to the
//! rounding of `v2` and of the momentum `M v2 - m1 xp'` formed from it,
//! a few ulps of `dv`. That error `e` moves the slider until friction takes
//! it out, by `e^2 / (2 a)` with `a` the weakest deceleration of a slide
//! (`(Fk -+ F_ext) / M`), or, where a slide need not stop (a steep incline,
//! a load beyond friction, support springs), by up to `e T` a cycle. The
//! engine refuses a scenario where that reaches [`EDGE_ROUNDING`] of the
//! edge's own step `m1 n d33 |du| / M`.

use crate::drive::{Drive, Piece};
use crate::engine::{STEP_FLOOR_ULPS, TRANSIENT_STEP_TAUS};
use crate::error::SimError;
use crate::friction::Friction;
use crate::scenario::{ModelKind, Scenario};
use crate::vocabulary::Direction;

/// The largest share of an edge's step that its rounding may move the slider a cycle.
pub const EDGE_ROUNDING: f64 = 1e-5;

/// Ulps of the edge's velocity jump to which the slider's own velocity is
/// kept, a bound: `v2 + dv` rounds (1/2), the momentum `M v2 - m1 xp'` its
/// two products and their difference (3/2), `xp'` after the edge and `dv`
/// itself are each a few ulps (the closed form's products); 4 are seen.
pub const EDGE_ULPS: f64 = 16.0;

/// Refuses a scenario the exact engine cannot carry: a drive basis that
/// cancels ([`check_basis`]) or ideal edges too sharp ([`edge_rounding`]).
pub fn check(s: &Scenario) -> Result<(), SimError> {
    check_basis(s)?;
    match edge_rounding(s) {
        Some(e) => Err(SimError::ExactDomain {
            reason: e.reason,
            remedy: e.remedy,
        }),
        None => Ok(()),
    }
}

/// Why a scenario's ideal edges are too sharp, and what to change.
pub struct EdgeRounding {
    /// Which range was left, with the numbers.
    pub reason: String,
    /// What to change.
    pub remedy: String,
}

/// The largest rounding of the drive basis, relative to the stack
/// voltage it represents, that the engine accepts.
pub const BASIS_ROUNDING: f64 = 1e-9;

/// Refuses a scenario whose RC time constant is so far above a drive
/// piece that the exact engine's drive basis cancels: on a piece `V` is
/// `(a - b tau) + b s + gamma e^{-s/tau}` (MODEL.md), whose terms are of
/// size `|b| tau` while `V` itself stays near `a s / tau + b s^2 / (2 tau)`
/// when `tau` is long against the piece: the basis keeps `V` to
/// `eps (|a - b tau| + |gamma|)`, some `eps (tau / len)^2` of it.
pub fn check_basis(s: &Scenario) -> Result<(), SimError> {
    if s.tau() == 0.0 {
        return Ok(());
    }
    let drive = Drive::new(&s.drive, &s.piezo);
    let mut piece = drive.first_piece();
    let mut worst: Option<(f64, Piece)> = None;
    loop {
        let share = basis_rounding(&piece);
        if share > BASIS_ROUNDING && worst.is_none_or(|(w, _)| share > w) {
            worst = Some((share, piece));
        }
        match drive.next_piece(&piece) {
            Some(next) if next.period == 0 => piece = next,
            _ => break,
        }
    }
    let Some((share, piece)) = worst else {
        return Ok(());
    };
    let (tau, len) = (piece.tau, piece.duration());
    // The share grows as (tau / len)^2.
    let tau_max = tau * (BASIS_ROUNDING / share).sqrt();
    Err(SimError::ExactDomain {
        reason: format!(
            "tau = {tau:e} s is {:e} times the drive piece of {len:e} s: the exact engine's \
             drive basis (a - b tau) + b s + gamma e^(-s/tau) cancels there and keeps the \
             stack voltage only to {share:e} of itself, more than {BASIS_ROUNDING:e}",
            tau / len
        ),
        remedy: format!(
            "lower tau (piezo.resistance * piezo.capacitance) to {tau_max:e} s or less, \
             lower drive.frequency, or use solver.engine = \"adaptive\""
        ),
    })
}

/// The basis's rounding on `piece` relative to the largest `|V|` on it
/// (at its ends: `V` is monotone on a piece); 0 where `V` stays 0 or
/// `tau` is within the piece.
fn basis_rounding(piece: &Piece) -> f64 {
    // A transient that decays within the piece is split off or walked as
    // it decays; the terms cancel only while `e^{-s/tau}` is near 1.
    if piece.tau <= piece.duration() {
        return 0.0;
    }
    let alpha = piece.a - piece.b * piece.tau;
    let gamma = piece.v0 - alpha;
    let scale = alpha.abs() + gamma.abs() + (piece.b * piece.duration()).abs();
    let v = piece
        .v0
        .abs()
        .max(piece.voltage_value_local(piece.duration()).abs());
    if v == 0.0 {
        return 0.0;
    }
    f64::EPSILON * scale / v
}

/// Whether the rounding at a rigid scenario's ideal edges can move the
/// slider by more than [`EDGE_ROUNDING`] of an edge's step a cycle. Both
/// engines hand the state across a breakpoint as `(x2, v2)`, so both refuse
/// this range.
pub fn edge_rounding(s: &Scenario) -> Option<EdgeRounding> {
    let tau = s.tau();
    if s.model != ModelKind::Rigid || tau == 0.0 {
        return None;
    }
    let du = largest_edge(&Drive::new(&s.drive, &s.piezo));
    if du == 0.0 {
        return None;
    }
    let (m1, total) = (s.masses.m1, s.masses.m1 + s.masses.m2);
    let step = m1 * s.gain() * du / total;
    let jump = step / tau;
    let error = EDGE_ULPS * f64::EPSILON * jump;
    let period = 1.0 / s.drive.frequency;
    let (moved, scaling) = match stopping_deceleration(s, total) {
        Some(a) => (error * error / (2.0 * a), 2),
        None => (error * period, 1),
    };
    if moved <= EDGE_ROUNDING * step {
        return None;
    }
    // The moved distance falls as 1/tau (a slide) or 1/tau^2 (a stop).
    let ratio = moved / (EDGE_ROUNDING * step);
    let tau_min = if scaling == 2 {
        tau * ratio.sqrt()
    } else {
        tau * ratio
    };
    Some(EdgeRounding {
        reason: format!(
            "at an ideal edge the rigid slider's velocity jumps by {jump:e} m/s \
             (m1 n d33 |du| / (M tau), tau = {tau:e} s against the period {period:e} s); \
             its own velocity is kept to {error:e} m/s there, which moves it by up to \
             {moved:e} m a cycle, more than {EDGE_ROUNDING:e} of the edge's step {step:e} m"
        ),
        remedy: format!(
            "raise tau (piezo.resistance * piezo.capacitance) to {tau_min:e} s or more, \
             set it to 0 (piezo.resistance = 0: the ideal edge's limit, exactly), \
             or give the edge a finite rise (drive.rise_fraction > 0)"
        ),
    })
}

/// The largest jump of `u` at a breakpoint of one period (and from rest).
fn largest_edge(drive: &Drive) -> f64 {
    let mut prev = drive.rest_piece();
    let mut piece = drive.first_piece();
    let mut largest = 0.0f64;
    loop {
        largest = largest.max((piece.a - prev.u_end).abs());
        if piece.period > 1 {
            break largest;
        }
        match drive.next_piece(&piece) {
            Some(next) => (prev, piece) = (piece, next),
            None => break largest,
        }
    }
}

/// The weakest deceleration of a slide in either direction, if friction
/// stops every slide (no supports, whose springs can keep one going).
fn stopping_deceleration(s: &Scenario, total: f64) -> Option<f64> {
    let sp = &s.supports;
    if sp.k1 != 0.0 || sp.k3 != 0.0 || sp.c1 != 0.0 || sp.c3 != 0.0 {
        return None;
    }
    let friction = Friction::of(s);
    let env = &s.environment;
    // F_ext pushes towards -: it slows a forward slide and drives a backward one.
    let external = env.load + total * env.g * env.incline.sin();
    let forward = friction.kinetic(Direction::Forward) + external;
    let backward = friction.kinetic(Direction::Backward) - external;
    let a = forward.min(backward) / total;
    (a > 0.0).then_some(a)
}

/// Whether some RC transient of the drive is too short for the adaptive
/// engine to step through at all: a breakpoint at time `t_c` within its
/// cycle that starts a transient (`has_transient`) resolves time only to the
/// engine's step floor ([`STEP_FLOOR_ULPS`] ulp of `t_c`), and inside a
/// transient its steps are at most `TRANSIENT_STEP_TAUS`` tau`. Such a
/// scenario is refused before it runs, with the range that was left.
pub fn transient_resolution(s: &Scenario) -> Option<EdgeRounding> {
    let tau = s.tau();
    if tau == 0.0 {
        return None;
    }
    let drive = Drive::new(&s.drive, &s.piezo);
    let period = drive.period();
    // Every segment's start within its cycle (cycle 0); a segment is
    // checked where it starts a transient in cycle 0 or 1 (the first
    // cycle starts from rest, the second from the first's end).
    let mut starts: Vec<f64> = Vec::new();
    let mut worst: Option<(f64, f64)> = None;
    let mut piece = drive.first_piece();
    loop {
        if piece.period == 0 {
            starts.push(piece.t0);
        }
        let t_cycle = starts.get(piece.segment).copied().unwrap_or(0.0);
        let reach = t_cycle + piece.transient_duration().min(piece.duration());
        let floor = step_floor(reach, period);
        if has_transient(&piece)
            && TRANSIENT_STEP_TAUS * tau < floor
            && worst.is_none_or(|(f, _)| floor > f)
        {
            worst = Some((floor, t_cycle));
        }
        match drive.next_piece(&piece) {
            Some(next) if next.period <= 1 => piece = next,
            _ => break,
        }
    }
    let (floor, t_cycle) = worst?;
    Some(transient_unresolved(
        Transient { tau, period },
        t_cycle,
        floor,
        TRANSIENT_STEP_TAUS * tau,
    ))
}

/// Whether `piece` has an RC transient: `V'` and `V''` carry
/// `(b - (a - v0)/tau) e^{-s/tau}` ([`Piece::voltage_local`]), which is
/// exactly 0 only without one (no drive, or `V` already on the ramp's lag).
/// Its rounding can make `gamma = v0 - a + b tau` 0 where that is not.
pub fn has_transient(piece: &Piece) -> bool {
    piece.tau > 0.0 && piece.b != (piece.a - piece.v0) * piece.inv_tau
}

/// The adaptive engine's shortest step at time `t_cycle` within a cycle of
/// `period`: steps shorter than this many ulps of the time cannot tell
/// their ends apart (of `1e-6 T` near the cycle's start).
pub fn step_floor(t_cycle: f64, period: f64) -> f64 {
    STEP_FLOOR_ULPS * f64::EPSILON * t_cycle.abs().max(1e-6 * period)
}

/// An RC time constant and the drive period it runs in, s.
#[derive(Debug, Clone, Copy)]
pub struct Transient {
    /// `tau = R C`.
    pub tau: f64,
    /// The drive period `T`.
    pub period: f64,
}

/// Why an RC transient from a breakpoint `t_cycle` into its cycle cannot
/// be followed where time resolves to `floor` and the transient needs
/// steps of `step`, and what to change.
pub fn transient_unresolved(
    Transient { tau, period }: Transient,
    t_cycle: f64,
    floor: f64,
    step: f64,
) -> EdgeRounding {
    // The steps needed scale with tau.
    let tau_min = tau * floor / step;
    EdgeRounding {
        reason: format!(
            "the RC transient of tau = {tau:e} s (piezo.resistance * piezo.capacitance) \
             starts at a drive breakpoint {t_cycle:e} s into its cycle (period {period:e} s, \
             drive.frequency = {:e} Hz), where time resolves only to {floor:e} s \
             ({STEP_FLOOR_ULPS} ulp), and the adaptive engine needs steps of {step:e} s \
             to follow it",
            1.0 / period
        ),
        remedy: format!(
            "raise tau to {tau_min:e} s or more, set piezo.resistance = 0 (tau = 0, V = u: \
             the limit of a transient this short), raise drive.frequency (a shorter cycle \
             resolves time more finely), or use solver.engine = \"exact\""
        ),
    }
}
