//! The trajectory `check` holds, capped: the invariants need the whole
//! dense trajectory at once, so a long run would hold gigabytes. Past
//! [`MAX_ROWS`] the run goes on unobserved and `check` refuses it, saying
//! how many cycles fit.

use thiserror::Error;

use crate::drive::Piece;
use crate::engine::Observer;
use crate::error::SimError;
use crate::report::Trajectory;
use crate::vocabulary::{Mode, PhysState};

/// The most trajectory rows `check` holds: about 160 MB at 80 bytes a row
/// (some 450 cycles of compliant Table 1, 27,000 of rigid).
pub const MAX_ROWS: usize = 2_000_000;

/// Why `check` could not check a scenario.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CheckError {
    /// The scenario's own run failed.
    #[error(transparent)]
    Run(#[from] SimError),
    /// The trajectory outgrew [`MAX_ROWS`].
    #[error("{}", too_long(*t, *cycle))]
    TooLong {
        /// Time at which the cap was reached, s.
        t: f64,
        /// The cycle it was reached in (cycles before it fit).
        cycle: u64,
    },
}

/// What to change when the cap is reached: fewer cycles, or, where not
/// even the first cycle fits, a device whose trajectory is less dense.
fn too_long(t: f64, cycle: u64) -> String {
    let start = format!(
        "check holds the run's dense trajectory and stops at {MAX_ROWS} rows, reached at t = {t} s"
    );
    if cycle == 0 {
        format!(
            "{start}, inside the first cycle: this device's trajectory is too dense to check \
             whole (a shorter period, `drive.frequency` up, writes fewer rows a cycle)"
        )
    } else {
        format!("{start} (cycle {cycle}): check fewer cycles, e.g. --set drive.cycles={cycle}")
    }
}

/// A [`Trajectory`] that stops recording at [`MAX_ROWS`].
#[derive(Debug, Default)]
pub(crate) struct Capped {
    pub(crate) trajectory: Trajectory,
    /// Where the cap was reached, if it was.
    pub(crate) full_at: Option<f64>,
}

impl Capped {
    fn has_room(&mut self, t: f64) -> bool {
        if self.full_at.is_none() && self.trajectory.rows.len() >= MAX_ROWS {
            self.full_at = Some(t);
        }
        self.full_at.is_none()
    }
}

impl Observer for Capped {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        if self.has_room(t) {
            self.trajectory.record(t, piece, mode, x);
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
        if self.has_room(t0) {
            self.trajectory.step(piece, mode, t0, t1, dense);
        }
    }
}
