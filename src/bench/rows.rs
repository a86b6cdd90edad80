//! `bench.csv`: [`Row`]'s fields as columns, in order, one run a row.

use std::io::{Read, Write};

use thiserror::Error;

use super::Row;

/// The columns of `bench.csv`: [`Row`]'s fields, in order.
pub const CSV_COLUMNS: [&str; 18] = [
    "scenario",
    "method",
    "implementation",
    "rtol",
    "step_maps",
    "events",
    "steady_step_rel_error",
    "max_event_time_error_s",
    "missed",
    "extra",
    "steps",
    "rhs_evaluations",
    "guard_evaluations",
    "wall_median_s",
    "wall_min_s",
    "wall_max_s",
    "repeats",
    "error",
];

/// Rows that could not be read.
#[derive(Debug, Error)]
pub enum RowsError {
    /// The header is not [`CSV_COLUMNS`].
    #[error("the columns are not those of bench.csv: expected {expected}, found {found}")]
    Columns {
        /// The columns wanted.
        expected: String,
        /// The columns found.
        found: String,
    },
    /// A row that is not a [`Row`], or the file unreadable.
    #[error("{0}")]
    Csv(#[from] csv::Error),
}

/// Writes the header and the rows (numbers in shortest round-trip form,
/// `NaN` for a failed run's; an empty `error` for a run that did not fail).
pub fn write_rows<W: Write>(out: W, rows: &[Row]) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    for row in rows {
        w.serialize(row)?;
    }
    if rows.is_empty() {
        w.write_record(CSV_COLUMNS)?;
    }
    w.flush()?;
    Ok(())
}

/// Reads rows that [`write_rows`] (or the peers crate) wrote; the header
/// must be exactly [`CSV_COLUMNS`].
pub fn read_rows<R: Read>(input: R) -> Result<Vec<Row>, RowsError> {
    let mut r = csv::Reader::from_reader(input);
    let found: Vec<String> = r.headers()?.iter().map(str::to_string).collect();
    if found != CSV_COLUMNS {
        return Err(RowsError::Columns {
            expected: CSV_COLUMNS.join(","),
            found: found.join(","),
        });
    }
    r.deserialize()
        .map(|row| row.map_err(RowsError::from))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(error: Option<String>) -> Row {
        Row {
            scenario: "s".into(),
            method: "dop853".into(),
            implementation: "stickslip".into(),
            rtol: 1e-10,
            step_maps: true,
            events: "sampled".into(),
            steady_step_rel_error: 1.5e-11,
            max_event_time_error_s: f64::NAN,
            missed: 1,
            extra: 2,
            steps: 3,
            rhs_evaluations: 4,
            guard_evaluations: 5,
            wall_median_s: 0.25,
            wall_min_s: 0.125,
            wall_max_s: 0.5,
            repeats: 3,
            error,
        }
    }

    #[test]
    fn rows_round_trip_with_the_columns_in_order() {
        let rows = [row(None), row(Some("a, \"quoted\" failure".into()))];
        let mut out = Vec::new();
        write_rows(&mut out, &rows).unwrap();
        let text = String::from_utf8(out.clone()).unwrap();
        assert_eq!(text.lines().next().unwrap(), CSV_COLUMNS.join(","));
        let back = read_rows(&out[..]).unwrap();
        assert_eq!(back.len(), 2);
        assert!(back[0].max_event_time_error_s.is_nan());
        let (mut a, mut b) = (back[1].clone(), rows[1].clone());
        a.max_event_time_error_s = 0.0;
        b.max_event_time_error_s = 0.0;
        assert_eq!(a, b);
        assert_eq!(back[0].error, None);
    }

    #[test]
    fn other_columns_are_refused() {
        let err = read_rows("scenario,method\na,b\n".as_bytes()).unwrap_err();
        assert!(matches!(err, RowsError::Columns { .. }), "{err}");
    }
}
