//! Range checks on every scenario value; each error names the field and value.

use super::ScenarioError;
use super::{EngineKind, EventLocation, Scenario, Shape};

/// The tightest relative tolerance accepted: below about 100 ulp an
/// embedded error estimate is rounding noise and the step size collapses.
pub const MIN_RTOL: f64 = 1e-14;

/// Shortest drive piece accepted, as a fraction of the period: a shorter
/// ramp is a jump to within its length over tau, and its slope would be
/// ruined by the rounding of its end times (so use a jump: phase gap 0).
pub const MIN_PHASE_GAP: f64 = 1e-9;

/// Lowest drive frequency accepted, Hz.
pub const MIN_FREQUENCY: f64 = 1e-6;

/// Highest drive frequency accepted, Hz.
pub const MAX_FREQUENCY: f64 = 1e12;

/// Most cycles one run may ask for; a guard against a typo that would run for days.
pub const MAX_CYCLES: u64 = 100_000_000;

/// Largest initial position, m: an f64 resolves a nanometre step only near
/// the origin (its ulp at 1 km is 1.1e-13 m, at 1e12 m it is 1.2e-4 m, which
/// loses the step altogether).
pub const MAX_INITIAL_POSITION: f64 = 1e3;

/// Largest initial speed, m/s: far beyond any stick-slip stage, and far
/// below where a cycle's travel or the kinetic energy would overflow.
pub const MAX_INITIAL_SPEED: f64 = 1e4;

/// Most `drive.points` in one period: each point is a drive piece whose
/// closed forms the exact engine keeps (some 30 kB each).
pub const MAX_PWL_POINTS: usize = 10_000;

fn invalid(field: &str, rule: &str, got: impl std::fmt::Display) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.to_string(),
        rule: rule.to_string(),
        got: got.to_string(),
    }
}

/// A value as a person would write it: plain for everyday magnitudes,
/// with an exponent for tiny or huge ones.
fn num(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e15).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

fn finite(field: &str, x: f64) -> Result<f64, ScenarioError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(invalid(field, "must be finite", num(x)))
    }
}

fn positive(field: &str, x: f64) -> Result<(), ScenarioError> {
    if finite(field, x)? > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "must be > 0", num(x)))
    }
}

fn non_negative(field: &str, x: f64) -> Result<(), ScenarioError> {
    if finite(field, x)? >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "must be >= 0", num(x)))
    }
}

fn within(field: &str, x: f64, lo: f64, hi: f64) -> Result<(), ScenarioError> {
    let x = finite(field, x)?;
    if (lo..=hi).contains(&x) {
        Ok(())
    } else {
        Err(invalid(
            field,
            &format!("must be within [{}, {}]", num(lo), num(hi)),
            num(x),
        ))
    }
}

