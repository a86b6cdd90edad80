//! Steady velocity against the drive's frequency and amplitude, and the
//! threshold amplitude below which the slider never slips
//! (`stickslip response`).

use rayon::prelude::*;

use super::bisect::{Cycles, Settled, StudyError, bisect, check_tol, settle};
use super::thrust::number;
use super::{Row, steady, vary, with_direction};
use crate::friction::Friction;
use crate::scenario::{DriveDirection, ModelKind, Scenario, Shape};
use crate::vocabulary::Direction;

/// The varied path of a frequency axis.
pub const FREQUENCY_PATH: &str = "drive.frequency";
/// The varied path of an amplitude axis.
pub const AMPLITUDE_PATH: &str = "drive.amplitude";

/// The options of [`response`].
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseOptions {
    /// Frequencies, Hz; empty: the scenario's (and no frequency column).
    pub frequencies: Vec<f64>,
    /// Amplitudes, V; empty: the scenario's (and no amplitude column).
    pub amplitudes: Vec<f64>,
    /// The drive directions; empty means the scenario's own.
    pub directions: Vec<DriveDirection>,
    /// How long each point runs.
    pub cycles: Cycles,
}

/// One point of a response curve.
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseRow {
    /// `drive.frequency` where varied, Hz.
    pub frequency: Option<f64>,
    /// `drive.amplitude` where varied, V.
    pub amplitude: Option<f64>,
    /// The drive direction.
    pub direction: DriveDirection,
    /// The steady state and the cycles run, or why the point failed.
    pub outcome: Result<Settled, String>,
}

impl ResponseRow {
    /// The CSV row: the varied values, and with `cycles_column` the cycles run.
    pub fn to_row(&self, cycles_column: bool) -> Row {
        let values: Vec<String> = [self.frequency, self.amplitude]
            .into_iter()
            .flatten()
            .map(number)
            .collect();
        Settled::row(values, self.direction, &self.outcome, cycles_column)
    }
}

/// The rows of [`response`] and the CSV's paths.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// The varied paths, in column order.
    pub paths: Vec<&'static str>,
    /// Frequency (outer) by amplitude, each point in every direction.
    pub rows: Vec<ResponseRow>,
    /// Whether the CSV has a `drive.cycles` column (points settled).
    pub cycles_column: bool,
}

/// Steady velocity over the grid of `opts.frequencies` by
/// `opts.amplitudes`, in each direction. Points run in parallel, each a
/// whole run of its own: the rows do not depend on the thread count. A
/// failed point fills its row's error and does not stop the study.
///
/// ```
/// use stickslip::studies::{ResponseOptions, Cycles, response};
/// let mut s = stickslip::Scenario::table1();
/// s.drive.cycles = 3;
/// let opts = ResponseOptions {
///     frequencies: vec![500.0, 1000.0],
///     amplitudes: vec![],
///     directions: vec![],
///     cycles: Cycles::AsGiven,
/// };
/// let r = response(&s, &opts)?;
/// let v: Vec<f64> = r.rows.iter().map(|r| r.outcome.as_ref().unwrap().steady.steady_velocity).collect();
/// // The step hardly depends on the frequency here, so velocity nearly doubles.
/// assert!(v[1] > 1.9 * v[0]);
/// # Ok::<(), stickslip::studies::StudyError>(())
/// ```
pub fn response(scenario: &Scenario, opts: &ResponseOptions) -> Result<Response, StudyError> {
    opts.cycles.check()?;
    let directions = directions_of(scenario, &opts.directions);
    let axis = |values: &[f64]| -> Vec<Option<f64>> {
        if values.is_empty() {
            vec![None]
        } else {
            values.iter().copied().map(Some).collect()
        }
    };
    let mut grid = Vec::new();
    for f in axis(&opts.frequencies) {
        for u in axis(&opts.amplitudes) {
            for &d in &directions {
                grid.push((f, u, d));
            }
        }
    }
    let rows = grid
        .into_par_iter()
        .map(|(frequency, amplitude, direction)| ResponseRow {
            frequency,
            amplitude,
            direction,
            outcome: point(scenario, frequency, amplitude, direction, opts.cycles),
        })
        .collect();
    let mut paths = Vec::new();
    if !opts.frequencies.is_empty() {
        paths.push(FREQUENCY_PATH);
    }
    if !opts.amplitudes.is_empty() {
        paths.push(AMPLITUDE_PATH);
    }
    let cycles_column = matches!(opts.cycles, Cycles::SettleUpTo(_));
    if cycles_column {
        paths.push("drive.cycles");
    }
    Ok(Response {
        paths,
        rows,
        cycles_column,
    })
}

