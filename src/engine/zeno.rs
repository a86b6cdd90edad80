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

/// Remembers the times of the last switches, as (cycle, time within it):
/// the window is far below the ulp of a late absolute time at long periods.
#[derive(Debug, Clone)]
pub struct ZenoGuard {
    times: VecDeque<(u64, f64)>,
    window: f64,
    period: f64,
}

impl ZenoGuard {
    /// A guard for a drive of period `period`.
    pub fn new(period: f64) -> Self {
        Self {
            times: VecDeque::with_capacity(MAX_SWITCHES_IN_WINDOW + 1),
            window: (WINDOW_PERIODS * period).min(MAX_WINDOW),
            period,
        }
    }

    /// Notes a switch at `at`; fails when too many fall within the window.
    pub fn switch(&mut self, at: EventTime, mode: Mode, state: &PhysState) -> Result<(), SimError> {
        self.times.push_back((at.cycle, at.t_cycle));
        if self.times.len() > MAX_SWITCHES_IN_WINDOW {
            self.times.pop_front();
        }
        let (cycle, t_cycle) = self.times[0];
        let elapsed = (at.cycle - cycle) as f64 * self.period + (at.t_cycle - t_cycle);
        if self.times.len() == MAX_SWITCHES_IN_WINDOW && elapsed <= self.window {
            return Err(SimError::Zeno {
                t: at.t,
                count: MAX_SWITCHES_IN_WINDOW,
                window: self.window,
                mode,
                state: *state,
            });
        }
        Ok(())
    }
}