impl Scenario {
    /// Checks every value: finite, in range, and consistent. Sections are
    /// checked in the scenario's order, so the first error is the first
    /// field wrong in it.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        positive("masses.m1", self.masses.m1)?;
        positive("masses.m2", self.masses.m2)?;
        self.validate_piezo()?;
        self.validate_friction()?;
        self.validate_environment()?;
        self.validate_supports()?;
        self.validate_drive()?;
        self.validate_initial()?;
        self.validate_derived()?;
        self.validate_solver()
    }

    /// The actuator: gains and stiffness positive, the RC filter's values
    /// non-negative and their `tau` usable.
    fn validate_piezo(&self) -> Result<(), ScenarioError> {
        let p = &self.piezo;
        positive("piezo.d33", p.d33)?;
        if p.layers == 0 {
            return Err(invalid("piezo.layers", "must be >= 1", p.layers));
        }
        non_negative("piezo.capacitance", p.capacitance)?;
        non_negative("piezo.resistance", p.resistance)?;
        self.validate_tau()?;
        positive("piezo.stiffness", p.stiffness)?;
        non_negative("piezo.damping", p.damping)
    }

    /// Friction: coefficients non-negative, static at least kinetic in
    /// each direction (backward ones default to the forward).
    fn validate_friction(&self) -> Result<(), ScenarioError> {
        let f = &self.friction;
        non_negative("friction.mu_static", f.mu_static)?;
        non_negative("friction.mu_kinetic", f.mu_kinetic)?;
        if f.mu_static < f.mu_kinetic {
            return Err(invalid(
                "friction.mu_static",
                &format!("must be >= friction.mu_kinetic ({})", f.mu_kinetic),
                f.mu_static,
            ));
        }
        let mu_sb = f.mu_static_backward.unwrap_or(f.mu_static);
        let mu_kb = f.mu_kinetic_backward.unwrap_or(f.mu_kinetic);
        non_negative("friction.mu_static_backward", mu_sb)?;
        non_negative("friction.mu_kinetic_backward", mu_kb)?;
        if mu_sb < mu_kb {
            return Err(invalid(
                "friction.mu_static_backward",
                &format!("must be >= the backward kinetic coefficient ({mu_kb})"),
                mu_sb,
            ));
        }
        non_negative("friction.spring_stiffness", f.spring_stiffness)?;
        non_negative("friction.spring_compression", f.spring_compression)
    }

    /// Gravity non-negative, the incline within a right angle either way,
    /// the load finite.
    fn validate_environment(&self) -> Result<(), ScenarioError> {
        let e = &self.environment;
        non_negative("environment.g", e.g)?;
        within(
            "environment.incline",
            e.incline,
            -std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
        )?;
        finite("environment.load", e.load)?;
        Ok(())
    }

    /// The supports' springs and dampers non-negative.
    fn validate_supports(&self) -> Result<(), ScenarioError> {
        let s = &self.supports;
        non_negative("supports.k1", s.k1)?;
        non_negative("supports.c1", s.c1)?;
        non_negative("supports.k3", s.k3)?;
        non_negative("supports.c3", s.c3)
    }

    /// The initial state, where given, within the positions and speeds an
    /// f64 run resolves.
    fn validate_initial(&self) -> Result<(), ScenarioError> {
        let Some(init) = &self.initial else {
            return Ok(());
        };
        within(
            "initial.x1",
            init.x1,
            -MAX_INITIAL_POSITION,
            MAX_INITIAL_POSITION,
        )?;
        within("initial.v1", init.v1, -MAX_INITIAL_SPEED, MAX_INITIAL_SPEED)?;
        within(
            "initial.x2",
            init.x2,
            -MAX_INITIAL_POSITION,
            MAX_INITIAL_POSITION,
        )?;
        within("initial.v2", init.v2, -MAX_INITIAL_SPEED, MAX_INITIAL_SPEED)?;
        Ok(())
    }

    /// Derived quantities must be finite too (e.g. masses of 1e308 overflow M).
    fn validate_derived(&self) -> Result<(), ScenarioError> {
        let m = self.masses.m1 + self.masses.m2;
        finite("masses.m1 + masses.m2", m)?;
        finite(
            "piezo.layers * piezo.d33 * drive.amplitude",
            self.gain() * self.drive.amplitude,
        )?;
        finite(
            "normal force (masses, environment.g, friction.spring_*)",
            m * self.environment.g
                + self.friction.spring_stiffness * self.friction.spring_compression,
        )?;
        finite(
            "environment.load + M g sin(incline)",
            self.environment.load + m * self.environment.g,
        )?;
        Ok(())
    }

    /// Tolerances the error control can meet, and a step budget.
    fn validate_solver(&self) -> Result<(), ScenarioError> {
        let sv = &self.solver;
        within("solver.rtol", sv.rtol, MIN_RTOL, 0.1)?;
        // atol = 0 would ask for relative accuracy of quantities that start at 0.
        if !(sv.atol > 0.0 && sv.atol <= 1.0) {
            return Err(invalid(
                "solver.atol",
                "must be within (0, 1]",
                num(sv.atol),
            ));
        }
        if sv.max_steps == 0 {
            return Err(invalid("solver.max_steps", "must be >= 1", sv.max_steps));
        }
        // The exact engine proves where each crossing is; checking guards at
        // step ends only is an adaptive engine's approximation.
        if sv.engine == EngineKind::Exact && sv.events != EventLocation::Sampled {
            return Err(invalid(
                "solver.events",
                "applies to the adaptive engine only: the exact engine locates every \
                 crossing by proof; set solver.events = \"sampled\" (or leave it out), \
                 or solver.engine = \"adaptive\" to check guards at step ends",
                format!("\"{}\" with solver.engine = \"exact\"", sv.events.as_str()),
            ));
        }
        Ok(())
    }

    /// `tau = R*C` is 0 (an ideal edge) or a normal f64 with `U/tau`
    /// finite: a subnormal or underflowed product has lost its digits, and
    /// the charging current `U/tau` must be a number.
    fn validate_tau(&self) -> Result<(), ScenarioError> {
        const FIELD: &str = "piezo.resistance * piezo.capacitance";
        let p = &self.piezo;
        let tau = finite(FIELD, p.resistance * p.capacitance)?;
        if tau == 0.0 && p.resistance > 0.0 && p.capacitance > 0.0 {
            return Err(invalid(
                FIELD,
                &format!(
                    "underflows to 0 (below {:e} s); set piezo.resistance = 0 for an ideal edge",
                    f64::MIN_POSITIVE
                ),
                format!("{} * {}", num(p.resistance), num(p.capacitance)),
            ));
        }
        if tau > 0.0 && tau < f64::MIN_POSITIVE {
            return Err(invalid(
                FIELD,
                &format!(
                    "must be 0 (an ideal edge) or at least {:e} s (the smallest normal f64)",
                    f64::MIN_POSITIVE
                ),
                num(tau),
            ));
        }
        if tau > 0.0 && !(self.drive.amplitude / tau).is_finite() {
            return Err(invalid(
                FIELD,
                &format!(
                    "must be 0 or at least |drive.amplitude| / {:e} = {} s, so that U/tau is finite",
                    f64::MAX,
                    num(self.drive.amplitude.abs() / f64::MAX)
                ),
                num(tau),
            ));
        }
        Ok(())
    }

    /// The drive: amplitude finite, frequency and cycle count in range,
    /// pieces long enough to carry a slope, points with a pwl shape only.
    fn validate_drive(&self) -> Result<(), ScenarioError> {
        let d = &self.drive;
        finite("drive.amplitude", d.amplitude)?;
        positive("drive.frequency", d.frequency)?;
        // Beyond these the period leaves the range where times of one run
        // (up to 1e8 cycles) are resolved by f64: nothing physical is lost.
        within("drive.frequency", d.frequency, MIN_FREQUENCY, MAX_FREQUENCY)?;
        within("drive.rise_fraction", d.rise_fraction, 0.0, 1.0)?;
        let r = d.rise_fraction;
        if (r > 0.0 && r < MIN_PHASE_GAP) || (r < 1.0 && 1.0 - r < MIN_PHASE_GAP) {
            return Err(invalid(
                "drive.rise_fraction",
                &format!(
                    "must be 0, 1, or within [{MIN_PHASE_GAP:e}, 1 - {MIN_PHASE_GAP:e}] (use 0 for an ideal edge)"
                ),
                num(r),
            ));
        }
        if d.cycles == 0 || d.cycles > MAX_CYCLES {
            return Err(invalid(
                "drive.cycles",
                &format!("must be within [1, {MAX_CYCLES}]"),
                d.cycles,
            ));
        }
        match (&d.points, d.shape) {
            (None, Shape::Pwl) => Err(invalid(
                "drive.points",
                "is required with shape \"pwl\"",
                "nothing",
            )),
            (Some(_), Shape::Sawtooth | Shape::Step) => Err(invalid(
                "drive.points",
                "goes with shape \"pwl\" only",
                format!("points with shape \"{}\"", shape_name(d.shape)),
            )),
            (Some(points), Shape::Pwl) => validate_points(points),
            (None, _) => Ok(()),
        }
    }
}

