//! What the searching studies share: settling a point by running it longer,
//! bisection of a sign change to a relative tolerance, and their errors.

use super::{Row, Steady, steady};
use crate::error::SimError;
use crate::scenario::{DriveDirection, Scenario, ScenarioError};

/// Why a searching study (thrust, threshold) has no answer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// An option out of its range (the message names it).
    #[error("{0}")]
    Option(String),
    /// A varied value the scenario does not accept.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A run the search needed failed; `at` names the point.
    #[error("{at}: {source}")]
    Run {
        /// The point, e.g. `environment.load = 0.02`.
        at: String,
        /// Why the run failed.
        source: SimError,
    },
    /// The search grew past its last bracket without a sign change.
    #[error("{0}")]
    NotFound(String),
}

/// The most cycles a scenario may ask for (the scenario's own limit).
const MOST_CYCLES: u64 = 100_000_000;

/// How many cycles a point runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cycles {
    /// The scenario's `drive.cycles`; an unsettled point is only marked.
    AsGiven,
    /// The scenario's cycles, doubled until the last two steps agree
    /// (`settled`) or the next doubling would pass this many cycles; a point
    /// still unsettled then is marked, with the steady state of its longest run.
    SettleUpTo(u64),
}

impl Cycles {
    /// The default bound of `--settle`: 100,000 cycles, well under a second
    /// a point for the rigid model on either engine.
    pub const DEFAULT_BOUND: u64 = 100_000;

    /// Checks the bound: at least one cycle, at most the scenario's limit.
    pub fn check(self) -> Result<(), StudyError> {
        match self {
            Cycles::SettleUpTo(n) if n == 0 || n > MOST_CYCLES => Err(StudyError::Option(format!(
                "--max-cycles {n}: the settle bound is between 1 and {} cycles",
                MOST_CYCLES
            ))),
            _ => Ok(()),
        }
    }
}

/// A point's steady state and the cycles its (last) run took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settled {
    /// The steady state of the run with `cycles` cycles.
    pub steady: Steady,
    /// `drive.cycles` of that run: `run --set drive.cycles=N` repeats it.
    pub cycles: u64,
}

impl Settled {
    /// The CSV row of a point with the varied `values`: with `cycles_column`
    /// the cycles run come after them (empty where the point failed).
    pub(crate) fn row(
        mut values: Vec<String>,
        direction: DriveDirection,
        outcome: &Result<Settled, String>,
        cycles_column: bool,
    ) -> Row {
        if cycles_column {
            let cycles = outcome.as_ref().map(|s| s.cycles.to_string());
            values.push(cycles.unwrap_or_default());
        }
        Row {
            values,
            direction,
            outcome: outcome.as_ref().map(|s| s.steady).map_err(Clone::clone),
        }
    }
}

/// Runs `scenario` as `cycles` says (see [`Cycles`]). Each attempt is a
/// whole run from the start, so the result is that of a single `run` with
/// the cycles it reports, bit for bit.
pub fn settle(scenario: &Scenario, cycles: Cycles) -> Result<Settled, SimError> {
    let mut s = scenario.clone();
    loop {
        let steady = steady(&s)?;
        let n = s.drive.cycles;
        let done = match cycles {
            Cycles::AsGiven => true,
            Cycles::SettleUpTo(bound) => steady.settled || n.saturating_mul(2) > bound,
        };
        if done {
            return Ok(Settled { steady, cycles: n });
        }
        s.drive.cycles = n * 2;
    }
}

/// Checks a relative tolerance: finite, in [1e-15, 0.5] (below, f64 cannot
/// tell the bracket's ends apart; above, it is no bisection).
pub fn check_tol(tol: f64) -> Result<(), StudyError> {
    if tol.is_finite() && (1e-15..=0.5).contains(&tol) {
        Ok(())
    } else {
        Err(StudyError::Option(format!(
            "--tol {tol}: a relative tolerance in [1e-15, 0.5]"
        )))
    }
}

/// Bisects `[lo, hi]` (`lo >= 0`, `lo < hi`, `beyond(lo)` false,
/// `beyond(hi)` true) until `hi - lo <= tol * hi`, keeping that invariant;
/// returns the final bracket. `beyond` is evaluated at most about
/// `log2((hi - lo) / (tol * hi))` times.
pub fn bisect<E>(
    (mut lo, mut hi): (f64, f64),
    tol: f64,
    mut beyond: impl FnMut(f64) -> Result<bool, E>,
) -> Result<(f64, f64), E> {
    while hi - lo > tol * hi {
        let mid = lo + (hi - lo) / 2.0;
        // At the resolution of f64 no midpoint lies strictly inside.
        if mid <= lo || mid >= hi {
            break;
        }
        if beyond(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_meets_its_relative_tolerance_and_keeps_the_root_inside() {
        let root = 0.123_456_789;
        let (lo, hi) = bisect::<()>((0.0, 1.0), 1e-9, |x| Ok(x >= root)).unwrap();
        assert!(lo < root && root <= hi, "[{lo}, {hi}]");
        assert!(hi - lo <= 1e-9 * hi);
    }

    #[test]
    fn tolerances_out_of_range_are_refused() {
        for bad in [0.0, -1e-6, 1e-16, 0.6, f64::NAN, f64::INFINITY] {
            assert!(check_tol(bad).is_err(), "{bad}");
        }
        assert!(check_tol(1e-6).is_ok());
    }
}