fn point(
    scenario: &Scenario,
    frequency: Option<f64>,
    amplitude: Option<f64>,
    direction: DriveDirection,
    cycles: Cycles,
) -> Result<Settled, String> {
    let values: Vec<(&str, String)> = [(FREQUENCY_PATH, frequency), (AMPLITUDE_PATH, amplitude)]
        .into_iter()
        .filter_map(|(p, v)| v.map(|v| (p, number(v))))
        .collect();
    let sets: Vec<(&str, &str)> = values.iter().map(|(p, v)| (*p, v.as_str())).collect();
    let s = vary(&with_direction(scenario, direction), &sets).map_err(|e| e.to_string())?;
    settle(&s, cycles).map_err(|e| e.to_string())
}

fn directions_of(scenario: &Scenario, given: &[DriveDirection]) -> Vec<DriveDirection> {
    if given.is_empty() {
        vec![scenario.drive.direction]
    } else {
        given.to_vec()
    }
}

/// The options of [`threshold`].
#[derive(Debug, Clone, PartialEq)]
pub struct ThresholdOptions {
    /// Relative tolerance: the bracket ends at `hi - lo <= tol * hi`.
    pub tol: f64,
    /// The drive directions; empty means the scenario's own.
    pub directions: Vec<DriveDirection>,
}

impl Default for ThresholdOptions {
    fn default() -> Self {
        Self {
            tol: 1e-6,
            directions: Vec::new(),
        }
    }
}

/// The threshold amplitude of one direction.
///
/// "Slips" means the run (the scenario's cycles, from its start) has at
/// least one event: every slip from rest begins with a `stick_to_slip` or
/// an `impulse` event, located exactly, however small the slip; a
/// displacement would not tell a 1e-30 m slip from none. The threshold is
/// the largest amplitude at which the run has no event.
#[derive(Debug, Clone, PartialEq)]
pub struct Threshold {
    /// The drive direction.
    pub direction: DriveDirection,
    /// The bracket's midpoint, V.
    pub amplitude: f64,
    /// `(lo, hi)`, V: no slip at `lo`, a slip at `hi`, `hi - lo <= tol * hi`.
    /// `lo = 0` with no `hi - lo` bound when it slips at every amplitude
    /// tried down to `hi` (an ideal edge's impulse moves it at any).
    pub bracket: (f64, f64),
    /// The relative tolerance asked for.
    pub tol: f64,
    /// [`rigid_threshold`] of the scenario, where it applies.
    pub closed_form: Option<f64>,
    /// Runs the search took.
    pub runs: usize,
}

/// Halvings of the first guess before the search calls the threshold 0.
const MOST_HALVINGS: u32 = 64;
/// Doublings of the first guess before the search gives up.
const MOST_DOUBLINGS: u32 = 64;

/// The threshold amplitude of `scenario` (its frequency, shape and cycles)
/// in each direction, by bracketing from the scenario's amplitude and
/// bisection. Amplitudes searched are `>= 0`.
///
/// ```
/// use stickslip::studies::{ThresholdOptions, threshold};
/// let mut s = stickslip::Scenario::table1();
/// s.drive.rise_fraction = 0.5;
/// s.drive.cycles = 3;
/// let t = &threshold(&s, &ThresholdOptions { tol: 1e-4, ..Default::default() })?[0];
/// let closed = t.closed_form.unwrap();
/// assert!(t.bracket.0 <= closed && closed <= t.bracket.1);
/// # Ok::<(), stickslip::studies::StudyError>(())
/// ```
pub fn threshold(
    scenario: &Scenario,
    opts: &ThresholdOptions,
) -> Result<Vec<Threshold>, StudyError> {
    check_tol(opts.tol)?;
    directions_of(scenario, &opts.directions)
        .par_iter()
        .map(|&d| one_threshold(&with_direction(scenario, d), opts.tol))
        .collect()
}

fn one_threshold(scenario: &Scenario, tol: f64) -> Result<Threshold, StudyError> {
    let mut runs = 0;
    let mut slips = |u: f64| -> Result<bool, StudyError> {
        runs += 1;
        let s = vary(scenario, &[(AMPLITUDE_PATH, &number(u))])?;
        let p = steady(&s).map_err(|source| StudyError::Run {
            at: format!("{AMPLITUDE_PATH} = {}", number(u)),
            source,
        })?;
        Ok(p.events_per_cycle > 0.0)
    };
    if slips(0.0)? {
        return Err(StudyError::NotFound(
            "the slider slips with no drive (drive.amplitude = 0): no threshold; \
             check the load, incline and initial state"
                .into(),
        ));
    }
    let guess = match scenario.drive.amplitude.abs() {
        u if u > 0.0 => u,
        _ => 1.0,
    };
    let bracket = if slips(guess)? {
        let mut hi = guess;
        let mut found = None;
        for _ in 0..MOST_HALVINGS {
            if !slips(hi / 2.0)? {
                found = Some((hi / 2.0, hi));
                break;
            }
            hi /= 2.0;
        }
        match found {
            Some(b) => bisect(b, tol, &mut slips)?,
            None => (0.0, hi),
        }
    } else {
        let mut lo = guess;
        let mut found = None;
        for _ in 0..MOST_DOUBLINGS {
            if slips(lo * 2.0)? {
                found = Some((lo, lo * 2.0));
                break;
            }
            lo *= 2.0;
        }
        let b = found.ok_or_else(|| {
            StudyError::NotFound(format!("no slip up to drive.amplitude = {:e} V", lo))
        })?;
        bisect(b, tol, &mut slips)?
    };
    Ok(Threshold {
        direction: scenario.drive.direction,
        amplitude: bracket.0 + (bracket.1 - bracket.0) / 2.0,
        bracket,
        tol,
        closed_form: rigid_threshold(scenario),
        runs,
    })
}

