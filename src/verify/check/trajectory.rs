//! The invariants checked on a report's events and a trajectory's rows:
//! event order, the rigid constraint, stick, slip, momentum and energy.
//! Every bound is a rounding bound, derived in `docs/check.md`; the line
//! next to each says where its factor comes from.

use super::balance::{self, Balance, CycleSum, Mechanics, Pair, Stack, Steps};
use super::rows::{
    Physics, Walk, candidates, local_time_rounding, location_width, propagator_rounding,
};
use super::{Invariant, Line, Status, U, Worst};
use crate::drive::{Drive, Jump, Piece};
use crate::model::{Compliant, HybridModel, Rigid};
use crate::report::{Report, Trajectory, TrajectoryRow};
use crate::scenario::{EngineKind, ModelKind, Scenario};
use crate::vocabulary::{Event, Mode};

/// The adaptive engine's velocity floor, in ulps of `|v1| + |v2|`: a slip
/// from rest too slow to resolve goes on while `v2` is within it of zero,
/// of either sign.
use crate::engine::transitions::ROUNDING_ULPS as VELOCITY_FLOOR_ULPS;

/// Event times strictly increase (everything at one instant is one event:
/// `EventKind::of_transition`); the trajectory's times never decrease (two
/// rows share a time at a jump or event). A tie of absolute times is
/// broken by `(cycle, t_cycle)`, which keep full resolution in long runs.
pub(super) fn event_order(report: &Report, trajectory: &Trajectory) -> Line {
    let before = |a: &Event, b: &Event| {
        a.t < b.t || (a.t == b.t && (a.cycle, a.t_cycle) < (b.cycle, b.t_cycle))
    };
    let mut bad = report
        .events
        .windows(2)
        .filter(|w| !before(&w[0], &w[1]))
        .map(|w| w[1].t);
    let first_event = bad.next();
    let events_bad = first_event.map_or(0, |_| 1 + bad.count());
    let mut rows_bad = trajectory
        .rows
        .windows(2)
        .filter(|w| w[0].t > w[1].t || w[0].t.is_nan() || w[1].t.is_nan())
        .map(|w| w[1].t);
    let first_row = rows_bad.next();
    let rows_bad_n = first_row.map_or(0, |_| 1 + rows_bad.count());
    let failed = events_bad + rows_bad_n;
    let items =
        (report.events.len().saturating_sub(1) + trajectory.rows.len().saturating_sub(1)) as u64;
    Line {
        invariant: Invariant::EventOrder,
        status: if failed == 0 {
            Status::Ok
        } else {
            Status::Fail
        },
        residual: failed as f64,
        bound: 0.0,
        unit: "pairs out of order",
        items,
        at: first_event.or(first_row),
        note: if failed == 0 {
            String::new()
        } else {
            format!(
                "{events_bad} event pairs not strictly increasing, {rows_bad_n} row pairs decreasing"
            )
        },
    }
}

/// The lines of the trajectory's invariants.
pub(super) fn lines(scenario: &Scenario, report: &Report, trajectory: &Trajectory) -> Vec<Line> {
    let drive = Drive::new(&scenario.drive, &scenario.piezo);
    let mut ctx = Ctx::of(scenario, &drive);
    ctx.events = report.events.iter().map(|e| e.t).collect();
    ctx.exact = report.engine == EngineKind::Exact;
    let acc = match scenario.model {
        ModelKind::Rigid => scan(&Rigid::of(scenario), &ctx, &trajectory.rows),
        ModelKind::Compliant => scan(&Compliant::of(scenario), &ctx, &trajectory.rows),
    };
    acc.lines(&ctx)
}

