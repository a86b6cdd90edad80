//! The trajectory: `t, u, V, xp, x1, x2, v1, v2, mode` (MODEL.md §7).

use std::fmt::Write as _;

use crate::drive::Piece;
use crate::engine::Observer;
use crate::model::{Mode, PhysState};

/// Dense-output points recorded inside each integrator step. Inside the RC
/// transient steps are at most 2 tau, so slips get a point every tau/2.
pub const INTERIOR_POINTS: usize = 3;

/// One row of the trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    /// Time, s.
    pub t: f64,
    /// Generator voltage, V.
    pub u: f64,
    /// Stack voltage, V.
    pub v: f64,
    /// Free elongation, m.
    pub xp: f64,
    /// Mode at this point.
    pub mode: Mode,
    /// Positions and velocities.
    pub state: PhysState,
}

/// Collects the trajectory: every step's end, interior points, and both
/// sides of every event and jump (two rows at the same `t`).
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// Rows in time order.
    pub rows: Vec<TrajectoryRow>,
}

impl Observer for Trajectory {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        let (v, _, _) = piece.voltage(t);
        self.rows.push(TrajectoryRow {
            t,
            u: piece.generator(t),
            v,
            xp: piece.gain * v,
            mode,
            state: *x,
        });
    }

    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        for i in 1..=INTERIOR_POINTS {
            let t = t0 + (t1 - t0) * (i as f64 / (INTERIOR_POINTS + 1) as f64);
            self.record(t, piece, mode, &dense(t));
        }
    }
}

impl Trajectory {
    /// CSV text with a header. Numbers are printed in Rust's shortest
    /// round-trip form, so they read back to the same bits.
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(self.rows.len() * 160 + 64);
        out.push_str("t,u,V,xp,x1,x2,v1,v2,mode\n");
        for r in &self.rows {
            let s = &r.state;
            let _ = writeln!(
                out,
                "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}",
                r.t, r.u, r.v, r.xp, s.x1, s.x2, s.v1, s.v2, r.mode
            );
        }
        out
    }
}
