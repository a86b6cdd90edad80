//! The checks that need another run: the adaptive and exact engines agree
//! within what `rtol` implies, and a backward run mirrors the forward one.
//!
//! The `rtol` budget of cycle `i` (`docs/check.md`): the controller keeps
//! each step's local error within `atol + rtol |y|` per coordinate (in the
//! model's error scale); with `n_i` steps in the cycle, and assuming the
//! modes' flows do not amplify errors over one cycle (damped linear modes,
//! whose position error from a velocity error grows at most by the time,
//! <= T), the cycle's errors are at most `E_v = n_i (atol + rtol V_i)` in
//! velocities and `E_x = n_i (atol + rtol X_i) + T E_v` in positions.

use super::rows::{Checked, Walk, location_width, physics};
use super::{Invariant, Line, U, Worst};
use crate::drive::Drive;
use crate::model::{Compliant, Rigid};
use crate::report::{Report, Trajectory, TrajectoryRow};
use crate::scenario::{DriveDirection, EngineKind, EventLocation, ModelKind, Scenario, Shape};
use crate::verify::{CompareTol, compare};
use crate::vocabulary::{EventKind, Mode};

/// A cycle's error budget.
#[derive(Debug, Clone, Copy, Default)]
struct Budget {
    /// Velocities, m/s.
    e_v: f64,
    /// Positions (and the step), m.
    e_x: f64,
}

/// Per cycle, the `rtol` budget of the adaptive run whose trajectory is
/// `traj`. Each step leaves 4 rows (3 interior points and its end), so a
/// cycle's rows over 4, rounded up, bound its steps (events add rows, so
/// this overcounts by their number).
fn budgets(scenario: &Scenario, report: &Report, traj: &Trajectory) -> Vec<Budget> {
    let drive = Drive::new(&scenario.drive, &scenario.piezo);
    let (rtol, atol) = (scenario.solver.rtol, scenario.solver.atol);
    let sup = &scenario.supports;
    let shift_invariant = sup.k1 == 0.0 && sup.k3 == 0.0;
    let mut out = Vec::with_capacity(report.cycles.len());
    let mut rows = traj.rows.iter().peekable();
    for (i, cycle) in report.cycles.iter().enumerate() {
        let end = drive.cycle_start(i as u64 + 1);
        let origin = if shift_invariant { cycle.x2_start } else { 0.0 };
        let (mut count, mut x, mut v) = (0u64, 0.0f64, 0.0f64);
        while let Some(r) = rows.next_if(|r| r.t <= end) {
            count += 1;
            let s = &r.state;
            x = x.max((s.x1 - origin).abs() + (s.x2 - origin).abs() + r.xp.abs());
            v = v.max(s.v1.abs() + s.v2.abs());
        }
        let n = count.div_ceil(4).max(1) as f64;
        let e_v = n * (atol + rtol * v);
        let e_x = n * (atol + rtol * x) + drive.period() * e_v;
        out.push(Budget { e_v, e_x });
    }
    out
}

/// The other engine's run, or why there is none.
fn other_engine(scenario: &Scenario) -> Result<(Scenario, Report, Trajectory), String> {
    let mut other = scenario.clone();
    other.solver.engine = match scenario.solver.engine {
        EngineKind::Adaptive => EngineKind::Exact,
        EngineKind::Exact => EngineKind::Adaptive,
    };
    // The exact engine locates crossings by proof: the strategy is the
    // adaptive run's, and refused with the exact engine.
    other.solver.events = EventLocation::Sampled;
    let name = match other.solver.engine {
        EngineKind::Exact => "exact",
        EngineKind::Adaptive => "adaptive",
    };
    match crate::run_with_trajectory(&other) {
        Ok((r, t)) => Ok((other, r, t)),
        Err(e) => Err(format!("the {name} engine refuses it: {e}")),
    }
}

