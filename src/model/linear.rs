//! The linear description of a model's modes: on every (mode, piece) the
//! ODE is `y' = A y + F w(s)` with the drive terms `w = (1, s, gamma
//! e^{-s/tau})`, and each guard is a functional of `(y, w)`. Both engines
//! consume it: the exact one propagates and isolates in closed form, the
//! adaptive one steps it by maps and samples guards along a step. The
//! scalar right-hand side and guard inputs are derived from it here, once
//! for every model ([`rhs`], [`slider_velocity`], [`nonfriction_force`]).

use nalgebra::{SMatrix, SVector};

use super::{HybridModel, Mode};
use crate::drive::Piece;
use crate::model::{DriveTerms, Guard, GuardForm};

/// `y' = A y + F w(s)` on a drive piece, `s` piece-local time, with the
/// drive terms `w(s) = (1, s, gamma exp(-s/tau))`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearForm<const N: usize> {
    /// The state matrix `A`.
    pub a: SMatrix<f64, N, N>,
    /// The drive matrix `F`.
    pub f: SMatrix<f64, N, 3>,
    /// `1/tau` (0 for an ideal drive, `tau = 0`).
    pub inv_tau: f64,
    /// The amplitude of the RC transient on this piece (0 when `tau = 0`).
    /// It enters `w(s)` only, not the step maps: pieces that differ in it
    /// alone share their maps.
    pub gamma: f64,
}

impl<const N: usize> LinearForm<N> {
    /// The drive terms `w(s)`.
    #[inline]
    pub fn drive_terms(&self, s: f64) -> [f64; 3] {
        // Kept however far it has decayed, as the model's forces keep it:
        // past `SATURATED_X` it leaves `V` but not `V'`, `V''`.
        let e = if self.gamma == 0.0 {
            0.0
        } else {
            self.gamma * (-s * self.inv_tau).exp()
        };
        [1.0, s, e]
    }

    /// `A y + F w`.
    #[inline]
    pub fn rhs(&self, y: &SVector<f64, N>, w: &[f64; 3]) -> SVector<f64, N> {
        self.a * y + self.f * SVector::<f64, 3>::from(*w)
    }

    /// Whether `other` has the same step maps: `A`, the ramp's and the
    /// transient's columns of `F` and `tau` equal, bit for bit (NaN never
    /// is, so a broken form is never shared). The constant column of `F`
    /// (friction, load, weight) and `gamma` enter a step through `f0` and
    /// `e0` only, so a slip's two directions share their maps.
    pub(crate) fn same_maps(&self, other: &Self) -> bool {
        let same = |x: &[f64], y: &[f64]| {
            x.iter()
                .zip(y)
                .all(|(a, b)| a.to_bits() == b.to_bits() && !a.is_nan())
        };
        same(&[self.inv_tau], &[other.inv_tau])
            && same(&self.f.as_slice()[N..], &other.f.as_slice()[N..])
            && same(self.a.as_slice(), other.a.as_slice())
    }
}

/// A model whose modes are linear on every drive piece. `K = N + 3`: the
/// augmented state `z = (y, w)`, `w = (1, s, gamma e^{-s/tau})` with
/// `s = t - piece.t0` and `gamma = V(t0) - (a - b tau)`, so that
/// `V = (a - b tau) w1 + b w2 + w3`, `V' = b w1 - w3/tau`, `V'' = w3/tau^2`
/// (with `tau = 0`: `V = a w1 + b w2`, `w3 = 0`).
pub trait LinearModel<const N: usize, const K: usize>: HybridModel<N> {
    /// `M = [[A, F], [0, W]]` of the mode on the piece (depends on the
    /// piece's shape, not on `V(t0)`).
    fn augmented_matrix(&self, mode: Mode, piece: &Piece) -> SMatrix<f64, K, K>;

    /// `v2` as a functional of `z`.
    fn velocity_functional(&self, mode: Mode, piece: &Piece) -> SVector<f64, K>;

    /// The non-friction force on the held slider as a functional of `z`.
    fn force_functional(&self, mode: Mode, piece: &Piece) -> SVector<f64, K>;

    /// Whether no force depends on where the bodies are (no support
    /// springs), so that both positions may be measured from any origin.
    fn translation_invariant(&self) -> bool;
}

/// `K = N + 3` at compile time: the augmented state is the state and the
/// drive's three terms. [`linear_form`] and every functional's form pass
/// through it, so a model declared with another `K` does not build.
const fn assert_augmented<const N: usize, const K: usize>() {
    const { assert!(K == N + 3, "LinearModel<N, K> needs K = N + 3") }
}