/// What the checks need of the scenario besides the model.
struct Ctx<'a> {
    drive: &'a Drive,
    rigid: bool,
    m1: f64,
    m2: f64,
    /// `g sin(incline)`, m/s^2.
    g_along: f64,
    load: f64,
    /// No springs or dampers to ground: the momentum's rate is then
    /// constant in each slip, and its integral exact.
    free: bool,
    /// The report's event times, in order: a trajectory thinned to some
    /// cycles (`run --from --every`) has gaps with events inside, across
    /// which no pair of rows is compared.
    events: Vec<f64>,
    mech: Mechanics,
    /// How the method's interpolated rows round, `(P, Q)` of
    /// `integrators::dense_rounding`.
    dense: (f64, f64),
    /// The rows are the exact engine's (the report's `engine`).
    exact: bool,
}

impl<'a> Ctx<'a> {
    fn of(s: &Scenario, drive: &'a Drive) -> Self {
        let sup = &s.supports;
        Self {
            drive,
            rigid: s.model == ModelKind::Rigid,
            m1: s.masses.m1,
            m2: s.masses.m2,
            g_along: s.environment.g * s.environment.incline.sin(),
            load: s.environment.load,
            free: [sup.k1, sup.c1, sup.k3, sup.c3] == [0.0; 4],
            events: Vec::new(),
            mech: Mechanics::of(s),
            dense: crate::integrators::dense_rounding(s.solver.method.resolve(s.model)),
            exact: false,
        }
    }

    /// The span of the polynomials that located a row's crossing: the
    /// exact engine's sub-step, which a crossing cuts short, or the step.
    fn propagated(&self, p: &Physics, seen: &Seen) -> f64 {
        if self.exact {
            seen.step.max(p.sub_step)
        } else {
            seen.step
        }
    }

    fn total(&self) -> f64 {
        self.m1 + self.m2
    }

    fn momentum(&self, r: &TrajectoryRow) -> f64 {
        self.m1 * r.state.v1 + self.m2 * r.state.v2
    }

    /// The scale of a row's momentum's rounding: `v1`, `v2` are formed
    /// from a momentum coordinate and `v2 - v1` (`M v2 = p + m1 xp'`,
    /// `M v2 = q + m1 w`), so they round relative to both.
    fn momentum_scale(&self, r: &TrajectoryRow) -> f64 {
        let s = &r.state;
        self.m1 * s.v1.abs() + self.m2 * s.v2.abs() + self.m1 * (s.v2 - s.v1).abs()
    }
}

/// The worst items so far, per invariant.
#[derive(Default)]
struct Acc {
    rigid_x: Worst,
    rigid_v: Worst,
    stick_v: Worst,
    stick_x: Worst,
    stick_f: Worst,
    slip: Worst,
    momentum: Worst,
    energy: Worst,
    /// The balances along the model's flow, summed per cycle.
    momentum_cycles: CycleSum,
    energy_cycles: CycleSum,
}

/// One row and what the library says of it.
struct Seen {
    row: TrajectoryRow,
    /// Bound on the length of the step that produced the row: rows lie at
    /// the quarters of a step, so 4 times the time since the last earlier row.
    step: f64,
    /// Bound on the length of that step itself: `step`, but where the step
    /// ends at an event inside it (its end interpolated there) only its
    /// piece's end bounds it (a step never crosses a breakpoint).
    h: f64,
    phys: [Physics; 2],
    n: usize,
    piece: Piece,
    /// The piece the row ends: the earlier one at a breakpoint, the one
    /// the step that led here lay on.
    on: Piece,
}

impl Seen {
    /// How far the row's `xp'` may be off: the rounding of its closed
    /// form, and its rate `xp''` over the 7 u |t| by which the row's local
    /// time `t - t_piece` is rounded (at the end of a long piece `xp''`
    /// times that dwarfs the terms' rounding).
    fn xp_dot_error(&self) -> f64 {
        let of = |p: &Physics| {
            8.0 * U * p.xp_dot_terms + local_time_rounding(self.row.t) * p.xp_ddot.abs()
        };
        of(&self.phys[0]).max(of(&self.phys[1]))
    }

