//! Comparing two reports (issue 14): the events each has and the other
//! lacks, how far apart the shared ones are, and how far the cycle steps
//! differ. The report is the interface: any simulator that writes one
//! (see `schema/`) can be checked against this one, and either engine of
//! this one against the other.

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub mod check;
pub use check::{CheckReport, Invariant, Status, check_outputs};

use crate::report::{CyclesKept, EventsKept, Report};
use crate::vocabulary::{Event, EventKind};

/// How close two reports must be to count as the same result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompareTol {
    /// Two events of one kind match when their times differ by at most this, s.
    pub event_tol: f64,
    /// Largest relative difference of a cycle's step (and the steady step).
    pub step_rtol: f64,
    /// Steps that differ by at most this, m, agree whatever their relative
    /// difference: steps at rounding level (a stalled drive) have none.
    #[serde(default)]
    pub step_atol: f64,
}

impl Default for CompareTol {
    /// `event_tol` 1e-9 s: the engines agree to 4.3e-13 s on 50 cycles of
    /// compliant Table 1 (adaptive at its default `rtol` against exact), an
    /// absolute time keeps only its ulp (1.8e-12 s at t = 1e4 s), and 1e-9 s
    /// is still 1e-6 of the 1 ms period, far below any stick or slip phase,
    /// so it never pairs distinct events. `step_rtol` 1e-9: the same runs'
    /// steps differ by 1.1e-10 relative, a tenth of it.
    fn default() -> Self {
        CompareTol {
            event_tol: 1e-9,
            step_rtol: 1e-9,
            step_atol: 0.0,
        }
    }
}

/// An event as compared: its time and kind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EventAt {
    /// Absolute time, s.
    pub t: f64,
    /// Kind.
    pub kind: EventKind,
}

/// An event found in both reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MatchedEvent {
    /// Kind (the same in both).
    pub kind: EventKind,
    /// Time in the reference, s.
    pub t_reference: f64,
    /// Time in the candidate, s.
    pub t_candidate: f64,
}

/// The largest difference of a step between the reports.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepDiff {
    /// `|candidate - reference|`, m.
    pub abs: f64,
    /// `abs / max(|reference|, |candidate|)`; 0 when both are 0.
    pub rel: f64,
    /// The cycle index where the largest relative difference is (none for
    /// no cycles, or for the steady step).
    pub cycle: Option<u64>,
}

impl StepDiff {
    /// Whether the steps agree to `tol`: within `step_rtol` relative or
    /// `step_atol` absolute.
    pub fn agrees(&self, tol: &CompareTol) -> bool {
        self.rel <= tol.step_rtol || self.abs <= tol.step_atol
    }

    fn of(reference: f64, candidate: f64, cycle: Option<u64>) -> StepDiff {
        let abs = (candidate - reference).abs();
        let scale = reference.abs().max(candidate.abs());
        let rel = if abs == 0.0 { 0.0 } else { abs / scale };
        StepDiff { abs, rel, cycle }
    }
}

/// What differs between a reference report and a candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Events in both, in time order.
    pub matched: Vec<MatchedEvent>,
    /// Events of the reference with no match in the candidate.
    pub missed: Vec<EventAt>,
    /// Events of the candidate with no match in the reference.
    pub extra: Vec<EventAt>,
    /// Largest `|t_candidate - t_reference|` among the matched events, s.
    pub max_event_dt: f64,
    /// Cycles listed by the reference.
    pub reference_cycles: u64,
    /// Cycles listed by the candidate.
    pub candidate_cycles: u64,
    /// Largest difference of a cycle's step, over the cycles both list:
    /// the one furthest beyond the step tolerances compare was given
    /// (the largest relative difference, where `step_atol` is 0).
    pub cycle_step: StepDiff,
    /// Difference of `steady_step`.
    pub steady_step: StepDiff,
}