/// The two lines of the engines' agreement: event times and cycle steps.
pub(super) fn engines(scenario: &Scenario, report: &Report, traj: &Trajectory) -> Vec<Line> {
    let (other, other_report, other_traj) = match other_engine(scenario) {
        Ok(run) => run,
        Err(why) => {
            return vec![
                Line::skipped(Invariant::EnginesEvents, "s", why.clone()),
                Line::skipped(Invariant::EnginesSteps, "m", why),
            ];
        }
    };
    let ((adaptive, a_traj, a_scenario), exact) = match scenario.solver.engine {
        EngineKind::Adaptive => ((report, traj, scenario), &other_report),
        EngineKind::Exact => ((&other_report, &other_traj, &other), report),
    };
    let budget = budgets(a_scenario, adaptive, a_traj);
    vec![
        event_agreement(scenario, exact, adaptive, &budget),
        step_agreement(exact, adaptive, &budget),
    ]
}

/// Per event of the exact run, how far the adaptive one's may be: the
/// guard's error over its rate, plus both engines' location widths. An
/// impulse is at a drive breakpoint, the same float in both.
fn event_bounds(scenario: &Scenario, exact: &Report, budget: &[Budget]) -> Vec<f64> {
    match scenario.model {
        ModelKind::Rigid => event_bounds_of(&Rigid::of(scenario), scenario, exact, budget),
        ModelKind::Compliant => event_bounds_of(&Compliant::of(scenario), scenario, exact, budget),
    }
}

fn event_bounds_of<M: Checked<N, K>, const N: usize, const K: usize>(
    model: &M,
    scenario: &Scenario,
    exact: &Report,
    budget: &[Budget],
) -> Vec<f64> {
    let drive = Drive::new(&scenario.drive, &scenario.piezo);
    let mut walk = Walk::new(&drive);
    let start = scenario
        .initial
        .as_ref()
        .and_then(|i| Mode::of_velocity(i.v2))
        .unwrap_or(Mode::Stick);
    let mut before = start;
    let mut out = Vec::with_capacity(exact.events.len());
    // A step's error is not forgotten at a cycle's end: a slip that spans
    // cycles carries every step's since its start. Only the rigid stick
    // sets the velocities exactly (`v2 = 0`, `v1 = -xp'`), and positions
    // enter no guard without support springs: there the errors restart at
    // each stick; otherwise they are summed from the run's start.
    let sup = &scenario.supports;
    let resets = scenario.model == ModelKind::Rigid && sup.k1 == 0.0 && sup.k3 == 0.0;
    let mut carried = Carried::default();
    for e in &exact.events {
        let cycle = e.cycle as usize;
        carried.through(budget, cycle, drive.period());
        let (first, second) = walk.at(e.t);
        let piece = second.unwrap_or(first);
        let widths = 2.0 * location_width(&drive, &piece, e.t) + 2.0 * U * e.t.abs();
        let bound = if e.kind == EventKind::Impulse {
            widths
        } else {
            let row = TrajectoryRow {
                t: e.t,
                u: 0.0,
                v: 0.0,
                xp: 0.0,
                mode: before,
                state: crate::vocabulary::PhysState {
                    x1: e.x1,
                    v1: e.v1,
                    x2: e.x2,
                    v2: e.v2,
                },
            };
            let p = physics(model, &piece, &row);
            p.guard_gradient * carried.e_x.max(carried.e_v) / p.guard_rate.abs() + widths
        };
        out.push(bound);
        if resets && e.mode == Mode::Stick {
            carried = Carried::default();
            carried.through(budget, cycle, drive.period());
        }
        before = e.mode;
    }
    out
}

/// The errors a state carries: the budgets of the cycles since the errors
/// last restarted, each cycle's velocity error carried on unamplified and
/// turned into position error over every later cycle's `T`.
#[derive(Default)]
struct Carried {
    /// The next cycle to add.
    next: usize,
    e_v: f64,
    e_x: f64,
}

