//! Running a sweep: its rows on a pool of threads, delivered in grid order.
//!
//! Each row is [`super::steady`] of its point, a pure function of the
//! scenario, so the numbers do not depend on the thread count or on which
//! thread ran a point. Threads take the rows one at a time in order from a
//! shared counter, so rows finish close to grid order (an interrupted sweep
//! keeps a long prefix) and uneven points balance themselves.

use std::collections::BTreeMap;
use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

use thiserror::Error;

use super::grid::{Grid, GridRow};
use super::{Row, steady, vary, with_direction};
use crate::scenario::Scenario;

/// How a sweep runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SweepOptions {
    /// Threads; `None` is one per core.
    pub jobs: Option<NonZeroUsize>,
}

/// Why a sweep stopped before its last row.
#[derive(Debug, Error)]
pub enum SweepError<E> {
    /// The thread pool could not be built.
    #[error("cannot start {jobs} threads: {message}")]
    Threads {
        /// Threads asked for.
        jobs: usize,
        /// The system's reason.
        message: String,
    },
    /// The row callback refused a row (e.g. its file cannot be written).
    #[error(transparent)]
    Sink(E),
}

/// Where a streamed sweep's rows go, on the calling thread.
pub trait SweepSink {
    /// What stops the sweep.
    type Error;

    /// Row `index` of the grid, in increasing order of `index`.
    fn row(&mut self, index: usize, row: Row) -> Result<(), Self::Error>;

    /// Row `index` is done (in the order rows finish, before [`Self::row`]
    /// delivers it in grid order): for a progress count.
    fn finished(&mut self, _index: usize) {}
}

/// Runs one row of `grid` on `base`: a bad value or a failed run becomes
/// the row's error, not the sweep's.
pub fn run_row(base: &Scenario, row: GridRow<'_>) -> Row {
    let outcome = vary(base, &row.settings())
        .map_err(|e| e.to_string())
        .and_then(|s| steady(&with_direction(&s, row.direction)).map_err(|e| e.to_string()));
    Row {
        values: row.values(),
        direction: row.direction,
        outcome,
    }
}

/// Runs every row of `grid` on `base` and returns them in grid order.
///
/// ```
/// use stickslip::Scenario;
/// use stickslip::scenario::DriveDirection;
/// use stickslip::studies::{Combine, Grid, SweepOptions, sweep};
/// let mut base = Scenario::table1();
/// base.drive.cycles = 3;
/// let params = ["masses.m1=2e-3,4e-3".to_string()];
/// let grid = Grid::parse(&params, Combine::Grid, vec![DriveDirection::Forward]).unwrap();
/// let rows = sweep(&base, &grid, &SweepOptions::default()).unwrap();
/// assert_eq!(rows.len(), 2);
/// assert_eq!(rows[1].values, ["4e-3"]);
/// assert!(rows[0].outcome.as_ref().unwrap().steady_velocity > 0.0);
/// ```
pub fn sweep(
    base: &Scenario,
    grid: &Grid,
    options: &SweepOptions,
) -> Result<Vec<Row>, SweepError<std::convert::Infallible>> {
    struct Collect(Vec<Row>);
    impl SweepSink for Collect {
        type Error = std::convert::Infallible;
        fn row(&mut self, _: usize, row: Row) -> Result<(), Self::Error> {
            self.0.push(row);
            Ok(())
        }
    }
    let mut rows = Collect(Vec::with_capacity(grid.len()));
    let all: Vec<usize> = (0..grid.len()).collect();
    sweep_streamed(base, grid, &all, options, &mut rows)?;
    Ok(rows.0)
}

