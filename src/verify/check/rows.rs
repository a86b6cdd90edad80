//! What the library's physics says at one trajectory row: the drive piece
//! the row lies on, the free elongation there, and the guard of the row's
//! mode (the held slider's non-friction force in stick, `v2` in slip) with
//! its rate, all from the model's own linear description (one source of
//! truth: nothing here re-derives a force).

use nalgebra::SVector;

use super::U;
use crate::drive::{Drive, Piece};
use crate::engine::exact::linear::{TAYLOR_TERMS, sub_step_of};
use crate::model::{Compliant, LinearModel, Rigid, drive_terms};
use crate::report::TrajectoryRow;
use crate::vocabulary::{Mode, PhysState};

/// A model the checker reads rows with.
pub(crate) trait Checked<const N: usize, const K: usize>: LinearModel<N, K> {
    /// Index of the total momentum `m1 v1 + m2 v2` among the slip mode's
    /// coordinates (both models integrate it: `model/rigid.rs`, `model/compliant.rs`).
    const MOMENTUM: usize;
}

impl Checked<2, 5> for Rigid {
    const MOMENTUM: usize = 1;
}

impl Checked<4, 7> for Compliant {
    const MOMENTUM: usize = 3;
}

/// The drive pieces of a run, walked in time order alongside the rows.
pub(crate) struct Walk<'a> {
    drive: &'a Drive,
    current: Piece,
    next: Option<Piece>,
}

impl<'a> Walk<'a> {
    /// From before t = 0 (the rest piece, `u = V = 0`).
    pub(crate) fn new(drive: &'a Drive) -> Self {
        Self {
            drive,
            current: drive.rest_piece(),
            next: Some(drive.first_piece()),
        }
    }

    /// The pieces a row at `t` may lie on: one, or at a breakpoint the
    /// pieces on both sides (the trajectory holds a row on each side of a
    /// jump, and a row there may have been evaluated on either). "At" is
    /// to within `4u|t|`: a step that ends on a corner writes `t0 + s`,
    /// which may round an ulp past the breakpoint's own absolute time.
    /// Times must come in order; an earlier time gets the current piece.
    pub(crate) fn at(&mut self, t: f64) -> (Piece, Option<Piece>) {
        let slack = 4.0 * U * t.abs();
        while t > self.current.t1 + slack {
            let Some(next) = self.next else { break };
            self.current = next;
            self.next = self.drive.next_piece(&next);
        }
        if (t - self.current.t1).abs() <= slack {
            (self.current, self.next)
        } else {
            (self.current, None)
        }
    }
}

/// The library's physics at one row on one piece.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Physics {
    /// Free elongation's rate, m/s.
    pub xp_dot: f64,
    /// Its second derivative, m/s^2.
    pub xp_ddot: f64,
    /// Scale of the rounding of `xp` as evaluated (the sum of the terms'
    /// magnitudes of the closed form `V = v0 + (a - v0) g + b tau (x - g)`), m.
    pub xp_terms: f64,
    /// Same for `xp'` (`(a - v0) e / tau + b g`), m/s.
    pub xp_dot_terms: f64,
    /// The guard quantity: in stick the held slider's non-friction force,
    /// N; in slip `v2`, m/s; from the model's functional of the row.
    pub guard: f64,
    /// Its rate along the mode's flow, N/s or m/s^2.
    pub guard_rate: f64,
    /// Its rate through the drive terms alone (how it moves when only the
    /// time is rounded), N/s or m/s^2.
    pub guard_drive_rate: f64,
    /// Bound on the difference between this evaluation and the engine's
    /// (both round the functional's terms; the row's state carries the
    /// rounding of its own values), N or m/s.
    pub guard_rounding: f64,
    /// `sum_j |c_j| (|A| |z|)_j`, N/s or m/s^2: times a step's length, the
    /// scale of the terms of the step's update of the guard, which rounds
    /// by `gamma_K` of them.
    pub rate_terms: f64,
    /// `sum_j |c_j| e_j` over the mode's coordinates, `e_j` the model's
    /// error scale (`atol` in each coordinate's unit): the guard's change
    /// per unit of the integrator's error measure.
    pub guard_gradient: f64,
    /// The total momentum's rate in slip (friction, supports, load,
    /// weight), N; `None` in stick.
    pub momentum_rate: Option<f64>,
    /// `sum_j |c_j| (|A|^n |z|)_j / n!`, `n = 0..SERIES_TERMS`: the guard's
    /// share of the Taylor terms of `exp(A s) z` (balancing-invariant:
    /// `|D c| |D^-1 A D|^n |D^-1 z| = |c| |A|^n |z|`).
    pub series: [f64; SERIES_TERMS],
    /// The exact engine's sub-step on the row's mode and piece
    /// (`exact/linear.rs`): its guard polynomials span it whatever the
    /// rows' spacing.
    pub sub_step: f64,
}