impl Carried {
    /// Adds the cycles up to `cycle` (the last budget for cycles past it).
    fn through(&mut self, budget: &[Budget], cycle: usize, period: f64) {
        while self.next <= cycle {
            let b = budget
                .get(self.next)
                .or(budget.last())
                .copied()
                .unwrap_or_default();
            // The cycle's own: its steps' velocity errors, and position errors
            // (`E_x` less the `T E_v` it adds for its own velocity errors).
            self.e_v += b.e_v;
            // Every velocity error so far moves positions over this cycle's `T`.
            self.e_x += b.e_x - period * b.e_v + period * self.e_v;
            self.next += 1;
        }
    }
}

/// Per event of `report`, half its gap to the nearest event of its kind
/// before or after it, at most a quarter period: within it the greedy
/// in-order match cannot pair it with a neighbour's counterpart.
fn local_event_tols(report: &Report) -> Vec<f64> {
    let events = &report.events;
    let mut tol = vec![report.period / 4.0; events.len()];
    let mut last: std::collections::HashMap<EventKind, usize> = Default::default();
    for (k, e) in events.iter().enumerate() {
        if let Some(j) = last.insert(e.kind, k) {
            let half = (e.t - events[j].t) / 2.0;
            tol[k] = tol[k].min(half);
            tol[j] = tol[j].min(half);
        }
    }
    tol
}

/// Every event matched, each within its bound.
fn event_agreement(
    scenario: &Scenario,
    exact: &Report,
    adaptive: &Report,
    budget: &[Budget],
) -> Line {
    let bounds = event_bounds(scenario, exact, budget);
    // Matched within the widest bound, but never so wide that one missed
    // event shifts the pairing of those after it: an event with a guard
    // rate near 0 has a bound of seconds (seen: 12 missed, the rest paired
    // 5.6e-3 s apart). Each event's bound is capped by half its gaps to
    // its neighbours of one kind; a global cap, the smallest gap of the
    // run, failed runs whose two events 5e-10 s apart at t = 0 cut the
    // tolerance below the engines' 2.7e-10 s elsewhere.
    let widest = bounds
        .iter()
        .zip(local_event_tols(exact))
        .map(|(b, cap)| b.min(cap))
        .filter(|b| b.is_finite())
        .fold(0.0, f64::max);
    let tol = CompareTol {
        event_tol: widest,
        step_rtol: f64::INFINITY,
        ..CompareTol::default()
    };
    let c = compare(exact, adaptive, &tol);
    let mut worst = Worst::default();
    let mut k = 0;
    for m in &c.matched {
        while k < exact.events.len() && exact.events[k].t != m.t_reference {
            k += 1;
        }
        let bound = bounds.get(k).copied().unwrap_or(0.0);
        worst.add((m.t_candidate - m.t_reference).abs(), bound, m.t_reference);
    }
    let mut line = worst.line(Invariant::EnginesEvents, "s", "events");
    if !c.missed.is_empty() || !c.extra.is_empty() {
        line.status = super::Status::Fail;
        let first = c
            .missed
            .iter()
            .chain(&c.extra)
            .map(|e| e.t)
            .fold(f64::INFINITY, f64::min);
        line.note = format!(
            "{} events of the exact run missed, {} extra in the adaptive one (first at t = {first:e} s)",
            c.missed.len(),
            c.extra.len()
        );
    }
    line
}

/// Every cycle's step within the cycle's position budget.
fn step_agreement(exact: &Report, adaptive: &Report, budget: &[Budget]) -> Line {
    let mut worst = Worst::default();
    for ((e, a), b) in exact.cycles.iter().zip(&adaptive.cycles).zip(budget) {
        // The step is a difference of positions each rounded to u of its size.
        let rounding = 4.0 * U * (e.x2_start.abs() + (e.x2_start + e.step).abs());
        worst.add((a.step - e.step).abs(), b.e_x + rounding, e.t_start);
    }
    let mut line = worst.line(Invariant::EnginesSteps, "m", "cycles");
    if exact.cycles.len() != adaptive.cycles.len() {
        line.status = super::Status::Fail;
        line.note = format!(
            "{} cycles in the exact run, {} in the adaptive one",
            exact.cycles.len(),
            adaptive.cycles.len()
        );
    }
    line
}