    /// How far the row's `xp` (its own column) may be off the `xp` its
    /// positions were formed with, as on the `rigid_position` line: the
    /// closed forms' rounding and `xp'` over the local time's 7 u |t|.
    fn xp_error(&self) -> f64 {
        let of =
            |p: &Physics| 8.0 * U * p.xp_terms + local_time_rounding(self.row.t) * p.xp_dot.abs();
        of(&self.phys[0]).max(of(&self.phys[1]))
    }

    /// The smallest ratio `residual / bound` over the pieces the row may
    /// lie on: at a breakpoint either side is the engine's.
    fn best(&self, f: impl Fn(&Physics) -> (f64, f64)) -> (f64, f64) {
        let ratio = |(r, b): (f64, f64)| if r == 0.0 { 0.0 } else { r / b };
        let a = f(&self.phys[0]);
        if self.n == 1 {
            return a;
        }
        let b = f(&self.phys[1]);
        if ratio(b) < ratio(a) { b } else { a }
    }
}

fn scan<M: Stack<N, K>, const N: usize, const K: usize>(
    model: &M,
    ctx: &Ctx<'_>,
    rows: &[TrajectoryRow],
) -> Acc {
    let mut acc = Acc::default();
    let mut walk = Walk::new(ctx.drive);
    let mut prev: Option<Seen> = None;
    // The stick segment's first row: x2 there, and its cycle.
    let mut held: Option<(f64, u64)> = None;
    let mut last_earlier = 0.0;
    let mut next_event = 0;
    let mut steps = Steps::default();
    for (i, row) in rows.iter().enumerate() {
        let pieces = walk.at(row.t);
        let (phys, n, piece) = candidates(model, pieces, row);
        // An event strictly between the previous row and this one: a gap.
        while next_event < ctx.events.len()
            && ctx.events[next_event] <= prev.as_ref().map_or(f64::NEG_INFINITY, |a| a.row.t)
        {
            next_event += 1;
        }
        if next_event < ctx.events.len() && ctx.events[next_event] < row.t {
            held = None;
            prev = None;
        }
        if let Some(a) = &prev {
            if a.row.t < row.t {
                last_earlier = a.row.t;
            }
            // An ideal jump of xp (tau = 0) moves a held slider by m1/M of
            // it (MODEL.md §4): a new stick position, not a moving stick.
            if a.row.t == row.t && n == 2 && ctx.drive.tau() == 0.0 {
                held = None;
            }
        }
        let step = 4.0 * (row.t - last_earlier);
        let h = if cut(rows, i, &pieces.0) {
            step.max(pieces.0.t1 - row.t + step)
        } else {
            step
        };
        let seen = Seen {
            step,
            h,
            row: *row,
            phys,
            n,
            piece,
            on: pieces.0,
        };
        if ctx.rigid {
            rigid(&mut acc, ctx, prev.as_ref(), &seen);
        }
        match row.mode {
            Mode::Stick => {
                let start = *held.get_or_insert((row.state.x2, seen.piece.period));
                // The initial state is given at rest, not reached by motion:
                // where Eq. 13 lets it slip at once, no friction held it.
                let given = i == 0
                    && rows
                        .get(1)
                        .is_some_and(|b| b.t == row.t && b.mode != row.mode);
                stick::<M, N, K>(&mut acc, ctx, model, &seen, start, given);
            }
            Mode::SlipForward | Mode::SlipBackward => {
                held = None;
                slip::<K>(&mut acc, ctx, &seen);
            }
        }
        if let Some(a) = &prev {
            momentum::<K>(&mut acc, ctx, a, &seen);
            energy(&mut acc, ctx, model, a, &seen);
        }
        if let Some(start) = steps.push(row, &pieces.0, rows.get(i + 1), prev.is_none()) {
            flows(&mut acc, ctx, model, &start, &seen);
        }
        prev = Some(seen);
    }
    acc
}

