//! Design studies: many runs of one scenario, each reduced to its steady
//! state, as typed rows a program can use and the CSV a plot reads.
//!
//! Every study is built on [`steady`], which runs one point exactly as
//! `stickslip run` would (observing a run changes none of its numbers), and on
//! [`vary`], which sets fields by their dotted paths as `--set` does. So a
//! study's row holds bit for bit the numbers that a single run of its point
//! reports.

mod point;
mod table;

pub use point::{Steady, steady, vary, with_direction};
pub use table::{OUTCOME_COLUMNS, Row, write_header, write_row};
