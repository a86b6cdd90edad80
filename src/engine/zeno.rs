//! Chattering (Zeno) detection: a cap on mode switches within a time window.

use std::collections::VecDeque;

use crate::error::SimError;
use crate::model::{Mode, PhysState};

/// Switches allowed within one window before the run is stopped.
pub const MAX_SWITCHES_IN_WINDOW: usize = 200;

/// The window, as a fraction of the drive period: 200 switches within a
/// millionth of a period is no physical motion this model can resolve.
pub const WINDOW_PERIODS: f64 = 1e-6;

/// The window's ceiling, s: with a long period (an undriven oscillator run
/// for hours) real reversals can be closer than a millionth of it.
pub const MAX_WINDOW: f64 = 1e-9;

/// Remembers the times of the last switches.
#[derive(Debug, Clone)]
pub struct ZenoGuard {
    times: VecDeque<f64>,
    window: f64,
}

impl ZenoGuard {
    /// A guard for a drive of period `period`.
    pub fn new(period: f64) -> Self {
        Self {
            times: VecDeque::with_capacity(MAX_SWITCHES_IN_WINDOW + 1),
            window: (WINDOW_PERIODS * period).min(MAX_WINDOW),
        }
    }

    /// Notes a switch at `t`; fails when too many fall within the window.
    pub fn switch(&mut self, t: f64, mode: Mode, state: &PhysState) -> Result<(), SimError> {
        self.times.push_back(t);
        if self.times.len() > MAX_SWITCHES_IN_WINDOW {
            self.times.pop_front();
        }
        let oldest = self.times[0];
        if self.times.len() == MAX_SWITCHES_IN_WINDOW && t - oldest <= self.window {
            return Err(SimError::Zeno {
                t,
                count: MAX_SWITCHES_IN_WINDOW,
                window: self.window,
                mode,
                state: *state,
            });
        }
        Ok(())
    }
}
