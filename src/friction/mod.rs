//! Friction between slider and guide (MODEL.md §3, Eq. 12-13).

use crate::error::SimError;
use crate::scenario::{Environment, FrictionParams, Masses, ModelKind, Scenario};
use crate::vocabulary::Direction;

/// Static limits and kinetic forces per direction, in N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// Normal force `N` on the contact.
    pub normal_force: f64,
    static_fwd: f64,
    kinetic_fwd: f64,
    static_bwd: f64,
    kinetic_bwd: f64,
}

/// What friction does to a slider at rest under a non-friction force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StickTest {
    /// Friction can hold it.
    Holds,
    /// It breaks loose in this direction.
    Slips(Direction),
}

impl Friction {
    /// The contact of a validated scenario: [`Friction::new`] of its sections.
    pub fn of(s: &Scenario) -> Self {
        Self::new(&s.friction, &s.masses, &s.environment)
    }

    /// `N = (m1 + m2) g cos(incline) + k_spring * compression`; `Fs = mu_s N`, `Fk = mu_k N`.
    pub fn new(f: &FrictionParams, masses: &Masses, environment: &Environment) -> Self {
        let m = masses.m1 + masses.m2;
        let normal_force = m * environment.g * environment.incline.cos()
            + f.spring_stiffness * f.spring_compression;
        Self {
            normal_force,
            static_fwd: f.mu_static * normal_force,
            kinetic_fwd: f.mu_kinetic * normal_force,
            static_bwd: f.mu_static_backward.unwrap_or(f.mu_static) * normal_force,
            kinetic_bwd: f.mu_kinetic_backward.unwrap_or(f.mu_kinetic) * normal_force,
        }
    }

    /// Static limit `Fs` for motion in `dir`.
    #[inline]
    pub fn static_limit(&self, dir: Direction) -> f64 {
        match dir {
            Direction::Forward => self.static_fwd,
            Direction::Backward => self.static_bwd,
        }
    }

    /// Kinetic force magnitude `Fk` while slipping in `dir`.
    #[inline]
    pub fn kinetic(&self, dir: Direction) -> f64 {
        match dir {
            Direction::Forward => self.kinetic_fwd,
            Direction::Backward => self.kinetic_bwd,
        }
    }

    /// The smaller static limit of the two directions, N.
    pub fn least_static_limit(&self) -> f64 {
        self.static_fwd.min(self.static_bwd)
    }

    /// Eq. 13: stick holds while the non-friction force `f` is within the
    /// static limit of the direction it pushes in (equality holds).
    #[inline]
    pub fn stick_test(&self, f: f64) -> StickTest {
        if f > self.static_fwd {
            StickTest::Slips(Direction::Forward)
        } else if -f > self.static_bwd {
            StickTest::Slips(Direction::Backward)
        } else {
            StickTest::Holds
        }
    }
}

/// Refuses a contact with no friction in either direction (`Fs = 0`, held
/// only at exactly zero force) where the slider has dynamics of its own:
/// a compliant stack or supports let it ring and settle towards rest, and
/// the velocity zeros of that slide (its asymptote included), which the
/// events are, fall at the rounding. A rigid slider without supports
/// moves with the drive alone (`M v2 = m1 xp' - F_ext t + const`).
pub fn check_frictional(s: &Scenario) -> Result<(), SimError> {
    let friction = Friction::of(s);
    let sup = &s.supports;
    let own_dynamics =
        s.model == ModelKind::Compliant || [sup.k1, sup.c1, sup.k3, sup.c3] != [0.0; 4];
    if friction.static_fwd > 0.0 || friction.static_bwd > 0.0 || !own_dynamics {
        return Ok(());
    }
    Err(SimError::Frictionless {
        normal_force: friction.normal_force,
        mu_static: s.friction.mu_static,
        mu_static_backward: s
            .friction
            .mu_static_backward
            .unwrap_or(s.friction.mu_static),
    })
}
