//! A sweep's points: `--param PATH=VALUES` lists, spanned as a grid or
//! paired (`--zip`), times the drive directions, and sliced into shards.
//!
//! Row `i` of a sweep is point `i / d` in direction `i % d` (`d` directions):
//! directions vary fastest. In a grid the first parameter varies slowest
//! (outermost loop), the last fastest, as nested loops written in order.

use std::collections::HashSet;

use thiserror::Error;

use super::table::number;
use super::vary;
use crate::scenario::text::{NAME_CHARS, QUOTE_CHARS, clip_to};
use crate::scenario::{DriveDirection, Scenario};

/// Most rows a sweep may have: each is a run, and a bound keeps a typo
/// (`1:2:1e9`) from allocating the grid's keys for hours of work.
pub const MAX_ROWS: usize = 10_000_000;

/// Why a sweep's description cannot be run (the command line exits 2).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GridError {
    /// A `--param` that is not `PATH=VALUES`, or whose VALUES do not parse.
    #[error("--param {param}: {message}")]
    Param {
        /// The `--param` text (clipped), or its path once known.
        param: String,
        /// What is wrong.
        message: String,
    },
    /// `--zip` with lists of different lengths.
    #[error("--zip pairs the lists value by value: {message}")]
    ZipLengths {
        /// The lists and their lengths.
        message: String,
    },
    /// Too many rows (see [`MAX_ROWS`]).
    #[error("the sweep has {rows} rows, more than {MAX_ROWS}: split it")]
    TooMany {
        /// The rows asked for (saturated).
        rows: usize,
    },
    /// No directions, or one twice.
    #[error("--directions: {0}")]
    Directions(String),
    /// `--shard K/N` out of range or malformed.
    #[error("--shard {0}")]
    Shard(String),
    /// The first point does not make a valid scenario.
    #[error("--param {param}: {message}")]
    FirstPoint {
        /// The path whose value is refused.
        param: String,
        /// The scenario's own message.
        message: String,
    },
}

/// One swept path and its values, as text read as `--set` reads it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Param {
    /// The dotted path (`masses.m1`).
    pub path: String,
    /// The values in sweep order, each the text the point runs with.
    pub values: Vec<String>,
}

impl Param {
    /// Parses `PATH=VALUES` (see [`parse_values`]).
    ///
    /// ```
    /// use stickslip::studies::Param;
    /// let p = Param::parse("drive.frequency=100:1000:3").unwrap();
    /// assert_eq!(p.values, ["100.0", "550.0", "1000.0"]);
    /// ```
    pub fn parse(item: &str) -> Result<Self, GridError> {
        let bad = |message: String| GridError::Param {
            param: clip_to(item, QUOTE_CHARS),
            message,
        };
        let Some((path, values)) = item.split_once('=') else {
            return Err(bad(
                "expected PATH=VALUES, e.g. masses.m1=0.002:0.016:8".into()
            ));
        };
        let path = path.trim();
        if path.is_empty() || path.split('.').any(str::is_empty) {
            return Err(bad("the path is empty or has an empty field".into()));
        }
        if path == "drive.direction" {
            return Err(bad(
                "the direction is swept by --directions forward,backward".into(),
            ));
        }
        let values = parse_values(values).map_err(|m| GridError::Param {
            param: format!(
                "{}={}",
                clip_to(path, NAME_CHARS),
                clip_to(values, QUOTE_CHARS)
            ),
            message: m,
        })?;
        Ok(Self {
            path: path.to_string(),
            values,
        })
    }
}

