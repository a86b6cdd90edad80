//! The suite run: each case's reference, each peer at each rtol, measured
//! against it. Until `stickslip::bench` exists this module holds the
//! bench API's `Case`, `Row`, `reference` and `measure` as
//! /work/wt/briefs/bench-api.md fixes them (the same names and columns).

use serde::{Deserialize, Serialize};
use stickslip::scenario::{EngineKind, Method, ModelKind};
use stickslip::verify::{CompareTol, compare};
use stickslip::{Report, Scenario, SimError};
use stickslip_peers::Peer;

/// One scenario of the suite.
pub struct Case {
    pub name: String,
    pub scenario: Scenario,
}

/// The suite this crate runs without `stickslip::bench`: Table 1 rigid and
/// compliant, 20 cycles.
pub fn builtin_suite() -> Vec<Case> {
    [("table1-rigid", ModelKind::Rigid), ("table1-compliant", ModelKind::Compliant)]
        .into_iter()
        .map(|(name, model)| {
            let mut scenario = Scenario::table1();
            scenario.model = model;
            scenario.drive.cycles = 20;
            Case {
                name: name.into(),
                scenario,
            }
        })
        .collect()
}

/// The exact engine's report of `case`.
pub fn reference(case: &Case) -> Result<Report, SimError> {
    let mut scenario = case.scenario.clone();
    scenario.solver.engine = EngineKind::Exact;
    stickslip::run(&scenario)
}

/// One measured run, one CSV row (bench.csv's columns, in order).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    pub scenario: String,
    pub method: String,
    pub implementation: String,
    pub rtol: f64,
    pub step_maps: bool,
    pub events: String,
    pub steady_step_rel_error: f64,
    pub max_event_time_error_s: f64,
    pub missed: u64,
    pub extra: u64,
    pub steps: u64,
    pub rhs_evaluations: u64,
    pub guard_evaluations: u64,
    pub wall_median_s: f64,
    pub wall_min_s: f64,
    pub wall_max_s: f64,
    pub repeats: u32,
    pub error: Option<String>,
}

/// What a run cost.
pub struct Cost {
    pub steps: u64,
    pub rhs_evaluations: u64,
    pub guard_evaluations: u64,
    pub wall_s: Vec<f64>,
}

/// What a run was.
pub struct Label {
    pub method: String,
    pub implementation: String,
    pub rtol: f64,
    pub step_maps: bool,
    pub events: String,
}

impl Row {
    fn labelled(case: &Case, label: Label) -> Row {
        Row {
            scenario: case.name.clone(),
            method: label.method,
            implementation: label.implementation,
            rtol: label.rtol,
            step_maps: label.step_maps,
            events: label.events,
            steady_step_rel_error: f64::NAN,
            max_event_time_error_s: f64::NAN,
            missed: 0,
            extra: 0,
            steps: 0,
            rhs_evaluations: 0,
            guard_evaluations: 0,
            wall_median_s: f64::NAN,
            wall_min_s: f64::NAN,
            wall_max_s: f64::NAN,
            repeats: 0,
            error: None,
        }
    }

    /// The row of a run that failed.
    pub fn failed(case: &Case, label: Label, error: String) -> Row {
        Row {
            error: Some(error),
            ..Row::labelled(case, label)
        }
    }
}

/// The row of `candidate` against `reference`.
pub fn measure(case: &Case, reference: &Report, candidate: &Report, cost: Cost, label: Label) -> Row {
    let c = compare(reference, candidate, &CompareTol::default());
    let mut wall = cost.wall_s.clone();
    wall.sort_by(f64::total_cmp);
    let median = if wall.is_empty() {
        f64::NAN
    } else if wall.len() % 2 == 1 {
        wall[wall.len() / 2]
    } else {
        0.5 * (wall[wall.len() / 2 - 1] + wall[wall.len() / 2])
    };
    Row {
        steady_step_rel_error: c.steady_step.rel,
        max_event_time_error_s: c.max_event_dt,
        missed: c.missed.len() as u64,
        extra: c.extra.len() as u64,
        steps: cost.steps,
        rhs_evaluations: cost.rhs_evaluations,
        guard_evaluations: cost.guard_evaluations,
        wall_median_s: median,
        wall_min_s: wall.first().copied().unwrap_or(f64::NAN),
        wall_max_s: wall.last().copied().unwrap_or(f64::NAN),
        repeats: cost.wall_s.len() as u32,
        ..Row::labelled(case, label)
    }
}