/// A run's last step and how far it may be from the periodic one: its
/// `rtol` budget, and the transient left. The last change of the step
/// within the budget is the budget's noise; beyond it, the transient is
/// taken as geometric, `d_n = rho d_{n-1}` with the ratio of the last two
/// changes, so that `d_n rho / (1 - rho)` remains; a ratio of 1 or more is
/// no steady state yet.
fn steady_part(s: &Scenario, r: &Report, t: &Trajectory) -> Result<(f64, f64), String> {
    let n = r.cycles.len();
    if n < 3 {
        return Err("fewer than 3 cycles: no transient to bound".into());
    }
    let step = |k: usize| r.cycles[k].step;
    let budget = budgets(s, r, t)[n - 1];
    let (d1, d0) = (step(n - 1) - step(n - 2), step(n - 2) - step(n - 3));
    let rounding = 4.0 * U * (r.cycles[n - 1].x2_start.abs() + r.final_state.x2.abs());
    let transient = if d1.abs() <= budget.e_x + rounding {
        d1.abs()
    } else {
        let rho = (d1 / d0).abs();
        if !r.settled || rho.is_nan() || rho >= 1.0 {
            return Err(format!(
                "not settled in {n} cycles (the last step changed by {d1:e} m): run more cycles"
            ));
        }
        d1.abs() * rho / (1.0 - rho)
    };
    Ok((step(n - 1), budget.e_x + transient + rounding))
}

/// Why a scenario's backward run is not its forward run's mirror, if it is not.
fn asymmetry(s: &Scenario) -> Option<&'static str> {
    let f = &s.friction;
    let sym = |b: Option<f64>, a: f64| b.is_none_or(|b| b == a);
    if !sym(f.mu_static_backward, f.mu_static) || !sym(f.mu_kinetic_backward, f.mu_kinetic) {
        return Some("asymmetric friction");
    }
    if s.environment.load != 0.0 {
        return Some("a load pushes one way");
    }
    if s.environment.incline != 0.0 {
        return Some("an incline pulls one way");
    }
    if s.supports.k1 != 0.0 || s.supports.k3 != 0.0 {
        return Some("support springs: the mirror's offset by the stroke is not a symmetry");
    }
    if s.drive.shape != Shape::Sawtooth {
        return Some("only the sawtooth's backward drive is its forward one's mirror");
    }
    if s.initial.is_some() {
        return Some("an initial state is not mirrored");
    }
    None
}

/// The backward run's steady step is minus the forward one's: in the
/// periodic state `u_b(t) = U - u_f(t + r T)`, so with symmetric friction
/// and no force of one sign the motion is mirrored. Bound: both runs'
/// last-cycle budgets, plus each run's distance from its periodic state
/// ([`steady_part`]).
pub(super) fn mirror(scenario: &Scenario, report: &Report, traj: &Trajectory) -> Line {
    if let Some(why) = asymmetry(scenario) {
        return Line::skipped(Invariant::Mirror, "m", why);
    }
    let other = crate::studies::with_direction(
        scenario,
        match scenario.drive.direction {
            DriveDirection::Forward => DriveDirection::Backward,
            DriveDirection::Backward => DriveDirection::Forward,
        },
    );
    let (o_report, o_traj) = match crate::run_with_trajectory(&other) {
        Ok(run) => run,
        Err(e) => {
            return Line::skipped(
                Invariant::Mirror,
                "m",
                format!("the mirrored run fails: {e}"),
            );
        }
    };
    let (a, ba) = match steady_part(scenario, report, traj) {
        Ok(p) => p,
        Err(why) => return Line::skipped(Invariant::Mirror, "m", why),
    };
    let (b, bb) = match steady_part(&other, &o_report, &o_traj) {
        Ok(p) => p,
        Err(why) => return Line::skipped(Invariant::Mirror, "m (mirrored run)", why),
    };
    let mut worst = Worst::default();
    worst.add(
        (a + b).abs(),
        ba + bb,
        report.period * report.cycles.len() as f64,
    );
    worst.line(Invariant::Mirror, "m", "steady steps")
}