/// VALUES: a comma list of items, each a value (read as `--set` reads it:
/// JSON where it parses, else a string) or a range:
/// `start:stop:count`, `count` values evenly spaced, or
/// `start:stop:count:log`, spaced evenly in the logarithm (both ends > 0).
/// A range's ends are exact; its values are written in shortest round-trip
/// form, the text the point runs with. Commas inside brackets, braces or
/// quotes do not split (`drive.points=[[0,0],[1,1]]` is one value).
///
/// ```
/// use stickslip::studies::parse_values;
/// assert_eq!(parse_values("rigid,compliant").unwrap(), ["rigid", "compliant"]);
/// assert_eq!(parse_values("1:100:3:log").unwrap(), ["1.0", "10.0", "100.0"]);
/// assert!(parse_values("1:2:0").is_err());
/// ```
pub fn parse_values(text: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    for item in split_top_level(text) {
        let item = item.trim();
        if item.is_empty() {
            return Err("an empty value (two commas in a row, or a comma at an end)".into());
        }
        if is_range(item) {
            out.extend(range(item)?);
        } else {
            out.push(item.to_string());
        }
        if out.len() > MAX_ROWS {
            return Err(format!("more than {MAX_ROWS} values"));
        }
    }
    Ok(out)
}

/// `text` cut at the commas outside brackets, braces and double quotes.
fn split_top_level(text: &str) -> Vec<&str> {
    let (mut depth, mut quoted, mut escaped) = (0i64, false, false);
    let mut start = 0;
    let mut items = Vec::new();
    for (i, c) in text.char_indices() {
        match c {
            _ if escaped => escaped = false,
            '\\' if quoted => escaped = true,
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if !quoted && depth == 0 => {
                items.push(&text[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    items.push(&text[start..]);
    items
}

/// A range has colons and is not JSON text (no scenario value has a colon
/// but an object or a string, which start with `{` or `"`).
fn is_range(item: &str) -> bool {
    item.contains(':') && !item.starts_with(['{', '"', '['])
}

/// The values of `start:stop:count[:log]`.
fn range(item: &str) -> Result<Vec<String>, String> {
    let parts: Vec<&str> = item.split(':').map(str::trim).collect();
    let log = match parts.as_slice() {
        [_, _, _] => false,
        [_, _, _, "log"] => true,
        [_, _, _, other] => {
            return Err(format!(
                "`{}`: a range's fourth field can only be `log`",
                clip_to(other, QUOTE_CHARS)
            ));
        }
        _ => {
            return Err(format!(
                "`{}`: a range is start:stop:count or start:stop:count:log",
                clip_to(item, QUOTE_CHARS)
            ));
        }
    };
    let end = |s: &str, name: &str| -> Result<f64, String> {
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!(
                "range {}: {name} `{}` is not a finite number",
                clip_to(item, QUOTE_CHARS),
                clip_to(s, QUOTE_CHARS)
            )),
        }
    };
    let (start, stop) = (end(parts[0], "start")?, end(parts[1], "stop")?);
    let count: usize = parts[2].parse().map_err(|_| {
        format!(
            "range {}: count `{}` is not a whole number",
            clip_to(item, QUOTE_CHARS),
            clip_to(parts[2], QUOTE_CHARS)
        )
    })?;
    if count < 2 {
        return Err(format!(
            "range {}: count {count}: a range has at least 2 values (give one value as itself)",
            clip_to(item, QUOTE_CHARS)
        ));
    }
    if count > MAX_ROWS {
        return Err(format!(
            "range {}: more than {MAX_ROWS} values",
            clip_to(item, QUOTE_CHARS)
        ));
    }
    if start == stop {
        return Err(format!(
            "range {}: start and stop are equal, so its values would repeat",
            clip_to(item, QUOTE_CHARS)
        ));
    }
    if log && !(start > 0.0 && stop > 0.0) {
        return Err(format!(
            "range {}: a log range needs start > 0 and stop > 0",
            clip_to(item, QUOTE_CHARS)
        ));
    }
    let values = (0..count).map(|i| range_value(start, stop, count, i, log));
    Ok(values.map(number).collect())
}

/// Value `i` of a `count`-value range; both ends exact.
fn range_value(start: f64, stop: f64, count: usize, i: usize, log: bool) -> f64 {
    if i == 0 {
        return start;
    }
    if i + 1 == count {
        return stop;
    }
    let t = i as f64 / (count - 1) as f64;
    if log {
        // In decades, so that 1:1000:4:log gives 10 and 100 exactly.
        let (a, b) = (start.log10(), stop.log10());
        10f64.powf(a + (b - a) * t)
    } else {
        start + (i as f64) * (stop - start) / ((count - 1) as f64)
    }
}

/// How several parameters combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Combine {
    /// Every combination (nested loops, the first parameter outermost).
    #[default]
    Grid,
    /// Value `j` of each list together (`--zip`): equal lengths.
    Zip,
}

/// A sweep: parameters, how they combine, and the directions of each point.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grid {
    params: Vec<Param>,
    combine: Combine,
    directions: Vec<DriveDirection>,
    points: usize,
}

/// One row of a sweep: its values (one per parameter) and direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridRow<'a> {
    grid: &'a Grid,
    point: usize,
    /// The drive direction of the row.
    pub direction: DriveDirection,
}