/// What the suite run does.
pub struct Runner {
    pub rtols: Vec<f64>,
    pub repeats: u32,
    /// Also stickslip's own dop853 and tsit5.
    pub ours: bool,
}

/// Who runs a candidate.
#[derive(Clone, Copy)]
enum Candidate {
    Peer(Peer),
    Ours(Method, &'static str),
}

impl Candidate {
    fn label(self, rtol: f64) -> Label {
        let (method, implementation, events) = match self {
            Candidate::Peer(p) => (p.method(), p.implementation(), "endpoints"),
            Candidate::Ours(_, name) => (name, "stickslip", "sampled"),
        };
        Label {
            method: method.into(),
            implementation: implementation.into(),
            rtol,
            step_maps: false,
            events: events.into(),
        }
    }

    fn run(self, scenario: &Scenario) -> Result<Report, String> {
        match self {
            Candidate::Peer(p) => p.run(scenario),
            Candidate::Ours(method, _) => {
                let mut scenario = scenario.clone();
                scenario.solver.method = method;
                scenario.solver.step_maps = false;
                stickslip::run(&scenario).map_err(|e| e.to_string())
            }
        }
    }
}

impl Runner {
    fn candidates(&self) -> Vec<Candidate> {
        let mut all: Vec<Candidate> = Peer::ALL.into_iter().map(Candidate::Peer).collect();
        if self.ours {
            all.push(Candidate::Ours(Method::Dop853, "dop853"));
            all.push(Candidate::Ours(Method::Tsit5, "tsit5"));
        }
        all
    }

    /// Every case, every candidate, every rtol.
    pub fn run_suite(&self) -> Result<Vec<Row>, String> {
        let mut rows = Vec::new();
        for case in builtin_suite() {
            let reference = reference(&case).map_err(|e| format!("{}: reference: {e}", case.name))?;
            for candidate in self.candidates() {
                for &rtol in &self.rtols {
                    let row = self.point(&case, &reference, candidate, rtol);
                    eprintln!(
                        "{} {} rtol {:e}: event error {:.2e} s, steady step {:.2e}, missed {} extra {}, {} rhs, {:.2e} s{}",
                        row.scenario,
                        row.method,
                        rtol,
                        row.max_event_time_error_s,
                        row.steady_step_rel_error,
                        row.missed,
                        row.extra,
                        row.rhs_evaluations,
                        row.wall_median_s,
                        row.error.as_deref().map_or(String::new(), |e| format!(" ERROR {e}")),
                    );
                    rows.push(row);
                }
            }
        }
        Ok(rows)
    }

    /// One candidate at one rtol, `repeats` times (the runs are
    /// deterministic: the first one's report is measured).
    fn point(&self, case: &Case, reference: &Report, candidate: Candidate, rtol: f64) -> Row {
        let mut scenario = case.scenario.clone();
        scenario.solver.rtol = rtol;
        let mut wall = Vec::new();
        let mut first = None;
        for _ in 0..self.repeats {
            match candidate.run(&scenario) {
                Ok(report) => {
                    wall.push(report.stats.wall_time_s);
                    first.get_or_insert(report);
                }
                Err(e) => return Row::failed(case, candidate.label(rtol), e),
            }
        }
        let report = first.expect("repeats > 0");
        let cost = Cost {
            steps: report.stats.steps_accepted + report.stats.steps_rejected,
            rhs_evaluations: report.stats.rhs_evaluations,
            guard_evaluations: report.stats.guard_evaluations,
            wall_s: wall,
        };
        measure(case, reference, &report, cost, candidate.label(rtol))
    }
}
