//! The load-velocity curve and the stall force (`stickslip thrust`).
//!
//! Sign convention (MODEL.md §4, §5): `environment.load` pushes the slider
//! towards `-`. A load opposes the drive when it has the drive's opposite
//! sign: `+F` for a forward-driven stage, `-F` for a backward-driven one.
//! Forces here ([`Stall::force`], its bracket, [`ThrustOptions::to`]) are
//! that opposing magnitude `F >= 0`; rows carry the signed load as set.
//!
//! "Moves" means the point's steady velocity (the last cycle's step over
//! the period) is positive in the drive direction. Near the stall the
//! start-up transient grows long (Table 1: 200 cycles at 98% of the
//! stall, 900 at it), so by default every point runs until its last two steps agree
//! ([`Cycles::SettleUpTo`]); a point still unsettled at the bound is
//! decided by its last cycle and marked.

use rayon::prelude::*;

use super::bisect::{Cycles, Settled, StudyError, bisect, check_tol, settle};
use super::{Row, vary, with_direction};
use crate::friction::Friction;
use crate::scenario::{DriveDirection, Scenario};
use crate::vocabulary::Direction;

/// The varied path of every thrust row.
pub const LOAD_PATH: &str = "environment.load";

/// The options of [`thrust`].
#[derive(Debug, Clone, PartialEq)]
pub struct ThrustOptions {
    /// Relative tolerance of the stall force: the bracket ends at
    /// `hi - lo <= tol * hi`.
    pub tol: f64,
    /// Rows of the curve per direction, evenly spaced from load 0 to
    /// [`ThrustOptions::to`] (both included); at least 2.
    pub points: usize,
    /// The drive directions; empty means the scenario's own.
    pub directions: Vec<DriveDirection>,
    /// How long each point runs.
    pub cycles: Cycles,
    /// The curve's last opposing load, N; `None`: the stall bracket's upper
    /// end. Past the stall the rows show which way the load pushes the stage.
    pub to: Option<f64>,
}

impl Default for ThrustOptions {
    fn default() -> Self {
        Self {
            tol: 1e-6,
            points: 21,
            directions: Vec::new(),
            cycles: Cycles::SettleUpTo(Cycles::DEFAULT_BOUND),
            to: None,
        }
    }
}

/// Most rows of a load curve per direction (a sweep's own limit is 1e7
/// rows in all; a curve of a million points is already far past a figure).
pub const MAX_POINTS: usize = 1_000_000;

impl ThrustOptions {
    /// Checks every option before anything runs.
    pub fn check(&self) -> Result<(), StudyError> {
        check_tol(self.tol)?;
        self.cycles.check()?;
        if !(2..=MAX_POINTS).contains(&self.points) {
            return Err(StudyError::Option(format!(
                "--points {}: between 2 (load 0 and the last load) and {MAX_POINTS}",
                self.points
            )));
        }
        if let Some(to) = self.to
            && !(to.is_finite() && to > 0.0)
        {
            return Err(StudyError::Option(format!(
                "--to {to}: an opposing load magnitude > 0, N"
            )));
        }
        Ok(())
    }
}

/// Which way a point's stage moves (the sign of its steady velocity).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Towards `+`.
    Forward,
    /// Towards `-`.
    Backward,
    /// A steady velocity of exactly zero.
    Still,
}

impl Motion {
    /// The motion of a steady velocity `v`.
    pub fn of(v: f64) -> Self {
        if v > 0.0 {
            Motion::Forward
        } else if v < 0.0 {
            Motion::Backward
        } else {
            Motion::Still
        }
    }

    /// Its name: `forward`, `backward`, `still`.
    pub fn name(self) -> &'static str {
        match self {
            Motion::Forward => "forward",
            Motion::Backward => "backward",
            Motion::Still => "still",
        }
    }
}

