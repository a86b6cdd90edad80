//! Reading a trajectory CSV (`t,u,V,xp,x1,x2,v1,v2,mode`, as `run
//! --trajectory` writes it, or another simulator) back into a [`Trajectory`].

use thiserror::Error;

use crate::report::{CSV_HEADER, Trajectory, TrajectoryRow};
use crate::vocabulary::{Mode, PhysState};

/// A trajectory file that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum TrajectoryCsvError {
    /// The first line is not the trajectory header.
    #[error("not a trajectory: the header must be `{expected}`, not `{found}`")]
    Header {
        /// The header expected.
        expected: String,
        /// The first line found.
        found: String,
    },
    /// A line with a field that is not a number or a mode.
    #[error("line {line}: {what}")]
    Row {
        /// Line number, from 1 (the header).
        line: usize,
        /// What is wrong.
        what: String,
    },
}

/// The trajectory in `text`.
pub fn read_trajectory(text: &str) -> Result<Trajectory, TrajectoryCsvError> {
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().trim_end();
    let expected = CSV_HEADER.trim_end();
    if header != expected {
        return Err(TrajectoryCsvError::Header {
            expected: expected.to_string(),
            found: header.to_string(),
        });
    }
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let row = parse_row(line).map_err(|what| TrajectoryCsvError::Row { line: i + 2, what })?;
        rows.push(row);
    }
    Ok(Trajectory { rows })
}

fn parse_row(line: &str) -> Result<TrajectoryRow, String> {
    let fields: Vec<&str> = line.trim_end().split(',').collect();
    if fields.len() != 9 {
        return Err(format!("{} fields, the header has 9", fields.len()));
    }
    let mut x = [0.0; 8];
    for (k, f) in fields[..8].iter().enumerate() {
        let name = CSV_HEADER.trim_end().split(',').nth(k).unwrap_or("?");
        x[k] = f
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{name} = `{f}` is not a finite number"))?;
    }
    let mode = match fields[8].trim() {
        "stick" => Mode::Stick,
        "slip_forward" => Mode::SlipForward,
        "slip_backward" => Mode::SlipBackward,
        other => {
            return Err(format!(
                "mode `{other}` is none of stick, slip_forward, slip_backward"
            ));
        }
    };
    Ok(TrajectoryRow {
        t: x[0],
        u: x[1],
        v: x[2],
        xp: x[3],
        mode,
        state: PhysState {
            x1: x[4],
            x2: x[5],
            v1: x[6],
            v2: x[7],
        },
    })
}