/// Runs the rows `indices` of `grid` (increasing; e.g. one shard's, or
/// those a resumed file lacks) and hands each to `sink` in that order as
/// soon as it and every row before it are done. An error from the sink
/// stops the sweep: the threads finish the points they are running and
/// start no more.
pub fn sweep_streamed<S: SweepSink>(
    base: &Scenario,
    grid: &Grid,
    indices: &[usize],
    options: &SweepOptions,
    sink: &mut S,
) -> Result<(), SweepError<S::Error>> {
    let jobs = options
        .jobs
        .map_or_else(
            || std::thread::available_parallelism().map_or(1, usize::from),
            usize::from,
        )
        .min(indices.len().max(1));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("stickslip-sweep-{i}"))
        // A main thread's stack (rayon's default is 2 MiB): a point runs as
        // `stickslip run` runs it, with the same room.
        .stack_size(8 << 20)
        .build()
        .map_err(|e| SweepError::Threads {
            jobs,
            message: e.to_string(),
        })?;
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<(usize, Row)>();
    std::thread::scope(|scope| {
        scope.spawn(|| {
            pool.scope(|s| {
                for _ in 0..jobs {
                    let tx = tx.clone();
                    let (next, stop) = (&next, &stop);
                    s.spawn(move |_| {
                        while !stop.load(Ordering::Relaxed) {
                            let j = next.fetch_add(1, Ordering::Relaxed);
                            let Some(&i) = indices.get(j) else { break };
                            if tx.send((j, run_row(base, grid.row(i)))).is_err() {
                                break;
                            }
                        }
                    });
                }
            });
            drop(tx);
        });
        let delivered = deliver(rx, indices, sink);
        if delivered.is_err() {
            stop.store(true, Ordering::Relaxed);
        }
        delivered.map_err(SweepError::Sink)
    })
}

/// Receives finished rows and hands them to `sink` in order: row `j` once
/// rows `< j` are handed over. Returns when every row is delivered, the
/// workers are gone, or the sink fails (dropping the receiver, so the
/// workers' next send fails and they stop).
fn deliver<S: SweepSink>(
    rx: mpsc::Receiver<(usize, Row)>,
    indices: &[usize],
    sink: &mut S,
) -> Result<(), S::Error> {
    let mut waiting: BTreeMap<usize, Row> = BTreeMap::new();
    let mut due = 0;
    for (j, row) in rx {
        sink.finished(indices[j]);
        waiting.insert(j, row);
        while let Some(row) = waiting.remove(&due) {
            sink.row(indices[due], row)?;
            due += 1;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::DriveDirection::{Backward, Forward};
    use crate::studies::Combine;

    fn base() -> Scenario {
        let mut s = Scenario::table1();
        s.drive.cycles = 3;
        s
    }

    #[test]
    fn rows_come_in_grid_order_whatever_the_thread_count() {
        let params = [
            "masses.m1=1e-3:4e-3:5".to_string(),
            "model=rigid,compliant".to_string(),
        ];
        let grid = Grid::parse(&params, Combine::Grid, vec![Forward, Backward]).unwrap();
        let one = SweepOptions {
            jobs: NonZeroUsize::new(1),
        };
        let three = SweepOptions {
            jobs: NonZeroUsize::new(3),
        };
        let a = sweep(&base(), &grid, &one).unwrap();
        let b = sweep(&base(), &grid, &three).unwrap();
        assert_eq!(a, b);
        for (i, row) in a.iter().enumerate() {
            assert_eq!(row.values, grid.row(i).values());
            assert_eq!(row.direction, grid.row(i).direction);
        }
    }

    #[test]
    fn a_bad_value_is_an_error_row_and_the_rest_run() {
        let params = ["masses.m1=2e-3,-1,3e-3".to_string()];
        let grid = Grid::parse(&params, Combine::Grid, vec![Forward]).unwrap();
        let rows = sweep(&base(), &grid, &SweepOptions::default()).unwrap();
        assert!(rows[0].outcome.is_ok() && rows[2].outcome.is_ok());
        let e = rows[1].outcome.as_ref().unwrap_err();
        assert!(e.contains("masses.m1 must be > 0"), "{e}");
    }

    #[test]
    fn a_failing_sink_stops_the_sweep() {
        struct Two(usize);
        impl SweepSink for Two {
            type Error = &'static str;
            fn row(&mut self, _: usize, _: Row) -> Result<(), Self::Error> {
                self.0 += 1;
                if self.0 == 2 { Err("full") } else { Ok(()) }
            }
        }
        let params = ["masses.m1=1e-3:4e-3:40".to_string()];
        let grid = Grid::parse(&params, Combine::Grid, vec![Forward]).unwrap();
        let all: Vec<usize> = (0..grid.len()).collect();
        let mut sink = Two(0);
        let e = sweep_streamed(&base(), &grid, &all, &SweepOptions::default(), &mut sink);
        assert!(matches!(e, Err(SweepError::Sink("full"))));
        assert_eq!(sink.0, 2);
    }
}