/// Terms of [`Physics::series`]: twice the exact engine's `TAYLOR_TERMS`,
/// since it is summed at twice a step (`propagator_rounding`).
pub(crate) const SERIES_TERMS: usize = 2 * TAYLOR_TERMS;

/// [`Physics`] of `row` on `piece`.
pub(crate) fn physics<M: Checked<N, K>, const N: usize, const K: usize>(
    model: &M,
    piece: &Piece,
    row: &TrajectoryRow,
) -> Physics {
    let mode = row.mode;
    let s = row.t - piece.t0;
    let k = piece.kinematics_local(s);
    let y = model.coords(mode, piece, s, &row.state);
    let w = drive_terms(piece, s);
    let mut z = SVector::<f64, K>::zeros();
    for j in 0..N {
        z[j] = y[j];
    }
    for j in 0..3 {
        z[N + j] = w[j];
    }
    let c = match mode {
        Mode::Stick => model.force_functional(mode, piece),
        Mode::SlipForward | Mode::SlipBackward => model.velocity_functional(mode, piece),
    };
    let a = model.augmented_matrix(mode, piece);
    let dz = a * z;
    let abs_dz = a.abs() * z.abs();
    let rate_terms: f64 = (0..K).map(|j| c[j].abs() * abs_dz[j]).sum();
    let guard = c.dot(&z);
    let guard_rate = c.dot(&dz);
    let guard_drive_rate: f64 = (N..K).map(|j| c[j] * dz[j]).sum();
    let terms: f64 = (0..K).map(|j| (c[j] * z[j]).abs()).sum();
    // Each evaluation of a K-term functional rounds by gamma_K (K u) of its
    // terms' magnitudes, ours and the engine's: 2 K u. The row's values are
    // the engine's rounded twice (the frame's shift, the coordinates'
    // inverse): 2 u of each, carried through the coordinates' gradient.
    let rounding =
        2.0 * K as f64 * U * terms + state_rounding(model, mode, piece, s, &row.state, &c);
    let momentum_rate = mode
        .direction()
        .map(|_| model.rhs(mode, piece, s, &y)[M::MOMENTUM]);
    let (xp_terms, xp_dot_terms) = drive_scales(piece, s);
    let scale = model.error_scale(mode);
    let guard_gradient = (0..N).map(|j| c[j].abs() * scale[j]).sum();
    let abs_a = a.abs();
    let abs_c = c.abs();
    let mut power = z.abs();
    let mut series = [0.0; SERIES_TERMS];
    for (n, term) in series.iter_mut().enumerate() {
        *term = abs_c.dot(&power);
        power = abs_a * power / (n + 1) as f64;
    }
    let mut balanced = a;
    crate::engine::stability::balance(&mut balanced);
    let sub_step = sub_step_of(&balanced, piece.duration()).1;
    Physics {
        series,
        sub_step,
        rate_terms,
        guard_gradient,
        xp_dot: k.xp_dot,
        xp_ddot: k.xp_ddot,
        xp_terms,
        xp_dot_terms,
        guard,
        guard_rate,
        guard_drive_rate,
        guard_rounding: rounding,
        momentum_rate,
    }
}

/// The exact engine's rounding over a step of at most `h` to a row, in the
/// guard, from the step's start `z0`, not the row (`engine/exact/`): a
/// guard that falls from `|z0|` to zero in one sub-step (a slip that ends
/// in its first) keeps the rounding of `|z0|`, not of the row's values.
/// Two computations of `T = TAYLOR_TERMS` terms each, term `k` of
/// magnitude `|c| |B|^k |z0| s^k / k!`:
/// - the state written at the crossing, `exp(B s) z0 = sum_k (B^k / k!) z0
///   s^k` (`linear.rs` `advance`): `B^k / k!` by `k - 1` products of `K`
///   terms and a division each, the product with `z0` `K`, `s^k` `k`, the
///   sum `T`: `(k (K + 1) + T) u`;
/// - the guard's polynomial whose root is located (`isolate.rs`): its rows
///   `c B^k / k!` `k (K + 1)`, the product with `z0` `K`, `l^k` `k + 1`,
///   Horner's evaluation at `u` in `[0, 1]` `2T`: `(k (K + 2) + K + 1 + 2T) u`.
///
/// Together `(k (2K + 3) + K + 1 + 3T) u`. With `|z0| <= exp(|A| h) |z|`
/// (`z0 = exp(-A s) z`), the sum over `k + j = n` of `C(n, k)` times that
/// is `2^n (n (2K + 3) / 2 + K + 1 + 3T)`: `u sum_n S_n (2h)^n (n (2K + 3)
/// / 2 + K + 1 + 3T)`, `S_n` = [`Physics::series`].
pub(crate) fn propagator_rounding<const K: usize>(p: &Physics, h: f64) -> f64 {
    let (k, t) = (K as f64, TAYLOR_TERMS as f64);
    let mut sum = 0.0;
    let mut power = 1.0;
    for (n, s) in p.series.iter().enumerate() {
        sum += s * power * (n as f64 * (2.0 * k + 3.0) / 2.0 + k + 1.0 + 3.0 * t);
        power *= 2.0 * h;
    }
    U * sum
}