fn shape_name(shape: Shape) -> &'static str {
    match shape {
        Shape::Sawtooth => "sawtooth",
        Shape::Step => "step",
        Shape::Pwl => "pwl",
    }
}

fn validate_points(points: &[[f64; 2]]) -> Result<(), ScenarioError> {
    if points.len() > MAX_PWL_POINTS {
        return Err(invalid(
            "drive.points",
            &format!(
                "must hold at most {MAX_PWL_POINTS} points (each is a drive piece the engines keep per period)"
            ),
            points.len(),
        ));
    }
    if points.len() < 2 {
        return Err(invalid(
            "drive.points",
            "must hold at least 2 points",
            points.len(),
        ));
    }
    for (i, &[phase, value]) in points.iter().enumerate() {
        within(&format!("drive.points[{i}][0]"), phase, 0.0, 1.0)?;
        finite(&format!("drive.points[{i}][1]"), value)?;
        if i > 0 && phase < points[i - 1][0] {
            return Err(invalid(
                &format!("drive.points[{i}][0]"),
                &format!("must not decrease (previous phase {})", points[i - 1][0]),
                phase,
            ));
        }
        let gap = phase - points[i.max(1) - 1][0];
        if i > 0 && gap > 0.0 && gap < MIN_PHASE_GAP {
            return Err(invalid(
                &format!("drive.points[{i}][0]"),
                &format!(
                    "must equal the previous phase (a jump) or exceed it by at least {MIN_PHASE_GAP:e}"
                ),
                num(phase),
            ));
        }
        // A phase repeated three times would be two jumps at one instant: ambiguous.
        if i > 1 && phase == points[i - 2][0] {
            return Err(invalid(
                &format!("drive.points[{i}][0]"),
                "may appear at most twice",
                phase,
            ));
        }
    }
    if points[0][0] != 0.0 {
        return Err(invalid("drive.points[0][0]", "must be 0", points[0][0]));
    }
    let last = points.len() - 1;
    if points[last][0] != 1.0 {
        return Err(invalid(
            &format!("drive.points[{last}][0]"),
            "must be 1",
            points[last][0],
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::scenario::{Scenario, Shape};

    fn message(s: &Scenario) -> String {
        s.validate().expect_err("must be rejected").to_string()
    }

    #[test]
    fn pieces_too_short_to_carry_a_slope_are_rejected() {
        let mut s = Scenario::table1();
        s.drive.rise_fraction = 1e-17;
        assert!(message(&s).contains("drive.rise_fraction"));
        s.drive.rise_fraction = 1.0 - 1e-12;
        assert!(message(&s).contains("drive.rise_fraction"));
        s.drive.rise_fraction = 1e-9;
        assert!(s.validate().is_ok());
        let mut p = Scenario::table1();
        p.drive.shape = Shape::Pwl;
        p.drive.points = Some(vec![[0.0, 0.0], [1e-12, 1.0], [1.0, 0.0]]);
        assert!(message(&p).contains("drive.points[1][0]"));
        p.drive.points = Some(vec![[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]]);
        assert!(p.validate().is_ok(), "a repeated phase is a jump");
    }

    #[test]
    fn subnormal_or_underflowed_tau_is_refused_with_its_range() {
        let mut s = Scenario::table1();
        s.piezo.resistance = 1.0;
        s.piezo.capacitance = 1e-320;
        let m = message(&s);
        assert!(
            m.contains("at least 2.2250738585072014e-308 s") && m.contains("1e-320"),
            "{m}"
        );
        s.piezo.resistance = 1e-200;
        s.piezo.capacitance = 1e-200;
        assert!(message(&s).contains("underflows to 0"), "{}", message(&s));
        s.piezo.resistance = 1.0;
        s.piezo.capacitance = 1e-307;
        assert!(message(&s).contains("U/tau is finite"), "{}", message(&s));
        s.piezo.capacitance = 0.0;
        assert!(s.validate().is_ok(), "tau = 0 is the ideal edge");
    }

    #[test]
    fn derived_quantities_must_be_finite() {
        let mut s = Scenario::table1();
        s.masses.m1 = 1e308;
        s.masses.m2 = 1e308;
        assert!(message(&s).contains("masses.m1 + masses.m2"));
        let mut s = Scenario::table1();
        s.environment.g = 1e308;
        s.masses.m1 = 10.0;
        assert!(message(&s).contains("normal force") || message(&s).contains("M g"));
    }
}