impl Comparison {
    /// Whether the candidate is the reference's result to `tol` (the
    /// tolerances [`compare`] was given): every event matched, as many
    /// cycles, every step and the steady step agreeing ([`StepDiff::agrees`]).
    pub fn within(&self, tol: &CompareTol) -> bool {
        self.missed.is_empty()
            && self.extra.is_empty()
            && self.max_event_dt <= tol.event_tol
            && self.reference_cycles == self.candidate_cycles
            && self.cycle_step.agrees(tol)
            && self.steady_step.agrees(tol)
    }
}

/// A report that lacks what [`compare`] compares.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CompareError {
    /// The report was thinned (`--events`, `--cycles`, `--events-file`).
    #[error(
        "the {which} report is thinned: it lacks {what}; this needs a report \
         run with `--events all --cycles all` and no `--events-file`"
    )]
    Thinned {
        /// `reference` or `candidate`.
        which: &'static str,
        /// What it left out.
        what: String,
    },
}

/// Refuses a report whose events or cycles are not all in it.
pub fn check_complete(report: &Report, which: &'static str) -> Result<(), CompareError> {
    let Some(thinned) = &report.thinned else {
        return Ok(());
    };
    let mut lacks = Vec::new();
    if thinned.events != EventsKept::All || thinned.events_left_out > 0 {
        lacks.push(format!("{} events", thinned.events_left_out));
    }
    if thinned.events_file.is_some() {
        lacks.push("its events (they are in its events file)".to_string());
    }
    if thinned.cycles != CyclesKept::All || thinned.cycles_left_out > 0 {
        lacks.push(format!("{} cycles", thinned.cycles_left_out));
    }
    if lacks.is_empty() {
        return Ok(());
    }
    Err(CompareError::Thinned {
        which,
        what: lacks.join(" and "),
    })
}

/// Compares `candidate` with `reference`, both complete (see
/// [`check_complete`]).
///
/// Events are matched by a greedy two-pointer merge over the two
/// time-sorted lists: the heads match when their kinds agree and their
/// times differ by at most `tol.event_tol`; otherwise the earlier head
/// (the reference's on a tie) is unmatched and its list moves on. Each
/// event thus matches at most once, in order, in linear time; events are
/// far apart next to any sensible `event_tol`, so greed loses nothing.
/// Cycles are compared by position, over those both list.
///
/// ```
/// use stickslip::verify::{compare, CompareTol};
/// let mut scenario = stickslip::Scenario::table1();
/// scenario.drive.cycles = 3;
/// let report = stickslip::run(&scenario).unwrap();
/// let tol = CompareTol::default();
/// let same = compare(&report, &report, &tol);
/// assert!(same.within(&tol) && same.max_event_dt == 0.0);
/// ```
pub fn compare(reference: &Report, candidate: &Report, tol: &CompareTol) -> Comparison {
    let (matched, missed, extra) = match_events(&reference.events, &candidate.events, tol);
    let max_event_dt = matched
        .iter()
        .map(|m| (m.t_candidate - m.t_reference).abs())
        .fold(0.0, f64::max);
    let cycle_step = reference
        .cycles
        .iter()
        .zip(&candidate.cycles)
        .map(|(r, c)| StepDiff::of(r.step, c.step, Some(r.index)))
        .fold(StepDiff::default(), |a, b| worse(a, b, tol));
    Comparison {
        matched,
        missed,
        extra,
        max_event_dt,
        reference_cycles: reference.cycles.len() as u64,
        candidate_cycles: candidate.cycles.len() as u64,
        cycle_step,
        steady_step: StepDiff::of(reference.steady_step, candidate.steady_step, None),
    }
}

/// The larger difference, relative first; the larger absolute kept apart
/// would name no cycle, so the pair stays that of one cycle. A NaN is worst.
/// The difference further beyond the step tolerances: by `abs` over the
/// larger of `step_rtol` times the steps and `step_atol`, then by `rel`.
fn worse(a: StepDiff, b: StepDiff, tol: &CompareTol) -> StepDiff {
    let excess = |d: &StepDiff| {
        let scale = if d.rel > 0.0 { d.abs / d.rel } else { 0.0 };
        let allowed = (tol.step_rtol * scale).max(tol.step_atol);
        if d.abs == 0.0 {
            0.0
        } else if allowed > 0.0 {
            d.abs / allowed
        } else {
            f64::INFINITY
        }
    };
    let (ea, eb) = (excess(&a), excess(&b));
    if eb > ea
        || b.rel.is_nan()
        || (eb == ea && (b.rel > a.rel || (b.rel == a.rel && b.abs > a.abs)))
    {
        b
    } else {
        a
    }
}

