//! What is simulated: the [`HybridModel`] trait that gives each mode its
//! own ODE, the linear description both models write, their guards, and
//! the rigid and compliant models.

mod compliant;
mod guard;
pub(crate) mod linear;
mod rigid;

pub use compliant::Compliant;
pub use guard::{DriveTerms, Guard, GuardForm};
pub use linear::{LinearForm, LinearModel, drive_block, drive_terms, guard_form, linear_form};
pub use rigid::Rigid;

use nalgebra::SVector;

use crate::drive::{Jump, Piece};
use crate::friction::Friction;
use crate::vocabulary::{Mode, PhysState};

/// A device model as a hybrid system: per mode, an ODE in mode coordinates
/// `y` (N of them), the slider's velocity and non-friction force as guard
/// inputs, and the instantaneous jumps at drive breakpoints.
///
/// Mode coordinates are the model's choice (the rigid model integrates
/// momentum, not velocity); [`HybridModel::physical`] maps them back.
///
/// Every time argument `s` is piece-local, the time since `piece.t0`
/// (evaluate the drive with [`Piece::kinematics_local`] and the like): the
/// adaptive engine integrates in it, so that its stage times keep the
/// precision of `s` rather than of the absolute time.
pub trait HybridModel<const N: usize> {
    /// Friction limits of the contact.
    fn friction(&self) -> &Friction;

    /// The state just before t = 0 (before the drive's first jump).
    fn initial_state(&self) -> PhysState;

    /// Mode coordinates of a physical state at local time `s` on `piece`.
    fn coords(&self, mode: Mode, piece: &Piece, s: f64, x: &PhysState) -> SVector<f64, N>;

    /// Physical state of mode coordinates at local time `s` on `piece`.
    fn physical(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, N>) -> PhysState;

    /// Right-hand side of the mode's ODE in local time `s`.
    fn rhs(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, N>) -> SVector<f64, N>;

    /// The slider's velocity `v2`.
    fn slider_velocity(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, N>) -> f64;

    /// The force on the slider other than friction, with the slider held
    /// (`v2 = 0`): `-F_req` (rigid) or `F2` (compliant). Stick holds while
    /// it is within the static limit.
    fn nonfriction_force(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, N>) -> f64;

    /// How the held slider's non-friction force depends on the voltage:
    /// `[|dF/dV|, |dF/dV'|]` on `piece`, N/V and N s/V (`V''` enters as
    /// `w3/tau^2`, which cancels nothing). The linear forms carry `V` as
    /// `(a - b tau) + b s + gamma e^{-s/tau}`, whose terms cancel when
    /// `b tau` dwarfs `V`: these gains turn that rounding into force.
    fn drive_force_gains(&self, piece: &Piece) -> [f64; 2];

    /// The state after a drive jump, or `None` when the jump does not move
    /// the state (then it is no `impulse` event). The rigid model keeps
    /// momentum and moves the slider (MODEL.md §4); a compliant stack only
    /// changes its force.
    fn apply_jump(&self, x: &PhysState, jump: &Jump) -> Option<PhysState>;

    /// The state with the slider brought to rest at local time `s` (at a
    /// `v2 = 0` crossing).
    fn hold(&self, piece: &Piece, s: f64, x: &PhysState) -> PhysState;

    /// Per coordinate, the factor from SI position/velocity to mode
    /// coordinates, so that `atol` keeps its SI meaning.
    fn error_scale(&self, mode: Mode) -> SVector<f64, N>;

    /// `guard` of `mode` on `piece` as a [`GuardForm`]: its gradient in the
    /// mode's coordinates (every guard is affine in them: `v2` and the force
    /// on the slider are linear in positions and velocities) and, where it
    /// has one, its state-free part as drive terms. The adaptive engine
    /// samples guards by it along a step.
    fn guard_form(&self, mode: Mode, piece: &Piece, guard: Guard) -> GuardForm<N>;

    /// Whether moving both bodies by the same distance changes no force
    /// (no support springs): then the engine measures positions from the
    /// slider's place at each cycle's start, so that a cycle's step keeps
    /// its resolution however far the slider has travelled. False by default.
    fn shift_invariant(&self) -> bool {
        false
    }

    /// The mode's ODE on `piece` as `y' = A y + F w(s)`, where it is linear
    /// (equal to [`HybridModel::rhs`] to rounding); integrators may then
    /// step it by precomputed maps. `None` by default.
    fn linear_form(&self, mode: Mode, piece: &Piece) -> Option<LinearForm<N>> {
        let _ = (mode, piece);
        None
    }
}