impl<'a> GridRow<'a> {
    /// The value text of parameter `p` at this row.
    pub fn value(&self, p: usize) -> &'a str {
        let params = &self.grid.params;
        let index = match self.grid.combine {
            Combine::Zip => self.point,
            Combine::Grid => {
                let inner: usize = params[p + 1..].iter().map(|q| q.values.len()).product();
                (self.point / inner) % params[p].values.len()
            }
        };
        &params[p].values[index]
    }

    /// `(path, value)` of every parameter, as [`vary`] takes them.
    pub fn settings(&self) -> Vec<(&'a str, &'a str)> {
        let params = &self.grid.params;
        (0..params.len())
            .map(|p| (params[p].path.as_str(), self.value(p)))
            .collect()
    }

    /// The values, one per parameter.
    pub fn values(&self) -> Vec<String> {
        (0..self.grid.params.len())
            .map(|p| self.value(p).to_string())
            .collect()
    }
}

impl Grid {
    /// A sweep of `params` combined by `combine`, each point run in every
    /// one of `directions` (in that order).
    pub fn new(
        params: Vec<Param>,
        combine: Combine,
        directions: Vec<DriveDirection>,
    ) -> Result<Self, GridError> {
        check_directions(&directions)?;
        let points = match combine {
            Combine::Grid => params
                .iter()
                .try_fold(1usize, |n, p| n.checked_mul(p.values.len()))
                .unwrap_or(usize::MAX),
            Combine::Zip => zip_len(&params)?,
        };
        let rows = points.saturating_mul(directions.len());
        if rows > MAX_ROWS {
            return Err(GridError::TooMany { rows });
        }
        if let Some(p) = params.iter().find(|p| p.values.is_empty()) {
            return Err(GridError::Param {
                param: p.path.clone(),
                message: "no values".into(),
            });
        }
        let mut paths = HashSet::new();
        if let Some(p) = params.iter().find(|p| !paths.insert(p.path.as_str())) {
            return Err(GridError::Param {
                param: p.path.clone(),
                message: "the path is swept twice".into(),
            });
        }
        let grid = Self {
            params,
            combine,
            directions,
            points,
        };
        match combine {
            Combine::Zip => grid.check_zip_unique()?,
            Combine::Grid => grid.params.iter().try_for_each(check_unique)?,
        }
        Ok(grid)
    }

    /// Parses `--param` items (see [`Param::parse`]) into a grid.
    pub fn parse(
        params: &[String],
        combine: Combine,
        directions: Vec<DriveDirection>,
    ) -> Result<Self, GridError> {
        let params = params
            .iter()
            .map(|p| Param::parse(p))
            .collect::<Result<_, _>>()?;
        Self::new(params, combine, directions)
    }

    /// The swept parameters.
    pub fn params(&self) -> &[Param] {
        &self.params
    }

    /// The swept paths, in column order.
    pub fn paths(&self) -> Vec<&str> {
        self.params.iter().map(|p| p.path.as_str()).collect()
    }

    /// The directions each point runs in.
    pub fn directions(&self) -> &[DriveDirection] {
        &self.directions
    }

    /// How many rows (points times directions).
    pub fn len(&self) -> usize {
        self.points * self.directions.len()
    }