/// One point of the load-velocity curve.
#[derive(Debug, Clone, PartialEq)]
pub struct ThrustRow {
    /// The drive direction.
    pub direction: DriveDirection,
    /// `environment.load` as set, N (signed: see the module's convention).
    pub load: f64,
    /// The steady state and the cycles run, or why the point failed.
    pub outcome: Result<Settled, String>,
}

impl ThrustRow {
    /// Which way the stage moves at this load (`None` for a failed point).
    pub fn motion(&self) -> Option<Motion> {
        self.outcome
            .as_ref()
            .ok()
            .map(|s| Motion::of(s.steady.steady_velocity))
    }

    /// The row of the CSV: the load, and with `cycles_column` the cycles run.
    pub fn to_row(&self, cycles_column: bool) -> Row {
        Settled::row(
            vec![number(self.load)],
            self.direction,
            &self.outcome,
            cycles_column,
        )
    }
}

/// The stall of one drive direction: the smallest opposing load at which
/// the steady velocity in the drive direction is no longer positive.
#[derive(Debug, Clone, PartialEq)]
pub struct Stall {
    /// The drive direction.
    pub direction: DriveDirection,
    /// The bracket's midpoint, N (opposing magnitude): within
    /// `tol * bracket.1 / 2` of every stall force the bracket holds.
    pub force: f64,
    /// `(lo, hi)`, N: the stage moves at `lo` and does not at `hi`, with
    /// `hi - lo <= tol * hi`. `(0, 0)` when it does not move unloaded.
    pub bracket: (f64, f64),
    /// The relative tolerance asked for.
    pub tol: f64,
    /// The points at the bracket's ends.
    pub at_lo: Settled,
    /// The point at the upper end.
    pub at_hi: Settled,
    /// Whether the curve's velocities in the drive direction never rise
    /// with the load (to 1e-9 relative) up to the bracket.
    pub monotone: bool,
    /// Whether a curve row below the first bracket already stood still or
    /// went backward: the stall is then the first sign change the curve
    /// shows, found between two rows, and the velocity is not monotone.
    pub earlier_sign_change: bool,
    /// Runs the bracketing and bisection took.
    pub runs: usize,
}

impl Stall {
    /// The signed `environment.load` of [`Stall::force`].
    pub fn load(&self) -> f64 {
        signed(self.direction, self.force)
    }

    /// Whether both bracket points settled.
    pub fn settled(&self) -> bool {
        self.at_lo.steady.settled && self.at_hi.steady.settled
    }
}

/// The load-velocity curves and stall forces of [`thrust`].
#[derive(Debug, Clone, PartialEq)]
pub struct Thrust {
    /// The rows, direction by direction, each in load order.
    pub rows: Vec<ThrustRow>,
    /// One stall per direction, in the order asked.
    pub stalls: Vec<Stall>,
    /// Whether the CSV has a `drive.cycles` column (points settled).
    pub cycles_column: bool,
}

impl Thrust {
    /// The CSV's varied paths.
    pub fn paths(&self) -> Vec<&'static str> {
        if self.cycles_column {
            vec![LOAD_PATH, "drive.cycles"]
        } else {
            vec![LOAD_PATH]
        }
    }
}