/// `sum_j |c_j| |dy_j|` for the coordinates' change `dy` when each physical
/// value of the row moves by `2 u` of itself: the coordinates are affine in
/// the state, so their gradient is the difference of two evaluations.
fn state_rounding<M: Checked<N, K>, const N: usize, const K: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
    s: f64,
    x: &PhysState,
    c: &SVector<f64, K>,
) -> f64 {
    let origin = model.coords(mode, piece, s, &PhysState::default());
    let unit =
        |x1, v1, x2, v2| model.coords(mode, piece, s, &PhysState { x1, v1, x2, v2 }) - origin;
    let columns = [
        (unit(1.0, 0.0, 0.0, 0.0), x.x1),
        (unit(0.0, 1.0, 0.0, 0.0), x.v1),
        (unit(0.0, 0.0, 1.0, 0.0), x.x2),
        (unit(0.0, 0.0, 0.0, 1.0), x.v2),
    ];
    let mut dy = [0.0; N];
    for (col, value) in &columns {
        for j in 0..N {
            dy[j] += col[j].abs() * 2.0 * U * value.abs();
        }
    }
    (0..N).map(|j| c[j].abs() * dy[j]).sum()
}

/// The magnitudes of the closed form's terms of `xp` and `xp'` at local
/// time `s` ([`Piece::voltage_local`]), times the gain: the scale of their
/// rounding.
fn drive_scales(piece: &Piece, s: f64) -> (f64, f64) {
    let g = piece.gain.abs();
    if piece.tau == 0.0 {
        return (g * (piece.a.abs() + (piece.b * s).abs()), g * piece.b.abs());
    }
    // `a - v0` cancels when the stack is nearly charged: it rounds by u of
    // `|a| + |v0|`, not of itself (at a corner, 78 u of `xp'` on Table 1's
    // slow edges).
    let jump = piece.a.abs() + piece.v0.abs();
    let e = (-s * piece.inv_tau).exp();
    let xp = g * (piece.v0.abs() + jump + (piece.b * (s + piece.tau)).abs());
    let xp_dot = g * (jump * e * piece.inv_tau + piece.b.abs());
    (xp, xp_dot)
}

/// The physics of `row` on each piece it may lie on.
pub(crate) fn candidates<M: Checked<N, K>, const N: usize, const K: usize>(
    model: &M,
    pieces: (Piece, Option<Piece>),
    row: &TrajectoryRow,
) -> ([Physics; 2], usize, Piece) {
    let first = physics(model, &pieces.0, row);
    match pieces.1 {
        Some(p) => ([first, physics(model, &p, row)], 2, p),
        None => ([first, first], 1, pieces.0),
    }
}

/// How far a row's local time `t - t0` may lie from the engine's own `s`:
/// `t = t0 + s` rounds once (`u|t|`), and at a piece's end the engine
/// writes `t1` itself while its `s` is the piece's length, where `t0`, `t1`
/// and the length are each `(period + phase) / f`, two roundings each:
/// `|fl(t1 - t0) - length| <= 4u|t| + 3u|s| <= 7u|t|`.
pub(crate) fn local_time_rounding(t: f64) -> f64 {
    7.0 * U * t.abs()
}

/// Width to which the adaptive engine locates a crossing at `t` on
/// `piece` (`engine/search.rs` `event_tolerance`): 4 ulp of the time
/// within the cycle, at least of `1e-6 T`. A mode's last row (the far side
/// of the located bracket) may lie that far past the guard's root.
pub(crate) fn location_width(drive: &Drive, piece: &Piece, t: f64) -> f64 {
    let t_cycle = t - drive.cycle_start(piece.period);
    crate::engine::LOCATE_ULPS * f64::EPSILON * t_cycle.abs().max(1e-6 * drive.period())
}
