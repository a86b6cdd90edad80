//! Two Rust ODE crates that locate events, run on stickslip's scenarios
//! through one hybrid loop: diffsol (`tsit45` with root functions) and
//! differential-equations (DOP853 with its `Event` trait).
//!
//! The physics is stickslip's own ([`stickslip::internals`]): each mode's
//! ODE, its guards, the drive's pieces and jumps, and the transition rules.
//! A peer only integrates one mode's ODE from a state until the piece ends
//! or its own root finder locates the first root of the mode's guards
//! ([`PeerSolver`]); [`run_peer`] does the rest, once for both peers, and
//! feeds the report builder the engines feed, so each run gives a
//! [`stickslip::Report`] that `stickslip::verify::compare` reads.
#![deny(missing_docs)]

pub mod de;
pub mod diffsol_peer;
mod hybrid;

pub use hybrid::{Counters, Leg, LegEnd, PeerRun, PeerSolver, run_peer};

/// The peers this crate runs, by the `method` name of their rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// diffsol's explicit Tsitouras 4(5), `tsit45`.
    DiffsolTsit45,
    /// differential-equations' DOP853.
    DeDop853,
}

impl Peer {
    /// Both peers.
    pub const ALL: [Peer; 2] = [Peer::DiffsolTsit45, Peer::DeDop853];

    /// The `method` of its rows.
    pub fn method(self) -> &'static str {
        match self {
            Peer::DiffsolTsit45 => "diffsol-tsit45",
            Peer::DeDop853 => "de-dop853",
        }
    }

    /// The crate and version (the `implementation` of its rows).
    pub fn implementation(self) -> &'static str {
        match self {
            Peer::DiffsolTsit45 => "diffsol 0.20.3",
            Peer::DeDop853 => "differential-equations 0.7.0",
        }
    }

    /// Runs `scenario` (its `model`, `drive`, `solver.rtol`/`atol`) with this peer.
    ///
    /// A panic inside the crate is its failure, in words, as any other.
    pub fn run(self, scenario: &stickslip::Scenario) -> Result<PeerRun, String> {
        let run = std::panic::AssertUnwindSafe(|| match self {
            Peer::DiffsolTsit45 => run_peer(scenario, &mut diffsol_peer::DiffsolTsit45),
            Peer::DeDop853 => run_peer(scenario, &mut de::DeDop853),
        });
        std::panic::catch_unwind(run).unwrap_or_else(|payload| {
            let message = payload
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| payload.downcast_ref::<&str>().copied())
                .unwrap_or("no message");
            Err(format!("{} panicked: {message}", self.implementation()))
        })
    }
}