    /// Whether the sweep has no rows (never, once built: kept for clippy's
    /// `len_without_is_empty`).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Row `i` (`i < len()`).
    pub fn row(&self, i: usize) -> GridRow<'_> {
        let d = self.directions.len();
        GridRow {
            grid: self,
            point: i / d,
            direction: self.directions[i % d],
        }
    }

    /// Checks that the first point makes a valid scenario of `base`: an
    /// unknown path or a malformed value fails here, before anything runs.
    /// The error names the first parameter whose value is refused.
    pub fn check(&self, base: &Scenario) -> Result<(), GridError> {
        let settings = self.row(0).settings();
        for n in 1..=settings.len() {
            if let Err(e) = vary(base, &settings[..n]) {
                let (path, value) = settings[n - 1];
                return Err(GridError::FirstPoint {
                    param: format!(
                        "{}={}",
                        clip_to(path, NAME_CHARS),
                        clip_to(value, QUOTE_CHARS)
                    ),
                    message: e.to_string(),
                });
            }
        }
        Ok(())
    }

    fn check_zip_unique(&self) -> Result<(), GridError> {
        let mut seen = HashSet::new();
        for point in 0..self.points {
            let row = self.row(point * self.directions.len());
            if !seen.insert(row.values()) {
                return Err(GridError::ZipLengths {
                    message: format!(
                        "the point {} comes twice: each point must be unique",
                        clip_to(&row.values().join(","), QUOTE_CHARS)
                    ),
                });
            }
        }
        Ok(())
    }
}

/// In a grid, a value given twice would make two rows of the same point.
fn check_unique(param: &Param) -> Result<(), GridError> {
    let mut seen = HashSet::new();
    match param.values.iter().find(|v| !seen.insert(v.as_str())) {
        Some(twice) => Err(GridError::Param {
            param: clip_to(&param.path, NAME_CHARS),
            message: format!(
                "the value {} comes twice: each point must be unique",
                clip_to(twice, QUOTE_CHARS)
            ),
        }),
        None => Ok(()),
    }
}

fn check_directions(directions: &[DriveDirection]) -> Result<(), GridError> {
    if directions.is_empty() {
        return Err(GridError::Directions("no direction".into()));
    }
    if directions.len() == 2 && directions[0] == directions[1] || directions.len() > 2 {
        return Err(GridError::Directions(
            "each direction at most once (forward,backward)".into(),
        ));
    }
    Ok(())
}

fn zip_len(params: &[Param]) -> Result<usize, GridError> {
    let Some(first) = params.first() else {
        return Ok(1);
    };
    if params.iter().all(|p| p.values.len() == first.values.len()) {
        return Ok(first.values.len());
    }
    let lengths: Vec<String> = params
        .iter()
        .map(|p| format!("{} has {}", clip_to(&p.path, NAME_CHARS), p.values.len()))
        .collect();
    Err(GridError::ZipLengths {
        message: format!("the lists differ in length: {}", lengths.join(", ")),
    })
}