/// The load-velocity curve and stall force of `scenario` in each direction.
/// Directions run in parallel, and so do a curve's rows; each point is a
/// whole run of its own, so the numbers do not depend on the thread count.
///
/// ```
/// use stickslip::studies::{ThrustOptions, thrust};
/// let mut s = stickslip::Scenario::table1();
/// s.drive.cycles = 4;
/// let opts = ThrustOptions { tol: 1e-3, points: 3, ..Default::default() };
/// let t = thrust(&s, &opts)?;
/// let stall = &t.stalls[0];
/// // Table 1 stalls below the friction force mu N = 0.0215 N.
/// assert!(stall.force > 0.019 && stall.force < 0.0215, "{}", stall.force);
/// assert!(stall.bracket.1 - stall.bracket.0 <= 1e-3 * stall.bracket.1);
/// # Ok::<(), stickslip::studies::StudyError>(())
/// ```
pub fn thrust(scenario: &Scenario, opts: &ThrustOptions) -> Result<Thrust, StudyError> {
    opts.check()?;
    let directions = if opts.directions.is_empty() {
        vec![scenario.drive.direction]
    } else {
        opts.directions.clone()
    };
    let each: Vec<(Stall, Vec<ThrustRow>)> = directions
        .par_iter()
        .map(|&d| one_direction(&Ctx::new(scenario, d, opts)))
        .collect::<Result<_, _>>()?;
    let (stalls, rows): (Vec<_>, Vec<_>) = each.into_iter().unzip();
    Ok(Thrust {
        rows: rows.into_iter().flatten().collect(),
        stalls,
        cycles_column: matches!(opts.cycles, Cycles::SettleUpTo(_)),
    })
}

/// One direction's search.
struct Ctx<'a> {
    scenario: Scenario,
    direction: DriveDirection,
    opts: &'a ThrustOptions,
}

impl<'a> Ctx<'a> {
    fn new(scenario: &Scenario, direction: DriveDirection, opts: &'a ThrustOptions) -> Self {
        Self {
            scenario: with_direction(scenario, direction),
            direction,
            opts,
        }
    }

    /// The point at opposing load `force`.
    fn point(&self, force: f64) -> Result<Settled, StudyError> {
        let load = signed(self.direction, force);
        let s = vary(&self.scenario, &[(LOAD_PATH, &number(load))])?;
        settle(&s, self.opts.cycles).map_err(|source| StudyError::Run {
            at: format!("{LOAD_PATH} = {}", number(load)),
            source,
        })
    }

    /// Whether the stage moves in the drive direction at `p`.
    fn moves(&self, p: &Settled) -> bool {
        sign(self.direction) * p.steady.steady_velocity > 0.0
    }

    /// The first guess of the stall: the static limit of slip against the
    /// drive. Without supports no periodic motion survives a larger load
    /// (over a cycle the load's impulse would outweigh the friction's), so
    /// it brackets the stall at once (Table 1 stalls at 90% of it); with
    /// supports the doubling goes on from there.
    fn first_guess(&self) -> f64 {
        let against = match self.direction {
            DriveDirection::Forward => Direction::Backward,
            DriveDirection::Backward => Direction::Forward,
        };
        let f = Friction::of(&self.scenario).static_limit(against);
        if f.is_finite() && f > 0.0 { f } else { 1.0 }
    }
}

/// Doublings of the first guess before the search gives up (2^64 times
/// mu N is no load a stage meets).
const MOST_DOUBLINGS: u32 = 64;

fn one_direction(ctx: &Ctx<'_>) -> Result<(Stall, Vec<ThrustRow>), StudyError> {
    let mut runs = 0;
    let mut point = |f: f64| {
        runs += 1;
        ctx.point(f)
    };
    let unloaded = point(0.0)?;
    if !ctx.moves(&unloaded) {
        let stall = stall_at(ctx, (0.0, 0.0), (unloaded, unloaded), runs);
        let rows = curve(ctx, ctx.opts.to.unwrap_or(ctx.first_guess()));
        return Ok((finish(stall, &rows, false), rows));
    }
    let (mut lo, mut hi) = (0.0, ctx.first_guess());
    let mut doublings = 0;
    while ctx.moves(&point(hi)?) {
        doublings += 1;
        if doublings > MOST_DOUBLINGS {
            return Err(StudyError::NotFound(format!(
                "{:?} drive: the stage still moves under an opposing load of {hi:e} N: no stall found",
                ctx.direction
            )));
        }
        (lo, hi) = (hi, hi * 2.0);
    }
    let mut search = |bracket| {
        bisect(bracket, ctx.opts.tol, |f| {
            Ok::<bool, StudyError>(!ctx.moves(&point(f)?))
        })
    };
    let mut bracket = search((lo, hi))?;
    let rows = curve(ctx, ctx.opts.to.unwrap_or(bracket.1));
    // A row below the bracket that does not move: the curve found an
    // earlier sign change than the doubling did; bisect the first one.
    let earlier = first_stop_below(ctx, &rows, bracket.0);
    if let Some(pair) = earlier {
        bracket = search(pair)?;
    }
    let ends = (ctx.point(bracket.0)?, ctx.point(bracket.1)?);
    let stall = stall_at(ctx, bracket, ends, runs + 2);
    Ok((finish(stall, &rows, earlier.is_some()), rows))
}