/// Whether the step that wrote row `i` (on piece `on`) ends at an event
/// inside it: its last row is then followed by one at the same time, not
/// at the piece's end.
fn cut(rows: &[TrajectoryRow], i: usize, on: &Piece) -> bool {
    for j in i..(i + 4).min(rows.len().saturating_sub(1)) {
        let (r, next) = (&rows[j], &rows[j + 1]);
        if next.t == r.t {
            return (r.t - on.t1).abs() > 4.0 * U * r.t.abs();
        }
        if next.mode != r.mode {
            return false;
        }
    }
    false
}

/// `x2 - x1 = xp` (the row's own `xp`) and `v2 - v1 = xp'` (the drive's).
fn rigid(acc: &mut Acc, ctx: &Ctx<'_>, prev: Option<&Seen>, seen: &Seen) {
    let r = &seen.row;
    let s = &r.state;
    let (res, bound) = seen.best(|p| {
        let d = s.x2 - s.x1;
        // x1 and x2 each carry 2 roundings (the frame's shift, x1 = x2 - xp),
        // our two subtractions 1 each, the closed form of xp <= 4 per
        // evaluation (ours and the engine's), and the engine evaluated xp at
        // its local time, which differs from t - t0 by <= 7 u |t|
        // (`local_time_rounding`).
        let bound = 2.0 * U * (s.x1.abs() + s.x2.abs())
            + U * (d.abs() + r.xp.abs())
            + 8.0 * U * p.xp_terms
            + local_time_rounding(r.t) * p.xp_dot.abs();
        ((d - r.xp).abs(), bound)
    });
    acc.rigid_x.add(res, bound, r.t);
    let jumped = prev.and_then(|a| impulse_velocity_rounding(ctx, a, seen));
    let (res, bound) = seen.best(|p| {
        let w = s.v2 - s.v1;
        // As for positions, with xp' and xp''; after an impulse, what the
        // jump carried over from the row before it (`impulse_velocity_rounding`).
        let bound = velocity_bound(r, p) + jumped.unwrap_or(0.0);
        ((w - p.xp_dot).abs(), bound)
    });
    acc.rigid_v.add(res, bound, r.t);
}

/// The bound of `|(v2 - v1) - xp'|` at a row evaluated on `p`'s piece.
fn velocity_bound(r: &TrajectoryRow, p: &Physics) -> f64 {
    let s = &r.state;
    2.0 * U * (s.v1.abs() + s.v2.abs())
        + U * ((s.v2 - s.v1).abs() + p.xp_dot.abs())
        + 8.0 * U * p.xp_dot_terms
        + local_time_rounding(r.t) * p.xp_ddot.abs()
}

/// The row after a drive impulse is not formed from `xp'` but from the
/// row before it (`Rigid::apply_jump`): `v1+ = (v2+ - d) - dxp'` with
/// `d = v2- - v1-`, so `v2+ - v1+ = d + dxp'` to `u (|d| + |v2+ - d| +
/// |v1+|)`, `d` is within its own row's bound of `xp'-`, and `dxp'` (the
/// slopes' or `du / tau`'s difference) rounds by `3u` of its terms: the
/// rounding of the velocities before the jump, 15 times those after it
/// at the start of a slow edge, stays in their difference.
fn impulse_velocity_rounding(ctx: &Ctx<'_>, a: &Seen, b: &Seen) -> Option<f64> {
    if a.row.t != b.row.t || a.on == b.piece {
        return None;
    }
    let (old, new) = (&a.on, &b.piece);
    if !ctx.drive.jump(old, new).is_impulse() {
        return None;
    }
    let before = a
        .phys
        .iter()
        .take(a.n)
        .map(|p| velocity_bound(&a.row, p))
        .fold(f64::INFINITY, f64::min);
    let (sa, sb) = (&a.row.state, &b.row.state);
    let d = sa.v2 - sa.v1;
    let jump_terms = if ctx.drive.tau() == 0.0 {
        new.gain.abs() * (new.b.abs() + old.b.abs())
    } else {
        new.gain.abs() * (new.a.abs() + old.u_end.abs()) / ctx.drive.tau()
    };
    Some(before + U * (d.abs() + (sb.v2 - d).abs() + sb.v1.abs()) + 3.0 * U * jump_terms)
}

