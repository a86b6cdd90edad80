//! Reading a study's CSV back into rows: for merging shards, resuming a
//! sweep and plotting. The inverse of [`super::write_row`]: a row read and
//! written again is the same bytes.

use std::io::Read;

use thiserror::Error;

use super::{OUTCOME_COLUMNS, Row, Steady};
use crate::scenario::DriveDirection;
use crate::scenario::text::{QUOTE_CHARS, clip_to};

/// A study's CSV as read.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The varied paths (the columns before [`OUTCOME_COLUMNS`]).
    pub paths: Vec<String>,
    /// The rows, in file order.
    pub rows: Vec<Row>,
    /// Bytes of the complete rows (header included): a file cut off in the
    /// middle of a row (a killed sweep) is longer, and the rest is not read.
    pub complete_bytes: u64,
    /// Whether the file ended in the middle of a row.
    pub cut_off: bool,
}

/// Why a study's CSV cannot be read.
#[derive(Debug, Error)]
pub enum ReadError {
    /// The bytes could not be read.
    #[error("cannot read it: {0}")]
    Io(#[from] std::io::Error),
    /// Not a study's CSV, or not this one's.
    #[error("line {line}: {message}")]
    Format {
        /// 1-based line.
        line: u64,
        /// What is wrong.
        message: String,
    },
}

/// Reads a study's CSV. A last line without its newline is a row cut off
/// by a killed process: it is not read, and [`Table::cut_off`] says so.
pub fn read_table<R: Read>(reader: R) -> Result<Table, ReadError> {
    let mut bytes = Vec::new();
    let mut reader = reader;
    reader.read_to_end(&mut bytes)?;
    let cut_off = !bytes.is_empty() && !bytes.ends_with(b"\n");
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(i) => i + 1,
        None => 0,
    };
    let mut csv = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(&bytes[..complete]);
    let mut records = csv.records();
    let header = match records.next() {
        Some(r) => r.map_err(|e| format_error(1, e.to_string()))?,
        None => {
            return Err(format_error(1, "empty: no header".into()));
        }
    };
    let paths = paths_of(&header)?;
    let mut rows = Vec::new();
    for record in records {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, csv::Position::line);
            format_error(line, e.to_string())
        })?;
        let line = record.position().map_or(0, csv::Position::line);
        rows.push(row_of(&record, paths.len()).map_err(|m| format_error(line, m))?);
    }
    Ok(Table {
        paths,
        rows,
        complete_bytes: complete as u64,
        cut_off,
    })
}

fn format_error(line: u64, message: String) -> ReadError {
    ReadError::Format { line, message }
}

/// The varied paths of a header that ends in [`OUTCOME_COLUMNS`].
fn paths_of(header: &csv::StringRecord) -> Result<Vec<String>, ReadError> {
    let n = header.len();
    let tail: Vec<&str> = header
        .iter()
        .skip(n.saturating_sub(OUTCOME_COLUMNS.len()))
        .collect();
    if n < OUTCOME_COLUMNS.len() || tail != OUTCOME_COLUMNS {
        return Err(format_error(
            1,
            format!(
                "not a study's header: it ends in `{}`, a study's in `{}`",
                clip_to(&tail.join(","), 2 * QUOTE_CHARS),
                OUTCOME_COLUMNS.join(",")
            ),
        ));
    }
    Ok(header
        .iter()
        .take(n - OUTCOME_COLUMNS.len())
        .map(String::from)
        .collect())
}

