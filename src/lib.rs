//! Exact hybrid simulation of piezoelectric inertial stick-slip drives.
//!
//! A scenario ([`Scenario`], the JSON file of `docs/MODEL.md` §9) describes
//! the device, the drive and the solver; [`run`] simulates it and returns a
//! [`Report`]: each cycle's step, the velocities, every event (impulse,
//! stick to slip, slip to stick, reversal) with its time and state, and
//! statistics. Every stick/slip switch is an event located exactly; a
//! scenario outside an engine's domain is refused with a [`SimError`] that
//! names the range left and what to change.
//!
//! ```
//! use stickslip::{Scenario, scenario::EngineKind, vocabulary::EventKind};
//!
//! // The paper's Table 1 device, 20 cycles, on the exact engine.
//! let mut scenario = Scenario::table1();
//! scenario.drive.cycles = 20;
//! scenario.solver.engine = EngineKind::Exact;
//! let report = stickslip::run(&scenario)?;
//!
//! // Each cycle starts with the edge's impulse: v2 jumps by m1/M n d33 U / tau.
//! assert_eq!(report.events[0].kind, EventKind::Impulse);
//! // The adaptive engine integrates the rigid slip exactly too: the same step to 1e-14.
//! scenario.solver.engine = EngineKind::Adaptive;
//! let adaptive = stickslip::run(&scenario)?;
//! assert!((report.steady_step - adaptive.steady_step).abs() < 1e-14 * report.steady_step);
//! # Ok::<(), stickslip::SimError>(())
//! ```
//!
//! To watch a long run without holding it, hand an [`engine::Observer`] to
//! [`run_streamed`]; [`run_with_trajectory`] also returns the trajectory.
//! The command line (`stickslip run`) is the `cli` feature, on by default.
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod bench;
pub mod error;
pub mod report;
pub mod scenario;
pub mod studies;
pub mod verify;
pub mod vocabulary;

// The machinery under `run`: its items are for the crate itself, and for
// its own tests and benches through [`internals`].
pub(crate) mod drive;
pub(crate) mod engine;
pub(crate) mod friction;
pub(crate) mod integrators;
pub(crate) mod model;

mod runner;

pub use engine::{Collect, CycleBoundary, NoTrajectory, Observer, RunEnd, RunOutput, Tee};
pub use error::SimError;
pub use report::{CappedTrajectory, Report, Trajectory};
pub use runner::{header, run, run_kept, run_observed, run_streamed, run_with_trajectory};
pub use scenario::{Scenario, ScenarioError};

/// Not part of the public API: the engines' parts, for this crate's own
/// integration tests, conformance suite and benches. Anything here may
/// change without notice.
#[doc(hidden)]
pub mod internals {
    /// The drive and its pieces.
    pub mod drive {
        pub use crate::drive::{Drive, Jump, Piece};
    }
    /// The contact.
    pub mod friction {
        pub use crate::friction::Friction;
    }
    /// The models, their guards and linear forms.
    pub mod model {
        pub use crate::model::{Compliant, Guard, GuardForm, HybridModel, LinearForm, Rigid};
    }
    /// The integrators and what a conformance test drives them by.
    pub mod integrators {
        pub use crate::integrators::{
            DenseProjection, Dop853, Dopri5, Integrator, LADDER_PER_OCTAVE, Ladder, OdeSystem,
            StepOutcome, Tolerance, Tsit5, Vern7,
        };
    }
    /// The adaptive engine's loop and constants, the exact engine's domain.
    pub mod engine {
        pub use crate::engine::{
            EngineConfig, GUARD_SAMPLES_PER_STEP, NoTrajectory, Observer, RunEnd, RunOutput,
            STEP_FLOOR_ULPS, Stats, Tee, simulate,
        };
        /// The transition rules (MODEL.md §6): what mode follows which
        /// crossing, for the `peers/` crate's hybrid loop.
        pub mod transitions {
            pub use crate::engine::transitions::{
                ROUNDING_ULPS, guard_value, mode_after, mode_at_rest, mode_of_state,
            };
        }
        /// Bracketed root location.
        pub mod locate {
            pub use crate::engine::locate::locate;
        }
        /// The exact engine.
        pub mod exact {
            /// Its domain checks.
            pub mod domain {
                pub use crate::engine::exact::domain::{
                    BASIS_ROUNDING, EDGE_ROUNDING, EDGE_ULPS, transient_resolution,
                };
            }
        }
    }
}

/// The README's examples, run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