/// In stick: `v2 = 0` exactly (both models hold the slider by setting it),
/// `x2` constant to the frame's re-basing at each cycle boundary, and the
/// held slider's non-friction force within the static limits.
fn stick<M: HybridModel<N>, const N: usize, const K: usize>(
    acc: &mut Acc,
    ctx: &Ctx<'_>,
    model: &M,
    seen: &Seen,
    (x2_start, cycle_start): (f64, u64),
    given: bool,
) {
    let r = &seen.row;
    acc.stick_v.add(r.state.v2.abs(), 0.0, r.t);
    // The shift-invariant frame re-bases positions at each cycle start: x2
    // is then rounded twice more (the new origin, the sum).
    let rebased = seen.piece.period.saturating_sub(cycle_start) as f64;
    let bound = 2.0 * U * r.state.x2.abs() * (1.0 + 2.0 * rebased);
    acc.stick_x.add((r.state.x2 - x2_start).abs(), bound, r.t);
    if given {
        return;
    }
    let friction = model.friction();
    let (fs_f, fs_b) = (
        friction.static_limit(crate::vocabulary::Direction::Forward),
        friction.static_limit(crate::vocabulary::Direction::Backward),
    );
    let (res, bound) = seen.best(|p| {
        let excess = (p.guard - fs_f).max(-p.guard - fs_b).max(0.0);
        // The stick's last row is the far side of the located bracket: the
        // force may be past the limit by its rate times the bracket's
        // width; the time's own rounding moves the drive terms; rounding.
        let w = location_width(ctx.drive, &seen.piece, r.t);
        let bound = p.guard_rate.abs() * w
            + p.guard_drive_rate.abs() * local_time_rounding(r.t)
            + p.guard_rounding
            + update_rounding::<K>(p, seen.step)
            // The exact engine's propagator and guard polynomial from the step's start.
            + propagator_rounding::<K>(p, ctx.propagated(p, seen));
        (excess, bound)
    });
    acc.stick_f.add(res, bound, r.t);
}

/// In slip, `v2` has the mode's sign, but for the last row (the far side
/// of the located crossing, by the slider's acceleration times the
/// bracket's width) and the velocity floor of a slip from rest.
fn slip<const K: usize>(acc: &mut Acc, ctx: &Ctx<'_>, seen: &Seen) {
    let r = &seen.row;
    let sign = r.mode.direction().map_or(0.0, |d| d.sign());
    let (res, bound) = seen.best(|p| {
        let wrong = (-sign * r.state.v2).max(0.0);
        let w = location_width(ctx.drive, &seen.piece, r.t);
        let floor = VELOCITY_FLOOR_ULPS * f64::EPSILON * (r.state.v1.abs() + r.state.v2.abs());
        let bound = p.guard_rate.abs() * w
            + p.guard_drive_rate.abs() * local_time_rounding(r.t)
            + floor
            + p.guard_rounding
            + update_rounding::<K>(p, seen.step)
            // The exact engine's propagator and guard polynomial from the step's start.
            + propagator_rounding::<K>(p, ctx.propagated(p, seen));
        (wrong, bound)
    });
    acc.slip.add(res, bound, r.t);
}

/// The rounding of the step that produced a row, in the guard: the
/// update over `h` of a K-term linear system rounds by `gamma_K` of its
/// terms `h |A| |z|` (an RK step's `h sum b_i k_i`, the exact engine's
/// propagator `I + A h + ...`), as the engine's guard and as the row.
fn update_rounding<const K: usize>(p: &Physics, h: f64) -> f64 {
    2.0 * K as f64 * U * h * p.rate_terms
}