fn row_of(record: &csv::StringRecord, paths: usize) -> Result<Row, String> {
    if record.len() != paths + OUTCOME_COLUMNS.len() {
        return Err(format!(
            "{} fields, the header has {}",
            record.len(),
            paths + OUTCOME_COLUMNS.len()
        ));
    }
    let field = |i: usize| &record[paths + i];
    let direction = match field(0) {
        "forward" => DriveDirection::Forward,
        "backward" => DriveDirection::Backward,
        other => {
            return Err(format!(
                "direction `{}`: forward or backward",
                clip_to(other, QUOTE_CHARS)
            ));
        }
    };
    let error = field(7);
    let outcome = if error.is_empty() {
        Ok(Steady {
            steady_step: number(field(1), "steady_step")?,
            steady_velocity: number(field(2), "steady_velocity")?,
            mean_velocity: number(field(3), "mean_velocity")?,
            settled: parsed(field(4), "settled")?,
            transient_cycles: parsed(field(5), "transient_cycles")?,
            events_per_cycle: number(field(6), "events_per_cycle")?,
        })
    } else {
        if (1..7).any(|i| !field(i).is_empty()) {
            return Err("a row with an error has figures too".into());
        }
        Err(error.to_string())
    };
    Ok(Row {
        values: record.iter().take(paths).map(String::from).collect(),
        direction,
        outcome,
    })
}

/// A figure as [`super::write_row`] writes it (`NaN`, `inf`, `-inf` too).
fn number(text: &str, column: &str) -> Result<f64, String> {
    parsed(text, column)
}

fn parsed<T: std::str::FromStr>(text: &str, column: &str) -> Result<T, String> {
    text.parse().map_err(|_| {
        format!(
            "{column} `{}` is not a {}",
            clip_to(text, QUOTE_CHARS),
            std::any::type_name::<T>()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::{write_header, write_row};

    fn written(rows: &[Row], paths: &[&str]) -> Vec<u8> {
        let mut w = csv::Writer::from_writer(Vec::new());
        write_header(&mut w, paths).unwrap();
        for r in rows {
            write_row(&mut w, r).unwrap();
        }
        w.into_inner().unwrap()
    }

    fn sample() -> Vec<Row> {
        let steady = Steady {
            steady_step: 1.2345678901234567e-7,
            steady_velocity: -0.1 / 3.0,
            mean_velocity: f64::NAN,
            settled: true,
            transient_cycles: 7,
            events_per_cycle: 3.5,
        };
        vec![
            Row {
                values: vec!["1e-3".into(), "[[0,0],[1,1]]".into()],
                direction: DriveDirection::Forward,
                outcome: Ok(steady),
            },
            Row {
                values: vec!["2e-3".into(), "x".into()],
                direction: DriveDirection::Backward,
                outcome: Err("masses.m1 must be > 0, \"quoted\"".into()),
            },
        ]
    }

    #[test]
    fn rows_read_back_and_write_again_byte_for_byte() {
        let bytes = written(&sample(), &["masses.m1", "drive.points"]);
        let table = read_table(&bytes[..]).unwrap();
        assert_eq!(table.paths, ["masses.m1", "drive.points"]);
        assert!(!table.cut_off);
        assert_eq!(table.complete_bytes as usize, bytes.len());
        assert_eq!(table.rows[1], sample()[1]);
        let paths: Vec<&str> = table.paths.iter().map(String::as_str).collect();
        assert_eq!(written(&table.rows, &paths), bytes);
    }

    #[test]
    fn a_cut_off_last_row_is_left_out() {
        let bytes = written(&sample(), &["a", "b"]);
        let cut = &bytes[..bytes.len() - 5];
        let table = read_table(cut).unwrap();
        assert!(table.cut_off);
        assert_eq!(table.rows.len(), 1);
        assert_eq!(
            &bytes[..table.complete_bytes as usize],
            &cut[..table.complete_bytes as usize]
        );
    }

    #[test]
    fn foreign_files_are_refused_with_their_line() {
        let e = read_table(&b"a,b\n1,2\n"[..]).unwrap_err().to_string();
        assert!(e.starts_with("line 1: not a study's header"), "{e}");
        let mut bytes = written(&sample(), &["a", "b"]);
        bytes.extend_from_slice(b"1,2,sideways,,,,,,,\n");
        let e = read_table(&bytes[..]).unwrap_err().to_string();
        assert!(e.starts_with("line 4: direction `sideways`"), "{e}");
        assert!(read_table(&b""[..]).is_err());
    }
}
