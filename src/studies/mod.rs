//! Design studies: many runs of one scenario, each reduced to its steady
//! state, as typed rows a program can use and the CSV a plot reads.
//!
//! Every study is built on [`steady`], which runs one point exactly as
//! `stickslip run` would (observing a run changes none of its numbers), and on
//! [`vary`], which sets fields by their dotted paths as `--set` does. So a
//! study's row holds bit for bit the numbers that a single run of its point
//! reports.

mod bisect;
mod grid;
mod merge;
mod point;
mod read;
mod response;
mod sweep;
mod table;
mod thrust;

pub use bisect::{Cycles, Settled, StudyError, bisect, check_tol, settle};
pub use grid::{Combine, Grid, GridError, GridRow, MAX_ROWS, Param, Shard, parse_values};
pub use merge::{GridIndex, MergeError, check_header, describe, merge, place};
pub use point::{Steady, steady, vary, with_direction};
pub use read::{ReadError, Table, read_table};
pub use response::{
    AMPLITUDE_PATH, FREQUENCY_PATH, Response, ResponseOptions, ResponseRow, Threshold,
    ThresholdOptions, response, rigid_threshold, threshold,
};
pub use sweep::{SweepError, SweepOptions, SweepSink, run_row, sweep, sweep_streamed};
pub use table::{OUTCOME_COLUMNS, Row, write_header, write_row};
pub use thrust::{LOAD_PATH, Motion, Stall, Thrust, ThrustOptions, ThrustRow, thrust};