/// Which pairs of consecutive rows a balance applies to: a step of one
/// slip mode (`Some(true)`), an instant (a jump, a reversal, a slip from
/// rest: `Some(false)`), or neither (a stick, where friction is the
/// unknown reaction; the hold that ends a slip).
fn pair_kind(a: &TrajectoryRow, b: &TrajectoryRow) -> Option<bool> {
    let dt = b.t - a.t;
    if dt > 0.0 && a.mode == b.mode && a.mode != Mode::Stick {
        Some(true)
    } else if dt == 0.0 && b.mode != Mode::Stick {
        Some(false)
    } else {
        None
    }
}

/// Without supports, the momentum's rate in a slip is the constant `G =
/// -load - M g sin - s Fk` (the model's own right-hand side), so between
/// two rows of one slip `p_b - p_a = G (t_b - t_a)` exactly; at an instant
/// (a drive impulse, a reversal) momentum is kept.
fn momentum<const K: usize>(acc: &mut Acc, ctx: &Ctx<'_>, a: &Seen, b: &Seen) {
    let Some(step) = pair_kind(&a.row, &b.row) else {
        return;
    };
    if step && !ctx.free {
        return;
    }
    let dt = b.row.t - a.row.t;
    let g = if step {
        a.phys[0].momentum_rate.unwrap_or(0.0)
    } else {
        0.0
    };
    let res = ((ctx.momentum(&b.row) - ctx.momentum(&a.row)) - g * dt).abs();
    // Each row's momentum: <= 4 roundings of its scale (the coordinates'
    // inverse 2, our products and sum 2), and the engine's step or dense
    // output <= 4 more; G dt: the times each carry u |t|.
    // Rigid: the row's v1 is v2 - xp', and a mode that starts at a
    // breakpoint takes xp' from the new piece while the row kept the old
    // one's: each is off by `xp_dot_error`.
    let drive = if ctx.rigid {
        ctx.m1 * (a.xp_dot_error() + b.xp_dot_error())
    } else {
        0.0
    };
    // Each row's momentum coordinate is its step's start's plus the update
    // h sum b_i k_i (k_i = G): gamma_K of h |G| each, as `update_rounding`
    // (a Tsit5 interpolant can exceed it: docs/check.md, `momentum`).
    let update = 2.0 * K as f64 * U * g.abs() * (a.step + b.step);
    let bound = 8.0 * U * (ctx.momentum_scale(&a.row) + ctx.momentum_scale(&b.row))
        + drive
        + update
        + 2.0 * U * g.abs() * (dt.abs() + a.row.t.abs() + b.row.t.abs());
    if ctx.free {
        acc.momentum.add(res, bound, b.row.t);
    } else {
        acc.momentum_cycles.add_instant(res, bound, b.row.t);
    }
}

/// The energy balance between consecutive rows: rigid without supports
/// in closed form ([`rigid_energy`]), and at an instant (rigid: the drive's
/// impulse; compliant: the energy but the stack's is kept). Otherwise the
/// balance is taken over whole steps ([`flows`]).
fn energy<M: Stack<N, K>, const N: usize, const K: usize>(
    acc: &mut Acc,
    ctx: &Ctx<'_>,
    model: &M,
    a: &Seen,
    b: &Seen,
) {
    let (ra, rb) = (&a.row, &b.row);
    let closed = if ctx.rigid && (ctx.free || ra.t == rb.t) {
        rigid_energy(ctx, model, a, b)
    } else if ra.t == rb.t && pair_kind(ra, rb) == Some(false) {
        // Rows at a breakpoint lie on both pieces; their generator value
        // says which side of a jump each was written on.
        let jump = if a.on == b.piece || ra.u == rb.u {
            Jump::default()
        } else {
            ctx.drive.jump(&a.on, &b.piece)
        };
        let c = balance::instant(model, &ctx.mech, (&a.on, ra), (&b.piece, rb), &jump);
        Some((c.residual, c.bound))
    } else {
        None
    };
    if let Some((res, bound)) = closed {
        if ctx.rigid && ctx.free {
            acc.energy.add(res, bound, rb.t);
        } else {
            acc.energy_cycles.add_instant(res, bound, rb.t);
        }
    }
}

