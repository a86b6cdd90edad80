//! The suite run: `stickslip::bench::builtin_suite()`, each case's
//! reference, each peer at each rtol measured against it by
//! `stickslip::bench::measure`, in the rows `stickslip bench --include`
//! reads.

use std::time::Instant;

use stickslip::Report;
use stickslip::bench::{self, Case, Cost, Label, Row};
use stickslip::scenario::Method;
use stickslip_peers::Peer;

/// What the suite run does.
pub struct Runner {
    /// The tolerances, loosest first.
    pub rtols: Vec<f64>,
    /// Runs per point (the wall time is their median).
    pub repeats: u32,
    /// Also stickslip's own dop853 and tsit5, with step maps on and off.
    pub ours: bool,
}

/// A peer's label at `rtol`: it checks guards at step ends only.
fn label(peer: Peer, rtol: f64) -> Label {
    Label {
        method: peer.method().into(),
        implementation: peer.implementation().into(),
        rtol,
        step_maps: false,
        events: "endpoints".into(),
    }
}

impl Runner {
    /// Every case, every peer (and with `ours`, stickslip's methods), every rtol.
    pub fn run_suite(&self) -> Result<Vec<Row>, String> {
        let mut rows = Vec::new();
        for case in bench::builtin_suite() {
            let reference =
                bench::reference(&case).map_err(|e| format!("{}: reference: {e}", case.name))?;
            for peer in Peer::ALL {
                for &rtol in &self.rtols {
                    rows.push(progress(self.point(&case, &reference, peer, rtol)));
                }
            }
            if self.ours {
                let ours = [Method::Dop853, Method::Tsit5].map(bench::Candidate::Adaptive);
                for spec in bench::plan(&ours, &self.rtols, &bench::variants()) {
                    rows.push(progress(bench::run_spec(
                        &case,
                        &reference,
                        &spec,
                        self.repeats,
                    )));
                }
            }
        }
        Ok(rows)
    }

    /// One peer at one rtol, `repeats` times one after the other, timed
    /// as `stickslip bench` times its own runs (the whole run, report
    /// included); the runs are deterministic, the first one is measured.
    fn point(&self, case: &Case, reference: &Report, peer: Peer, rtol: f64) -> Row {
        let mut scenario = case.scenario.clone();
        scenario.solver.rtol = rtol;
        let mut wall_s = Vec::new();
        let mut first: Option<Report> = None;
        for _ in 0..self.repeats.max(1) {
            let start = Instant::now();
            let report = match peer.run(&scenario) {
                Ok(report) => report,
                Err(e) => return bench::failed(case, label(peer, rtol), e),
            };
            wall_s.push(start.elapsed().as_secs_f64());
            match &first {
                None => first = Some(report),
                Some(f) if f.events == report.events && f.cycles == report.cycles => {}
                Some(_) => {
                    let message = "repeats differ: the run is not deterministic".to_string();
                    return bench::failed(case, label(peer, rtol), message);
                }
            }
        }
        let report = first.expect("at least one repeat");
        let cost = Cost::of(&report, wall_s);
        bench::measure(case, reference, &report, cost, label(peer, rtol))
    }
}

/// The row, with one line of progress on stderr.
fn progress(row: Row) -> Row {
    eprintln!(
        "{} {} rtol {:e}{}: event error {:.2e} s, steady step {:.2e}, missed {} extra {}, {} rhs, {:.3e} s{}",
        row.scenario,
        row.method,
        row.rtol,
        if row.step_maps { " maps" } else { "" },
        row.max_event_time_error_s,
        row.steady_step_rel_error,
        row.missed,
        row.extra,
        row.rhs_evaluations,
        row.wall_median_s,
        row.error
            .as_deref()
            .map_or(String::new(), |e| format!(" ERROR {e}")),
    );
    row
}