/// The threshold amplitude `U*` of the rigid model in closed form, where
/// one exists: a sawtooth from rest (no `initial` section), no supports.
/// `None` elsewhere (the compliant model, `step`, `pwl`, supports), and
/// where the slider slides with no drive at all.
///
/// At rest the force friction must supply is `m1 xp'' - F_ext` (MODEL.md
/// §4, `F_ext = load + M g sin(incline)`), and `xp'' = n d33 V''`. On a
/// linear piece of `u` with slope `b`, `tau V''' = -V''`: `V''` decays as
/// `e^{-s/tau}` and jumps by (slope change)/`tau` at each corner, so its
/// extremes over the run are the values just after the corners, and all
/// are proportional to `U`. With `P+`, `P-` the largest `V''` and `-V''`
/// per volt over the run's corners, the slider stays iff
/// `m1 n d33 U P+ - F_ext <= Fs_forward` and
/// `F_ext + m1 n d33 U P- <= Fs_backward` (equality holds: MODEL.md §4), so
/// `U* = min((Fs_f + F_ext) / (m1 n d33 P+), (Fs_b - F_ext) / (m1 n d33 P-))`.
/// With a jump of `u` (`rise_fraction = 0`) or `tau = 0` (a corner of `u`
/// is then a jump of `xp'`), the impulse moves the slider at any
/// amplitude: `U* = 0`.
pub fn rigid_threshold(s: &Scenario) -> Option<f64> {
    let sp = &s.supports;
    let at_rest = s.initial.is_none() && [sp.k1, sp.c1, sp.k3, sp.c3] == [0.0; 4];
    if s.model != ModelKind::Rigid || !at_rest || s.drive.shape != Shape::Sawtooth {
        return None;
    }
    let friction = Friction::of(s);
    let (fs_f, fs_b) = (
        friction.static_limit(Direction::Forward),
        friction.static_limit(Direction::Backward),
    );
    let m = s.masses.m1 + s.masses.m2;
    let f_ext = s.environment.load + m * s.environment.g * s.environment.incline.sin();
    if -f_ext > fs_f || f_ext > fs_b {
        return None;
    }
    let (r, t, tau) = (s.drive.rise_fraction, s.period(), s.tau());
    let forward = s.drive.direction == DriveDirection::Forward;
    // The first jump of a backward ideal sawtooth comes at t = T.
    if r == 0.0 && (forward || s.drive.cycles >= 2) {
        return Some(0.0);
    }
    if r <= 0.0 || r >= 1.0 {
        return None;
    }
    if tau == 0.0 {
        return Some(0.0);
    }
    let (pos, neg) = vdd_peaks(r, t, tau, forward, s.drive.cycles);
    let k = s.masses.m1 * s.gain();
    let limit = |force: f64, peak: f64| {
        if peak > 0.0 {
            force / (k * peak)
        } else {
            f64::INFINITY
        }
    };
    Some(limit(fs_f + f_ext, pos).min(limit(fs_b - f_ext, neg)))
}

/// The largest `V''` and `-V''` per volt just after the corners of the
/// run's `cycles` sawtooth periods (rise fraction `r` in (0, 1)).
fn vdd_peaks(r: f64, t: f64, tau: f64, forward: bool, cycles: u64) -> (f64, f64) {
    let (fast, slow) = (1.0 / (r * t), 1.0 / ((1.0 - r) * t));
    let pieces = if forward {
        [(fast, r * t), (-slow, (1.0 - r) * t)]
    } else {
        [(slow, (1.0 - r) * t), (-fast, r * t)]
    };
    let (mut vdd, mut slope) = (0.0f64, 0.0);
    let (mut pos, mut neg) = (0.0f64, 0.0f64);
    for _ in 0..cycles {
        let before = (pos, neg);
        for (next, length) in pieces {
            vdd += (next - slope) / tau;
            slope = next;
            pos = pos.max(vdd);
            neg = neg.max(-vdd);
            vdd *= (-length / tau).exp();
        }
        // The corner values converge geometrically; once a whole cycle
        // raises neither peak by a bit, no later one does.
        if (pos, neg) == before {
            break;
        }
    }
    (pos, neg)
}