/// The balances whose rates depend on the state, over one whole step
/// from `start` to `end` along the model's flow (`balance::closure`):
/// momentum in slip with supports, energy but rigid without supports.
fn flows<M: Stack<N, K>, const N: usize, const K: usize>(
    acc: &mut Acc,
    ctx: &Ctx<'_>,
    model: &M,
    start: &TrajectoryRow,
    end: &Seen,
) {
    let pair = Pair {
        mech: &ctx.mech,
        piece: &end.on,
        a: start,
        b: &end.row,
    };
    let slip = start.mode != Mode::Stick;
    let cycle = end.on.period;
    if !ctx.free
        && slip
        && let Some(c) = balance::closure(model, Balance::Momentum, &pair)
    {
        acc.momentum_cycles
            .add_step(cycle, c.residual, c.bound, end.row.t);
    }
    if !(ctx.rigid && ctx.free)
        && let Some(c) = balance::closure(model, Balance::Energy, &pair)
    {
        acc.energy_cycles
            .add_step(cycle, c.residual, c.bound, end.row.t);
    }
}

/// Rigid, without supports: the kinetic energy changes by the work of
/// friction, load, weight and the stack, whose force follows from `m1`'s
/// motion, `P = -m1 (a1 + g sin)`, a drive term in each mode, so that its
/// work `int P xp' dt` is a closed form (`docs/check.md`).
fn rigid_energy<M: HybridModel<N>, const N: usize>(
    ctx: &Ctx<'_>,
    model: &M,
    a: &Seen,
    b: &Seen,
) -> Option<(f64, f64)> {
    let (ra, rb) = (&a.row, &b.row);
    let (sa, sb) = (&ra.state, &rb.state);
    let dt = rb.t - ra.t;
    let m = ctx.total();
    let mu = ctx.m1 * ctx.m2 / m;
    let ke = |r: &TrajectoryRow| {
        0.5 * (ctx.m1 * r.state.v1 * r.state.v1 + ctx.m2 * r.state.v2 * r.state.v2)
    };
    // xp' = v2 - v1 by the rigid constraint (checked on its own line).
    let w2 = |r: &TrajectoryRow| (r.state.v2 - r.state.v1).powi(2);
    let (dx1, dx2, dxp) = (sb.x1 - sa.x1, sb.x2 - sa.x2, rb.xp - ra.xp);
    let d_w2 = w2(rb) - w2(ra);
    let mut g = 0.0;
    let works: [f64; 4] = if dt == 0.0 {
        // An instant: a drive impulse (xp' jumps, xp does not) or a
        // reversal. An ideal jump of xp (tau = 0) moves the slider at
        // infinite speed, whose friction work the model leaves open.
        if b.row.mode == Mode::Stick || dx1 != 0.0 || dx2 != 0.0 {
            return None;
        }
        [0.5 * mu * d_w2, 0.0, 0.0, 0.0]
    } else if ra.mode != rb.mode {
        return None;
    } else if let Some(dir) = ra.mode.direction() {
        // Slip: a2 = (G + m1 xp'') / M, a1 = a2 - xp'', so
        // P = -m1 G / M + mu xp'' - m1 g sin.
        g = a.phys[0].momentum_rate.unwrap_or(0.0);
        let fk = model.friction().kinetic(dir);
        [
            (-ctx.m1 * g / m - ctx.m1 * ctx.g_along) * dxp + 0.5 * mu * d_w2,
            -dir.sign() * fk * dx2,
            -ctx.load * dx2,
            -ctx.g_along * (ctx.m1 * dx1 + ctx.m2 * dx2),
        ]
    } else {
        // Stick: a1 = -xp'', P = m1 xp'' - m1 g sin; friction does no work.
        [
            0.5 * ctx.m1 * d_w2 - ctx.m1 * ctx.g_along * dxp,
            0.0,
            0.0,
            -ctx.g_along * ctx.m1 * dx1,
        ]
    };
    let res = ((ke(rb) - ke(ra)) - works.iter().sum::<f64>()).abs();
    // Kinetic energies: each velocity rounds relative to |v1| + |v2| +
    // |v2 - v1| (the coordinates' inverse), so an energy by 2 u m v of it,
    // <= 4 roundings each with our products; the works' terms <= 4 each;
    // the positions carry u |x| times the forces; the times u |t| times
    // the power G v.
    let sv =
        |r: &TrajectoryRow| r.state.v1.abs() + r.state.v2.abs() + (r.state.v2 - r.state.v1).abs();
    let ke_scale = m * (sv(ra).powi(2) + sv(rb).powi(2));
    let forces = g.abs()
        + model
            .friction()
            .kinetic(crate::vocabulary::Direction::Forward)
        + model
            .friction()
            .kinetic(crate::vocabulary::Direction::Backward)
        + ctx.load.abs()
        + m * ctx.g_along.abs();
    let positions =
        sa.x1.abs() + sb.x1.abs() + sa.x2.abs() + sb.x2.abs() + ra.xp.abs() + rb.xp.abs();
    let work_scale: f64 = works.iter().map(|w| w.abs()).sum::<f64>() + mu * (w2(ra) + w2(rb));
    // The rows' v1 = v2 - xp' with xp' of either piece at a breakpoint (as
    // for the momentum): m1 |v1| times its rounding.
    let drive = ctx.m1 * (sa.v1.abs() * a.xp_dot_error() + sb.v1.abs() * b.xp_dot_error());
    // In slip a row inside a step is the dense output of q = M x_cm, whose
    // coefficients h sum w_i p_i round relative to h |p|, not to q: at s =
    // tau/h, dq <= u tau (P |p0| + Q |G| h) (docs/check.md).
    let (cp, cq) = ctx.dense;
    let dense = |s: &Seen| {
        let p0 = ctx.momentum(&s.row).abs() + g.abs() * s.step;
        U * s.step * (cp * p0 + cq * g.abs() * s.h)
    };
    let bound = 8.0 * U * (ke_scale + work_scale)
        + drive
        + 2.0 * U * forces * positions
        + 2.0 * U * g.abs() * (sv(ra) + sv(rb)) * (ra.t.abs() + rb.t.abs())
        + g.abs() / m * (dense(a) + dense(b))
        // The works take dxp from the rows' xp, their positions the engine's.
        + ctx.m1 * (g.abs() / m + ctx.g_along.abs()) * (a.xp_error() + b.xp_error());
    Some((res, bound))
}

