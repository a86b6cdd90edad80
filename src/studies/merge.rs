//! Putting rows from several files (shards, a resumed file) in their places
//! in a sweep's grid, checking that each row belongs to the grid and comes
//! once.

use std::collections::HashMap;

use thiserror::Error;

use super::Row;
use super::grid::Grid;
use super::read::Table;
use crate::scenario::DriveDirection;
use crate::scenario::text::{QUOTE_CHARS, clip_to};

/// Why rows do not make (a part of) the sweep.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum MergeError {
    /// A file's columns are not the sweep's.
    #[error("{file}: its columns are {found}, the sweep's are {expected}")]
    Header {
        /// The file.
        file: String,
        /// Its varied columns.
        found: String,
        /// The sweep's paths.
        expected: String,
    },
    /// A row that is no point of the sweep.
    #[error("{file}: the row {point} is no point of this sweep (other --param values?)")]
    Foreign {
        /// The file.
        file: String,
        /// The row's values and direction.
        point: String,
    },
    /// A row that comes twice.
    #[error("the row {point} comes twice: in {first} and in {second}")]
    Doubled {
        /// The row's values and direction.
        point: String,
        /// Where it came first.
        first: String,
        /// Where it came again.
        second: String,
    },
    /// Rows of the sweep in none of the files.
    #[error("{count} of the sweep's {total} rows are missing, the first {point}")]
    Missing {
        /// How many.
        count: usize,
        /// The sweep's rows.
        total: usize,
        /// The first missing row's values and direction.
        point: String,
    },
    /// A file that ends in the middle of a row.
    #[error("{file}: its last row is cut off (the sweep that wrote it was killed: --resume it)")]
    CutOff {
        /// The file.
        file: String,
    },
}

/// The grid's rows by their values and direction.
pub struct GridIndex<'a> {
    grid: &'a Grid,
    // DriveDirection has no Hash: keyed by `backward`.
    index: HashMap<(Vec<String>, bool), usize>,
}

impl<'a> GridIndex<'a> {
    /// Indexes every row of `grid`.
    pub fn new(grid: &'a Grid) -> Self {
        let index = (0..grid.len())
            .map(|i| {
                let row = grid.row(i);
                ((row.values(), row.direction == DriveDirection::Backward), i)
            })
            .collect();
        Self { grid, index }
    }

    /// The grid row that `row` is a result of.
    pub fn find(&self, row: &Row) -> Option<usize> {
        // Cloning the key is cheap beside the run that made the row.
        self.index
            .get(&(
                row.values.clone(),
                row.direction == DriveDirection::Backward,
            ))
            .copied()
    }

    /// The grid.
    pub fn grid(&self) -> &'a Grid {
        self.grid
    }
}

/// `row`'s values and direction, for messages.
pub fn describe(row: &Row) -> String {
    let direction = match row.direction {
        DriveDirection::Forward => "forward",
        DriveDirection::Backward => "backward",
    };
    clip_to(
        &format!("{},{direction}", row.values.join(",")),
        2 * QUOTE_CHARS,
    )
}

/// Checks that `table`, read from `file`, has the sweep's columns.
pub fn check_header(grid: &Grid, table: &Table, file: &str) -> Result<(), MergeError> {
    if table.paths.iter().map(String::as_str).eq(grid.paths()) {
        return Ok(());
    }
    Err(MergeError::Header {
        file: file.to_string(),
        found: clip_to(&table.paths.join(","), 2 * QUOTE_CHARS),
        expected: clip_to(&grid.paths().join(","), 2 * QUOTE_CHARS),
    })
}

/// The rows of `tables` (each with its file name) in their grid places;
/// `None` where no file has the row. Each file must have the sweep's
/// columns, and no row may be foreign to the grid or come twice.
pub fn place(
    index: &GridIndex<'_>,
    tables: &[(String, Table)],
) -> Result<Vec<Option<Row>>, MergeError> {
    let grid = index.grid();
    let mut slots: Vec<Option<(usize, Row)>> = vec![None; grid.len()];
    for (t, (file, table)) in tables.iter().enumerate() {
        check_header(grid, table, file)?;
        for row in &table.rows {
            let Some(i) = index.find(row) else {
                return Err(MergeError::Foreign {
                    file: file.clone(),
                    point: describe(row),
                });
            };
            if let Some((first, _)) = &slots[i] {
                return Err(MergeError::Doubled {
                    point: describe(row),
                    first: tables[*first].0.clone(),
                    second: file.clone(),
                });
            }
            slots[i] = Some((t, row.clone()));
        }
    }
    Ok(slots.into_iter().map(|s| s.map(|(_, r)| r)).collect())
}

/// Joins `tables` (shards of `grid`) into the whole sweep in grid order:
/// every row of the grid exactly once, and no file cut off.
pub fn merge(grid: &Grid, tables: &[(String, Table)]) -> Result<Vec<Row>, MergeError> {
    if let Some((file, _)) = tables.iter().find(|(_, t)| t.cut_off) {
        return Err(MergeError::CutOff { file: file.clone() });
    }
    let slots = place(&GridIndex::new(grid), tables)?;
    let missing = slots.iter().filter(|s| s.is_none()).count();
    if let Some(first) = slots.iter().position(Option::is_none) {
        let row = grid.row(first);
        let point = Row {
            values: row.values(),
            direction: row.direction,
            outcome: Err(String::new()),
        };
        return Err(MergeError::Missing {
            count: missing,
            total: grid.len(),
            point: describe(&point),
        });
    }
    Ok(slots.into_iter().flatten().collect())
}