fn stall_at(ctx: &Ctx<'_>, bracket: (f64, f64), ends: (Settled, Settled), runs: usize) -> Stall {
    Stall {
        direction: ctx.direction,
        force: bracket.0 + (bracket.1 - bracket.0) / 2.0,
        bracket,
        tol: ctx.opts.tol,
        at_lo: ends.0,
        at_hi: ends.1,
        monotone: true,
        earlier_sign_change: false,
        runs,
    }
}

/// Fills in what the curve says of the stall: monotone, earlier change.
fn finish(mut stall: Stall, rows: &[ThrustRow], earlier: bool) -> Stall {
    stall.earlier_sign_change = earlier;
    stall.monotone = !earlier && monotone(rows, stall.direction, stall.bracket.1);
    stall
}

/// The curve's rows from load 0 to opposing load `to`, run in parallel.
fn curve(ctx: &Ctx<'_>, to: f64) -> Vec<ThrustRow> {
    let n = ctx.opts.points;
    (0..n)
        .into_par_iter()
        .map(|i| {
            let force = if i + 1 == n {
                to
            } else {
                to * i as f64 / (n - 1) as f64
            };
            ThrustRow {
                direction: ctx.direction,
                load: signed(ctx.direction, force),
                outcome: ctx.point(force).map_err(|e| e.to_string()),
            }
        })
        .collect()
}

/// The first pair of neighbouring rows, both below `lo`, across which the
/// stage stops moving in the drive direction.
fn first_stop_below(ctx: &Ctx<'_>, rows: &[ThrustRow], lo: f64) -> Option<(f64, f64)> {
    let force = |r: &ThrustRow| sign(ctx.direction) * r.load;
    let stops = |r: &ThrustRow| r.outcome.as_ref().is_ok_and(|p| !ctx.moves(p));
    let i = rows.iter().position(|r| force(r) < lo && stops(r))?;
    // Row 0 is the unloaded point, which moves: i >= 1.
    Some((force(&rows[i - 1]), force(&rows[i])))
}

/// Whether the velocity in the drive direction never rises with the load
/// over the rows up to opposing load `hi` (failed rows skipped); 1e-9
/// relative of slack for rounding on a flat stretch.
fn monotone(rows: &[ThrustRow], direction: DriveDirection, hi: f64) -> bool {
    let v: Vec<f64> = rows
        .iter()
        .filter(|r| sign(direction) * r.load <= hi)
        .filter_map(|r| r.outcome.as_ref().ok())
        .map(|p| sign(direction) * p.steady.steady_velocity)
        .collect();
    v.windows(2).all(|w| w[1] <= w[0] + 1e-9 * w[0].abs())
}

/// +1 forward, -1 backward: the sign of an opposing load.
fn sign(d: DriveDirection) -> f64 {
    match d {
        DriveDirection::Forward => 1.0,
        DriveDirection::Backward => -1.0,
    }
}

/// The signed load of opposing magnitude `force` (0 as +0, so that a
/// backward row's unloaded point reads `0`, not `-0`).
fn signed(d: DriveDirection, force: f64) -> f64 {
    if force == 0.0 { 0.0 } else { sign(d) * force }
}

/// Shortest round-trip digits, as the CSV writes numbers.
pub(crate) fn number(v: f64) -> String {
    zmij::Buffer::new().format_finite(v).to_string()
}
