//! Chattering (Zeno) detection: a cap on mode switches within a time window.

use std::collections::VecDeque;

use crate::error::SimError;
use crate::vocabulary::EventTime;
use crate::vocabulary::{Mode, PhysState};

/// Switches allowed within one window before the run is stopped.
pub const MAX_SWITCHES_IN_WINDOW: usize = 200;

/// The window, as a fraction of the drive period: 200 switches within a
/// millionth of a period is no physical motion this model can resolve.
pub const WINDOW_PERIODS: f64 = 1e-6;

/// The window's ceiling, s: with a long period (an undriven oscillator run
/// for hours) real reversals can be closer than a millionth of it.
pub const MAX_WINDOW: f64 = 1e-9;

/// Reversals that keep at least this fraction of their first spacing to
/// the last are ringing: an accumulation point shrinks its spacings
/// geometrically, so 200 switches into one end far closer than they began.
pub const RINGING_SPACING: f64 = 0.5;

/// Remembers the times of the last switches, as (cycle, time within it):
/// the window is far below the ulp of a late absolute time at long periods.
#[derive(Debug, Clone)]
pub struct ZenoGuard {
    times: VecDeque<(u64, f64)>,
    /// The mode entered at each remembered switch.
    modes: VecDeque<Mode>,
    window: f64,
    period: f64,
}

impl ZenoGuard {
    /// A guard for a drive of period `period`.
    pub fn new(period: f64) -> Self {
        Self {
            times: VecDeque::with_capacity(MAX_SWITCHES_IN_WINDOW + 1),
            modes: VecDeque::with_capacity(MAX_SWITCHES_IN_WINDOW + 1),
            window: (WINDOW_PERIODS * period).min(MAX_WINDOW),
            period,
        }
    }

    /// Notes a switch at `at` into `mode`; fails when too many fall within
    /// the window: as ringing where they are reversals that keep their
    /// spacing (a mode too fast to follow event by event, but no
    /// accumulation point), else as chattering.
    pub fn switch(&mut self, at: EventTime, mode: Mode, state: &PhysState) -> Result<(), SimError> {
        self.times.push_back((at.cycle, at.t_cycle));
        self.modes.push_back(mode);
        if self.times.len() > MAX_SWITCHES_IN_WINDOW {
            self.times.pop_front();
            self.modes.pop_front();
        }
        let n = self.times.len();
        if n < MAX_SWITCHES_IN_WINDOW || self.since(0, n - 1) > self.window {
            return Ok(());
        }
        let (first, last) = (self.since(0, 1), self.since(n - 2, n - 1));
        if self.reversals_only() && first > 0.0 && last >= RINGING_SPACING * first {
            return Err(SimError::Ringing {
                t: at.t,
                count: MAX_SWITCHES_IN_WINDOW,
                spacing: self.since(0, n - 1) / (n - 1) as f64,
                mode,
                state: *state,
            });
        }
        Err(SimError::Zeno {
            t: at.t,
            count: MAX_SWITCHES_IN_WINDOW,
            window: self.window,
            mode,
            state: *state,
        })
    }

    /// Whether every remembered switch is a reversal: slips that alternate
    /// direction, as a slider swinging on a spring does. Chattering at a
    /// resolution floor touches stick, or re-enters the same slip.
    fn reversals_only(&self) -> bool {
        self.modes
            .iter()
            .zip(self.modes.iter().skip(1))
            .all(|(a, b)| {
                a.direction().is_some()
                    && b.direction()
                        .is_some_and(|d| Some(d.opposite()) == a.direction())
            })
    }

    /// Time from the `i`-th remembered switch to the `j`-th, s.
    fn since(&self, i: usize, j: usize) -> f64 {
        let ((ci, ti), (cj, tj)) = (self.times[i], self.times[j]);
        (cj - ci) as f64 * self.period + (tj - ti)
    }
}
