//! The cap on the trajectory `check` holds: the invariants need the whole
//! dense trajectory at once, so a long run would hold gigabytes. Past
//! [`MAX_ROWS`] (a [`crate::CappedTrajectory`]) the run goes on unobserved
//! and `check` refuses it, saying how many cycles fit.

use thiserror::Error;

use crate::error::SimError;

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