/// The mode's ODE on `piece` as a [`LinearForm`]: the state and drive
/// blocks of [`LinearModel::augmented_matrix`], and the transient's
/// amplitude (the third drive term at the piece's start).
pub fn linear_form<M, const N: usize, const K: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
) -> LinearForm<N>
where
    M: LinearModel<N, K>,
{
    assert_augmented::<N, K>();
    let m = model.augmented_matrix(mode, piece);
    LinearForm {
        a: m.fixed_view::<N, N>(0, 0).into_owned(),
        f: m.fixed_view::<N, 3>(0, N).into_owned(),
        inv_tau: piece.inv_tau,
        gamma: drive_terms(piece, 0.0)[2],
    }
}

/// The drive terms `w` at local time `s` on `piece`.
pub fn drive_terms(piece: &Piece, s: f64) -> [f64; 3] {
    if piece.tau == 0.0 {
        return [1.0, s, 0.0];
    }
    let gamma = piece.v0 - (piece.a - piece.b * piece.tau);
    [1.0, s, gamma * (-s * piece.inv_tau).exp()]
}

/// The rows of `W` in `M`: `w1' = 0`, `w2' = w1`, `w3' = -w3/tau`.
pub fn drive_block<const K: usize>(m: &mut SMatrix<f64, K, K>, piece: &Piece) {
    let n = K - 3;
    m[(n + 1, n)] = 1.0;
    m[(n + 2, n + 2)] = -piece.inv_tau;
}

/// The guard's functional of `z` (`s v2` for slip, `Fs - s F` for stick) as a
/// [`GuardForm`] ([`HybridModel::guard_form`]).
pub fn guard_form<M, const N: usize, const K: usize>(
    model: &M,
    guard: Guard,
    mode: Mode,
    piece: &Piece,
) -> GuardForm<N>
where
    M: LinearModel<N, K>,
{
    functional_form(&guard_functional(model, guard, mode, piece), piece)
}

/// The guard's value as a functional of `z`: `s v2` for slip, `Fs - s F` for stick.
pub(crate) fn guard_functional<M: LinearModel<N, K>, const N: usize, const K: usize>(
    model: &M,
    guard: Guard,
    mode: Mode,
    piece: &Piece,
) -> SVector<f64, K> {
    match guard {
        Guard::VelocityZero(dir) => model.velocity_functional(mode, piece) * dir.sign(),
        Guard::StaticLimit(dir) => {
            let mut c = -model.force_functional(mode, piece) * dir.sign();
            c[N] += model.friction().static_limit(dir);
            c
        }
    }
}

/// The value at local time `s` of a functional `c` of `z = (y, w(s))`,
/// summed as the adaptive engine samples a guard ([`GuardForm`]): the
/// state part, then the drive terms.
#[inline]
fn functional_value<const N: usize, const K: usize>(
    c: &SVector<f64, K>,
    piece: &Piece,
    s: f64,
    y: &SVector<f64, N>,
) -> f64 {
    let form = functional_form::<N, K>(c, piece);
    form.state.dot(y) + form.drive.map_or(0.0, |d| d.value(s))
}

/// A functional `c` of `z` as a [`GuardForm`]: its state part, and its
/// drive part with the transient's amplitude folded in.
fn functional_form<const N: usize, const K: usize>(
    c: &SVector<f64, K>,
    piece: &Piece,
) -> GuardForm<N> {
    assert_augmented::<N, K>();
    let gamma = drive_terms(piece, 0.0)[2];
    GuardForm {
        state: c.fixed_rows::<N>(0).into_owned(),
        drive: Some(DriveTerms {
            d: [c[N], c[N + 1], c[N + 2] * gamma],
            inv_tau: piece.inv_tau,
        }),
    }
}

/// The slider's velocity from [`LinearModel::velocity_functional`]
/// ([`HybridModel::slider_velocity`] of a linear model).
#[inline]
pub fn slider_velocity<M, const N: usize, const K: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
    s: f64,
    y: &SVector<f64, N>,
) -> f64
where
    M: LinearModel<N, K>,
{
    functional_value(&model.velocity_functional(mode, piece), piece, s, y)
}

/// The held slider's non-friction force from
/// [`LinearModel::force_functional`] ([`HybridModel::nonfriction_force`]
/// of a linear model).
#[inline]
pub fn nonfriction_force<M, const N: usize, const K: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
    s: f64,
    y: &SVector<f64, N>,
) -> f64
where
    M: LinearModel<N, K>,
{
    functional_value(&model.force_functional(mode, piece), piece, s, y)
}