/// The `K`-th of `N` slices of a sweep (`--shard K/N`, `K` from 1): the
/// rows `i` with `i % N == K - 1`. Interleaved, so that each slice samples
/// the whole grid and slices take about equally long even when the cost of
/// a point grows along an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which slice, 1 to `of`.
    pub k: usize,
    /// How many slices.
    pub of: usize,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { k: 1, of: 1 };

    /// Parses `K/N`.
    pub fn parse(text: &str) -> Result<Self, GridError> {
        let bad = |m: &str| GridError::Shard(format!("{}: {m}", clip_to(text, QUOTE_CHARS)));
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| bad("expected K/N, e.g. 2/8"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| bad("K is not a whole number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| bad("N is not a whole number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(bad("K runs from 1 to N (N at least 1)"));
        }
        Ok(Self { k, of: n })
    }

    /// Whether row `i` is in this slice.
    pub fn holds(&self, i: usize) -> bool {
        i % self.of == self.k - 1
    }

    /// The rows of a `len`-row sweep in this slice, in order.
    pub fn rows(&self, len: usize) -> impl Iterator<Item = usize> + use<> {
        (self.k - 1..len).step_by(self.of)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use DriveDirection::{Backward, Forward};

    fn values(text: &str) -> Vec<String> {
        parse_values(text).unwrap()
    }

    #[test]
    fn lists_ranges_and_json_values() {
        assert_eq!(values("1,2, 3"), ["1", "2", "3"]);
        assert_eq!(values("0:1:5"), ["0.0", "0.25", "0.5", "0.75", "1.0"]);
        assert_eq!(values("1e-3,2:3:2"), ["1e-3", "2.0", "3.0"]);
        assert_eq!(
            values("[[0,0],[1,1]],{\"a\":1}"),
            ["[[0,0],[1,1]]", "{\"a\":1}"]
        );
        assert_eq!(values("\"a,b\",c"), ["\"a,b\"", "c"]);
    }

    #[test]
    fn range_ends_are_exact_and_steps_as_documented() {
        // 0.1 + 2*(0.7-0.1)/3 is not 0.5 in binary; the formula is the
        // documented one, and the ends are the given numbers themselves.
        let v = values("0.1:0.7:4");
        assert_eq!(v[0], "0.1");
        assert_eq!(v[3], "0.7");
        let third: f64 = v[2].parse().unwrap();
        assert_eq!(third, 0.1 + 2.0 * (0.7 - 0.1) / 3.0);
        let v = values("2e-3:16e-3:8");
        assert_eq!(v.last().unwrap(), "0.016");
        let v = values("100:20000:9:log");
        assert_eq!((v[0].as_str(), v[8].as_str()), ("100.0", "20000.0"));
        let v = values("1:1000:4:log");
        assert_eq!(v, ["1.0", "10.0", "100.0", "1000.0"]);
        // Decreasing ranges run as given.
        assert_eq!(values("3:1:3"), ["3.0", "2.0", "1.0"]);
    }

    #[test]
    fn bad_values_say_what_is_wrong() {
        let err = |t: &str| parse_values(t).unwrap_err();
        assert!(err("1:2:0").contains("count 0"), "{}", err("1:2:0"));
        assert!(err("1:2:1").contains("at least 2"));
        assert!(err("1:2:x").contains("count `x`"));
        assert!(err("a:2:3").contains("start `a`"));
        assert!(err("1:inf:3").contains("stop `inf`"));
        assert!(err("0:1:3:log").contains("start > 0"));
        assert!(err("-1:-2:3:log").contains("start > 0"));
        assert!(err("1:2:3:lin").contains("`lin`"));
        assert!(err("1:2").contains("start:stop:count"));
        assert!(err("1,,2").contains("empty value"));
        assert!(err("").contains("empty value"));
        assert!(err("2:2:3").contains("equal"));
        assert!(err("1:2:100000000").contains("more than"));
    }

    #[test]
    fn params_refuse_bad_syntax_and_repeats() {
        let e = Param::parse("masses.m1").unwrap_err().to_string();
        assert!(
            e.starts_with("--param masses.m1: expected PATH=VALUES"),
            "{e}"
        );
        let e = Param::parse("masses.m1=1:2:0").unwrap_err().to_string();
        assert!(e.starts_with("--param masses.m1=1:2:0: range"), "{e}");
        let twice = vec!["masses.m1=1,1".to_string()];
        let e = Grid::parse(&twice, Combine::Grid, vec![DriveDirection::Forward]);
        assert!(e.unwrap_err().to_string().contains("comes twice"));
        let e = Param::parse("drive.direction=forward")
            .unwrap_err()
            .to_string();
        assert!(e.contains("--directions"), "{e}");
        let long = format!("masses.m1=1:2:{}", "9".repeat(5000));
        let e = Param::parse(&long).unwrap_err().to_string();
        assert!(e.len() < 400, "{} chars", e.len());
    }

    fn grid(params: &[&str], combine: Combine, dirs: &[DriveDirection]) -> Grid {
        let params: Vec<String> = params.iter().map(|s| s.to_string()).collect();
        Grid::parse(&params, combine, dirs.to_vec()).unwrap()
    }

    #[test]
    fn grid_order_first_param_outermost_directions_innermost() {
        let g = grid(&["a=1,2", "b=x,y,z"], Combine::Grid, &[Forward, Backward]);
        assert_eq!(g.len(), 12);
        let rows: Vec<(Vec<String>, DriveDirection)> = (0..g.len())
            .map(|i| (g.row(i).values(), g.row(i).direction))
            .collect();
        let mut expected = Vec::new();
        for a in ["1", "2"] {
            for b in ["x", "y", "z"] {
                for d in [Forward, Backward] {
                    expected.push((vec![a.to_string(), b.to_string()], d));
                }
            }
        }
        assert_eq!(rows, expected);
    }

    #[test]
    fn zip_pairs_values_and_needs_equal_lengths() {
        let g = grid(&["a=1,2,3", "b=x,y,z"], Combine::Zip, &[Backward]);
        assert_eq!(g.len(), 3);
        assert_eq!(g.row(1).values(), ["2", "y"]);
        assert_eq!(g.row(2).direction, Backward);
        let params = vec!["a=1,2".to_string(), "b=x,y,z".to_string()];
        let e = Grid::parse(&params, Combine::Zip, vec![Forward]).unwrap_err();
        assert!(matches!(e, GridError::ZipLengths { .. }), "{e}");
        assert!(e.to_string().contains("a has 2, b has 3"), "{e}");
        let params = vec!["a=1,1".to_string()];
        assert!(Grid::parse(&params, Combine::Zip, vec![Forward]).is_err());
        let params = vec!["a=1,2".to_string(), "b=x,x".to_string()];
        assert!(Grid::parse(&params, Combine::Zip, vec![Forward]).is_ok());
        let params = vec!["a=1,1,2".to_string()];
        assert!(Grid::parse(&params, Combine::Zip, vec![Forward]).is_err());
    }

    #[test]
    fn grids_refuse_too_many_rows_repeated_paths_and_directions() {
        let params: Vec<String> = (0..4).map(|i| format!("p{i}=0:1:1000")).collect();
        let e = Grid::parse(&params, Combine::Grid, vec![Forward]).unwrap_err();
        assert!(matches!(e, GridError::TooMany { .. }), "{e}");
        let params = vec!["a=1".to_string(), "a=2".to_string()];
        assert!(Grid::parse(&params, Combine::Grid, vec![Forward]).is_err());
        let params = vec!["a=1".to_string()];
        assert!(Grid::parse(&params, Combine::Grid, vec![]).is_err());
        assert!(Grid::parse(&params, Combine::Grid, vec![Forward, Forward]).is_err());
    }

    #[test]
    fn shards_interleave_and_cover_every_row_once() {
        for n in 1..6 {
            let mut seen = vec![0; 17];
            for k in 1..=n {
                let shard = Shard::parse(&format!("{k}/{n}")).unwrap();
                for i in shard.rows(17) {
                    assert!(shard.holds(i));
                    seen[i] += 1;
                }
            }
            assert!(seen.iter().all(|&c| c == 1), "{n}: {seen:?}");
        }
        for bad in ["0/3", "4/3", "1/0", "1", "a/b", "-1/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_first_point_is_checked_on_the_scenario() {
        let base = Scenario::table1();
        let g = grid(
            &["masses.m1=1e-3,2e-3", "bogus.field=1"],
            Combine::Grid,
            &[Forward],
        );
        let e = g.check(&base).unwrap_err().to_string();
        assert!(e.starts_with("--param bogus.field=1: "), "{e}");
        let g = grid(&["masses.m1=-1,2e-3"], Combine::Grid, &[Forward]);
        assert!(
            g.check(&base)
                .unwrap_err()
                .to_string()
                .contains("masses.m1")
        );
        let g = grid(&["masses.m1=1e-3,-1"], Combine::Grid, &[Forward]);
        assert!(g.check(&base).is_ok());
    }
}