/// The widest event tolerance that cannot pair an event with its
/// neighbour's counterpart: half the smallest gap between two reference
/// events of one kind, and at most a quarter period. The greedy in-order
/// match is unambiguous within it; wider, one missing event can shift the
/// pairing of those after it.
pub fn unambiguous_event_tol(reference: &Report) -> f64 {
    let mut last = std::collections::HashMap::new();
    let mut gap = reference.period / 2.0;
    for e in &reference.events {
        if let Some(t) = last.insert(e.kind, e.t) {
            gap = gap.min(e.t - t);
        }
    }
    gap / 2.0
}

type Matching = (Vec<MatchedEvent>, Vec<EventAt>, Vec<EventAt>);

/// The greedy two-pointer merge of [`compare`].
fn match_events(reference: &[Event], candidate: &[Event], tol: &CompareTol) -> Matching {
    let reference = sorted(reference);
    let candidate = sorted(candidate);
    let (mut matched, mut missed, mut extra) = (Vec::new(), Vec::new(), Vec::new());
    let (mut i, mut j) = (0, 0);
    while i < reference.len() && j < candidate.len() {
        let (r, c) = (reference[i], candidate[j]);
        if r.kind == c.kind && (c.t - r.t).abs() <= tol.event_tol {
            matched.push(MatchedEvent {
                kind: r.kind,
                t_reference: r.t,
                t_candidate: c.t,
            });
            i += 1;
            j += 1;
        } else if r.t <= c.t {
            missed.push(r);
            i += 1;
        } else {
            extra.push(c);
            j += 1;
        }
    }
    missed.extend_from_slice(&reference[i..]);
    extra.extend_from_slice(&candidate[j..]);
    (matched, missed, extra)
}

/// The events' times and kinds in time order (a report lists them so; a
/// foreign report might not).
fn sorted(events: &[Event]) -> Vec<EventAt> {
    let mut at: Vec<EventAt> = events
        .iter()
        .map(|e| EventAt {
            t: e.t,
            kind: e.kind,
        })
        .collect();
    at.sort_by(|a, b| a.t.total_cmp(&b.t));
    at
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vocabulary::Mode;

    fn event(t: f64, kind: EventKind) -> Event {
        Event {
            t,
            cycle: 0,
            t_cycle: t,
            kind,
            mode: Mode::Stick,
            x1: 0.0,
            v1: 0.0,
            x2: 0.0,
            v2: 0.0,
        }
    }

    #[test]
    fn a_different_kind_at_the_same_time_is_missed_and_extra() {
        let tol = CompareTol::default();
        let r = [event(1e-3, EventKind::SlipToStick)];
        let c = [event(1e-3, EventKind::Reversal)];
        let (matched, missed, extra) = match_events(&r, &c, &tol);
        assert!(matched.is_empty());
        assert_eq!(missed[0].kind, EventKind::SlipToStick);
        assert_eq!(extra[0].kind, EventKind::Reversal);
    }

    #[test]
    fn an_extra_event_between_matched_ones_leaves_them_matched() {
        let tol = CompareTol::default();
        let k = EventKind::Impulse;
        let r = [event(0.0, k), event(2e-3, k)];
        let c = [event(0.0, k), event(1e-3, k), event(2e-3 + 5e-10, k)];
        let (matched, missed, extra) = match_events(&r, &c, &tol);
        assert_eq!(matched.len(), 2);
        assert!(missed.is_empty());
        assert_eq!(extra, vec![EventAt { t: 1e-3, kind: k }]);
    }
}
