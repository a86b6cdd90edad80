//! The trajectory: `t, u, V, xp, x1, x2, v1, v2, mode` (MODEL.md §7), in
//! memory ([`Trajectory`]) or written as it comes ([`TrajectoryWriter`]).

use std::io::{self, Write};

use crate::drive::Piece;
use crate::engine::{CycleBoundary, Observer};
use crate::vocabulary::{Mode, PhysState};

/// Dense-output points recorded inside each integrator step. Inside the RC
/// transient steps are at most 2 tau, so slips get a point every tau/2.
pub const INTERIOR_POINTS: usize = 3;

/// The CSV header of a trajectory.
pub const CSV_HEADER: &str = "t,u,V,xp,x1,x2,v1,v2,mode\n";

/// One row of the trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    /// Time, s.
    pub t: f64,
    /// Generator voltage, V.
    pub u: f64,
    /// Stack voltage, V.
    pub v: f64,
    /// Free elongation, m.
    pub xp: f64,
    /// Mode at this point.
    pub mode: Mode,
    /// Positions and velocities.
    pub state: PhysState,
}

impl TrajectoryRow {
    /// The row at `t` on `piece`.
    pub fn at(t: f64, piece: &Piece, mode: Mode, x: &PhysState) -> Self {
        let (v, _, _) = piece.voltage(t);
        Self {
            t,
            u: piece.generator(t),
            v,
            xp: piece.gain * v,
            mode,
            state: *x,
        }
    }

    /// The row as a CSV line. Numbers are printed in Rust's shortest
    /// round-trip form, so they read back to the same bits.
    pub fn write_csv<W: Write + ?Sized>(&self, w: &mut W) -> io::Result<()> {
        let s = &self.state;
        writeln!(
            w,
            "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}",
            self.t, self.u, self.v, self.xp, s.x1, s.x2, s.v1, s.v2, self.mode
        )
    }
}

/// The times of a step's interior points.
fn interior_times(t0: f64, t1: f64) -> impl Iterator<Item = f64> {
    (1..=INTERIOR_POINTS).map(move |i| t0 + (t1 - t0) * (i as f64 / (INTERIOR_POINTS + 1) as f64))
}

/// Collects the trajectory: every step's end, interior points, and both
/// sides of every event and jump (two rows at the same `t`).
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// Rows in time order.
    pub rows: Vec<TrajectoryRow>,
}

impl Observer for Trajectory {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        self.rows.push(TrajectoryRow::at(t, piece, mode, x));
    }

    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        for t in interior_times(t0, t1) {
            self.record(t, piece, mode, &dense(t));
        }
    }
}

impl Trajectory {
    /// CSV text with a header (see [`TrajectoryRow::write_csv`]).
    pub fn to_csv(&self) -> String {
        let mut out = Vec::with_capacity(self.rows.len() * 160 + 64);
        out.extend_from_slice(CSV_HEADER.as_bytes());
        for r in &self.rows {
            // Writing to a Vec cannot fail.
            let _ = r.write_csv(&mut out);
        }
        String::from_utf8(out).unwrap_or_default()
    }
}

/// A [`Trajectory`] held in memory up to `max_rows` rows: past them it
/// frees what it held and stops recording (the run goes on unobserved, as
/// fast as without a trajectory), keeping where the cap was reached. For
/// callers that need the whole dense trajectory at once (`check`, the
/// Python package) and must not hold gigabytes; a long run streams it
/// instead ([`TrajectoryWriter`]).
///
/// ```
/// use stickslip::{CappedTrajectory, Scenario};
///
/// let mut capped = CappedTrajectory::new(1_000);
/// stickslip::run_observed(&Scenario::table1(), &mut capped).unwrap();
/// assert!(capped.full_at().is_some(), "10 cycles write more than 1000 rows");
/// assert!(capped.into_trajectory().is_none());
/// ```
#[derive(Debug)]
pub struct CappedTrajectory {
    trajectory: Trajectory,
    max_rows: usize,
    full_at: Option<f64>,
}

impl CappedTrajectory {
    /// Holds at most `max_rows` rows.
    pub fn new(max_rows: usize) -> Self {
        Self {
            trajectory: Trajectory::default(),
            max_rows,
            full_at: None,
        }
    }

    /// The time of the first row past the cap, once there is one, s.
    pub fn full_at(&self) -> Option<f64> {
        self.full_at
    }

    /// The whole run's trajectory, or `None` where it outgrew the cap.
    pub fn into_trajectory(self) -> Option<Trajectory> {
        self.full_at.is_none().then_some(self.trajectory)
    }

    /// Past the cap: note when, and free the rows (none are returned).
    fn check_room(&mut self) {
        if let Some(row) = self.trajectory.rows.get(self.max_rows) {
            self.full_at = Some(row.t);
            self.trajectory.rows = Vec::new();
        }
    }
}

impl Observer for CappedTrajectory {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        if self.full_at.is_none() {
            self.trajectory.record(t, piece, mode, x);
            self.check_room();
        }
    }

    fn is_recording(&self) -> bool {
        self.full_at.is_none()
    }

    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        if self.full_at.is_none() {
            self.trajectory.step(piece, mode, t0, t1, dense);
            self.check_room();
        }
    }
}

/// Which cycles a written trajectory keeps: cycle `i` (`t_i <= t <=
/// t_{i+1}`) when `from <= i < to` and `i - from` is a multiple of `every`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// First cycle kept.
    pub from: u64,
    /// First cycle past the window (`u64::MAX`: to the end).
    pub to: u64,
    /// One cycle in this many is kept (at least 1).
    pub every: u64,
}

impl Default for Window {
    fn default() -> Self {
        Self {
            from: 0,
            to: u64::MAX,
            every: 1,
        }
    }
}

impl Window {
    /// Whether cycle `i` is kept.
    pub fn keeps(&self, i: u64) -> bool {
        i >= self.from && i < self.to && (i - self.from).is_multiple_of(self.every.max(1))
    }
}

/// Writes the trajectory as CSV as the run goes, the cycles of a
/// [`Window`] only (outside it the engines compute no dense output). The
/// first write error stops the writing and is returned by `finish`.
pub struct TrajectoryWriter<W: Write> {
    out: W,
    window: Window,
    /// The cycle the run is in (boundaries seen less one); `None` before the first.
    cycle: Option<u64>,
    keeping: bool,
    error: Option<io::Error>,
}

impl<W: Write> TrajectoryWriter<W> {
    /// Starts the trajectory on `out` (the header is written at once).
    pub fn new(mut out: W, window: Window) -> io::Result<Self> {
        out.write_all(CSV_HEADER.as_bytes())?;
        Ok(Self {
            out,
            window,
            cycle: None,
            keeping: false,
            error: None,
        })
    }

    /// The written output, or the first write error.
    pub fn finish(mut self) -> io::Result<W> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.out.flush()?;
        Ok(self.out)
    }
}

impl<W: Write> Observer for TrajectoryWriter<W> {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        if !self.keeping || self.error.is_some() {
            return;
        }
        if let Err(e) = TrajectoryRow::at(t, piece, mode, x).write_csv(&mut self.out) {
            self.error = Some(e);
        }
    }

    fn is_recording(&self) -> bool {
        self.keeping && self.error.is_none()
    }

    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        for t in interior_times(t0, t1) {
            self.record(t, piece, mode, &dense(t));
        }
    }

    fn cycle_boundary(&mut self, _: &CycleBoundary) {
        let i = self.cycle.map_or(0, |c| c + 1);
        self.cycle = Some(i);
        self.keeping = self.window.keeps(i);
    }
}
