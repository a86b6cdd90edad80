//! Reading a study's CSV (the one format of `stickslip::studies`: the
//! varied paths' columns, then `OUTCOME_COLUMNS`) for a plot. Every error
//! names the file, and the line and column where it has one.

use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};

use stickslip::studies::OUTCOME_COLUMNS;

/// A study's file: its varied paths and its rows that have figures.
pub(crate) struct Study {
    /// The file, for messages.
    pub file: PathBuf,
    /// The varied paths, in column order.
    pub paths: Vec<String>,
    /// The points with figures, in file order.
    pub points: Vec<Point>,
    /// Rows whose `error` is filled (no figures): skipped, counted.
    pub errors: usize,
}

/// One row with figures. SI units.
pub(crate) struct Point {
    /// The line in the file (1 = the header).
    pub line: u64,
    /// The varied paths' values as written.
    pub values: Vec<String>,
    /// Driven backward.
    pub backward: bool,
    /// The last cycle's step, m.
    pub steady_step: f64,
    /// The last step over the period, m/s.
    pub steady_velocity: f64,
    /// The whole run's displacement over its duration, m/s.
    pub mean_velocity: f64,
    /// Whether the last two steps agree.
    pub settled: bool,
}

impl Study {
    /// Reads `file`; a file without one row (with figures or an error) is
    /// refused, as is any cell that cannot be read.
    pub(crate) fn read(file: &Path) -> anyhow::Result<Self> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_path(file)
            .with_context(|| format!("cannot read {}", file.display()))?;
        let header = reader
            .headers()
            .with_context(|| format!("{}: cannot read the header", file.display()))?
            .clone();
        let paths = varied_paths(file, &header)?;
        let mut study = Study {
            file: file.to_path_buf(),
            paths,
            points: Vec::new(),
            errors: 0,
        };
        let mut rows = 0usize;
        for record in reader.records() {
            let record = record.with_context(|| format!("{}: not a CSV row", file.display()))?;
            rows += 1;
            study.add(&record)?;
        }
        if rows == 0 {
            return Err(anyhow!("{}: no data rows under the header", file.display()));
        }
        Ok(study)
    }

    /// The index of the column named `path` among the varied paths.
    pub(crate) fn column(&self, path: &str) -> anyhow::Result<usize> {
        self.paths.iter().position(|p| p == path).ok_or_else(|| {
            anyhow!(
                "{}: no column {path} (its varied paths: {})",
                self.file.display(),
                self.paths.join(", ")
            )
        })
    }

    /// The number in column `col` of `point`, or an error naming the cell.
    pub(crate) fn number(&self, point: &Point, col: usize) -> anyhow::Result<f64> {
        parse(&point.values[col], &self.file, point.line, &self.paths[col])
    }

    fn add(&mut self, record: &csv::StringRecord) -> anyhow::Result<()> {
        let line = record.position().map_or(0, |p| p.line());
        let n = self.paths.len();
        let cell = |i: usize| record.get(i).unwrap_or("");
        if !cell(n + 7).is_empty() {
            self.errors += 1;
            return Ok(());
        }
        let at = |i: usize| -> anyhow::Result<f64> {
            parse(cell(n + i), &self.file, line, OUTCOME_COLUMNS[i])
        };
        let backward = match cell(n) {
            "forward" => false,
            "backward" => true,
            other => {
                return Err(anyhow!(
                    "{}: line {line}, column direction: {other:?} is neither forward nor backward",
                    self.file.display()
                ));
            }
        };
        let settled = match cell(n + 4) {
            "true" => true,
            "false" => false,
            other => {
                return Err(anyhow!(
                    "{}: line {line}, column settled: {other:?} is neither true nor false",
                    self.file.display()
                ));
            }
        };
        let point = Point {
            line,
            values: (0..n).map(|i| cell(i).to_string()).collect(),
            backward,
            steady_step: at(1)?,
            steady_velocity: at(2)?,
            mean_velocity: at(3)?,
            settled,
        };
        self.points.push(point);
        Ok(())
    }
}

/// The header's varied paths: it must end with `OUTCOME_COLUMNS`.
fn varied_paths(file: &Path, header: &csv::StringRecord) -> anyhow::Result<Vec<String>> {
    let names: Vec<&str> = header.iter().collect();
    let k = OUTCOME_COLUMNS.len();
    if names.len() < k || names[names.len() - k..] != OUTCOME_COLUMNS {
        return Err(anyhow!(
            "{}: line 1: not a study's CSV: the header must end with {}",
            file.display(),
            OUTCOME_COLUMNS.join(",")
        ));
    }
    Ok(names[..names.len() - k]
        .iter()
        .map(|s| s.to_string())
        .collect())
}

/// A finite number, or an error naming file, line and column.
fn parse(text: &str, file: &Path, line: u64, column: &str) -> anyhow::Result<f64> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(anyhow!(
            "{}: line {line}, column {column}: {text:?} is not a finite number",
            file.display()
        )),
    }
}