impl Acc {
    fn lines(self, ctx: &Ctx<'_>) -> Vec<Line> {
        let mut out = Vec::new();
        if ctx.rigid {
            out.push(self.rigid_x.line(Invariant::RigidPosition, "m", "points"));
            out.push(self.rigid_v.line(Invariant::RigidVelocity, "m/s", "points"));
        } else {
            for (inv, unit) in [
                (Invariant::RigidPosition, "m"),
                (Invariant::RigidVelocity, "m/s"),
            ] {
                out.push(Line::skipped(
                    inv,
                    unit,
                    "compliant model: the stack is a spring, not a constraint",
                ));
            }
        }
        out.push(
            self.stick_v
                .line(Invariant::StickVelocity, "m/s", "stick points"),
        );
        out.push(
            self.stick_x
                .line(Invariant::StickPosition, "m", "stick points"),
        );
        out.push(
            self.stick_f
                .line(Invariant::StickForce, "N", "stick points"),
        );
        out.push(self.slip.line(Invariant::SlipSign, "m/s", "slip points"));
        out.push(if ctx.free {
            self.momentum.line(Invariant::Momentum, "N s", "pairs")
        } else {
            self.momentum_cycles.line(Invariant::Momentum, "N s")
        });
        out.push(if ctx.rigid && ctx.free {
            self.energy.line(Invariant::Energy, "J", "pairs")
        } else {
            self.energy_cycles.line(Invariant::Energy, "J")
        });
        out
    }
}
