//! Invariants that must hold for every physical parameter set (rigid model),
//! checked with proptest over random devices and drives.

mod common;

use common::{Tol, assert_close, prop_close};

use proptest::prelude::*;

use stickslip::scenario::{DriveDirection, EngineKind, Initial};
use stickslip::vocabulary::Mode;
use stickslip::vocabulary::{Event, EventKind};
use stickslip::{Report, Scenario, Trajectory};

/// A random device and drive. Kept within physical ranges around Table 1.
#[derive(Debug, Clone)]
struct Device {
    m1: f64,
    m2: f64,
    resistance: f64,
    amplitude: f64,
    /// Drive period as a multiple of tau (>= 25, so the RC transient of each
    /// piece dies out and the periodic regime is reached within a few cycles).
    period_taus: f64,
    rise_fraction: f64,
    backward: bool,
    mu_kinetic: f64,
    mu_ratio: f64,
    incline: f64,
    load: f64,
    supports: [f64; 4],
}

impl Device {
    fn scenario(&self, cycles: u64) -> Scenario {
        let mut s = Scenario::table1();
        s.masses.m1 = self.m1;
        s.masses.m2 = self.m2;
        s.piezo.resistance = self.resistance;
        s.drive.amplitude = self.amplitude;
        s.drive.frequency = 1.0 / (self.period_taus * s.tau());
        s.drive.rise_fraction = self.rise_fraction;
        s.drive.direction = if self.backward {
            DriveDirection::Backward
        } else {
            DriveDirection::Forward
        };
        s.drive.cycles = cycles;
        s.friction.mu_kinetic = self.mu_kinetic;
        s.friction.mu_static = self.mu_kinetic * self.mu_ratio;
        s.environment.incline = self.incline;
        s.environment.load = self.load;
        let [k1, c1, k3, c3] = self.supports;
        s.supports.k1 = k1;
        s.supports.c1 = c1;
        s.supports.k3 = k3;
        s.supports.c3 = c3;
        s
    }

    fn total_mass(&self) -> f64 {
        self.m1 + self.m2
    }
}

fn rise_fraction() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), 0.001..0.3f64]
}

/// Devices without supports, incline or load.
fn free_device() -> impl Strategy<Value = Device> {
    (
        (
            1e-3..1e-2f64,
            1e-3..1e-2f64,
            10.0..200.0f64,
            30.0..200.0f64,
            25.0..150.0f64,
        ),
        (rise_fraction(), any::<bool>(), 0.1..0.5f64, 1.0..1.5f64),
    )
        .prop_map(
            |(
                (m1, m2, resistance, amplitude, period_taus),
                (rise_fraction, backward, mu_k, ratio),
            )| {
                Device {
                    m1,
                    m2,
                    resistance,
                    amplitude,
                    period_taus,
                    rise_fraction,
                    backward,
                    mu_kinetic: mu_k,
                    mu_ratio: ratio,
                    incline: 0.0,
                    load: 0.0,
                    supports: [0.0; 4],
                }
            },
        )
}

/// Devices with random supports, incline and load as well.
fn any_device() -> impl Strategy<Value = Device> {
    (
        free_device(),
        -0.2..0.2f64,
        -5e-3..5e-3f64,
        prop_oneof![
            Just([0.0; 4]),
            (0.0..200.0f64, 0.0..0.05f64, 0.0..500.0f64, 0.0..0.05f64)
                .prop_map(|(a, b, c, d)| [a, b, c, d])
        ],
    )
        .prop_map(|(d, incline, load, supports)| Device {
            incline,
            load,
            supports,
            ..d
        })
}

fn run(s: &Scenario) -> Report {
    stickslip::run(s).unwrap_or_else(|e| panic!("run failed: {e}"))
}

/// The drive's slope `du/dt` at `t` for a sawtooth, from the waveform's
/// definition (MODEL.md §2); `None` within 1e-9 T of a breakpoint.
fn sawtooth_slope(s: &Scenario, t: f64) -> Option<f64> {
    let (u, f, r) = (s.drive.amplitude, s.drive.frequency, s.drive.rise_fraction);
    let period = 1.0 / f;
    let phase = (t * f).fract();
    let fast = r * period;
    let slow = (1.0 - r) * period;
    let (corner, before, after) = match s.drive.direction {
        DriveDirection::Forward => (r, if r > 0.0 { u / fast } else { 0.0 }, -u / slow),
        DriveDirection::Backward => (1.0 - r, u / slow, if r > 0.0 { -u / fast } else { 0.0 }),
    };
    let near = |p: f64| (phase - p).abs() < 1e-9 || (phase - p).abs() > 1.0 - 1e-9;
    if near(0.0) || near(corner) {
        None
    } else if phase < corner {
        Some(before)
    } else {
        Some(after)
    }
}

proptest! {
    // 256 cases unless PROPTEST_CASES asks for more (for soak runs).
    #![proptest_config(ProptestConfig {
        // The mirror check skips runs that have not reached their periodic regime.
        max_global_rejects: 100_000,
        ..common::cases(256)
    })]

    /// Stick means the slider does not move and friction can hold it; slip
    /// keeps the sign of its velocity; events strictly increase in time.
    #[test]
    fn stick_and_slip_invariants(d in any_device()) {
        let s = d.scenario(4);
        let (report, traj) = stickslip::run_with_trajectory(&s).unwrap();
        check_event_order(&report.events)?;
        check_trajectory(&s, &d, &report, &traj)?;
    }

    /// Between events the slip ODE changes the momentum m1 v1 + m2 v2 only
    /// by friction and the external force (no supports); across impulses
    /// it is conserved, so the balance holds over every slip interval.
    #[test]
    fn momentum_balance_over_slip_intervals(d in free_device(), incline in -0.2..0.2f64, load in -5e-3..5e-3f64) {
        let d = Device { incline, load, ..d };
        let s = d.scenario(4);
        let r = run(&s);
        let m = d.total_mass();
        let f_ext = load + m * 9.81 * incline.sin();
        let normal = m * 9.81 * incline.cos();
        for w in r.events.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            let Some(dir) = a.mode.direction() else { continue };
            let fk = d.mu_kinetic * normal;
            let p = |e: &Event| d.m1 * e.v1 + d.m2 * e.v2;
            let expected = (-dir.sign() * fk - f_ext) * (b.t - a.t);
            // p = m1 v1 + m2 v2 is a difference of two momenta of the stack's
            // size: rounding scales with the largest of them on the interval,
            // m1 times the stack's peak velocity (at most n d33 U / tau).
            let peak = d.m1 * s.gain() * d.amplitude / s.tau();
            let size = |e: &Event| d.m1 * e.v1.abs() + d.m2 * e.v2.abs();
            let scale = size(a).max(size(b)).max(expected.abs()).max(peak);
            // An event's time is located to 4 ulp (max(t, T)); the slider is
            // brought to rest there, so its momentum is known to M |a2| times
            // that. |a2| <= (m1 |xp''| + Fk + |F_ext|)/M, and |xp''| <= n d33 |du/dt|max / tau.
            let period = 1.0 / s.drive.frequency;
            let r = d.rise_fraction;
            let max_slope = d.amplitude / period * (1.0 / (1.0 - r) + if r > 0.0 { 1.0 / r } else { 0.0 });
            let force = d.m1 * s.gain() * max_slope / s.tau() + fk + f_ext.abs();
            let located = |t: f64| 4.0 * f64::EPSILON * t.max(period) * force;
            prop_close(
                p(b) - p(a),
                expected,
                Tol::Abs(1e-12 * scale + located(a.t) + located(b.t)),
                format_args!("from t={} to t={}: dp", a.t, b.t),
            )?;
        }
    }

    /// Mirror symmetry: with symmetric friction, no load, no incline and no
    /// supports on m1, the backward drive is U - u(t) shifted in time, so
    /// xp'' flips sign and the periodic step flips sign exactly.
    #[test]
    fn forward_backward_mirror(d in free_device()) {
        let fwd = Device { backward: false, ..d.clone() };
        let bwd = Device { backward: true, ..d };
        let rf = run(&fwd.scenario(6));
        let rb = run(&bwd.scenario(6));
        prop_assume!(rf.settled && rb.settled);
        // A step is a difference of positions: rounding scales with the
        // largest excursion of the run, which can dwarf a tiny net step
        // (measured over the default cases: 2.4e-14 of it; bound 8x).
        let scale = motion_scale(&rf);
        prop_close(-rb.steady_step, rf.steady_step, Tol::Abs(2e-13 * scale), "the backward step, mirrored")?;
    }

    /// Without supports, load or preload, every force is proportional to the
    /// total mass (Fk = mu M g, M a2 = m1 xp'' - ...), so scaling both masses
    /// by the same factor changes nothing.
    #[test]
    fn rigid_model_is_invariant_under_mass_scaling(d in free_device(), lambda in 0.2..5.0f64) {
        // On the exact engine: the adaptive one's event times also carry its
        // location on the dense output, which a slow come-to-rest amplifies
        // (a slip ending while the RC tail of a finite rise still pushes:
        // 2.1e-14 s off, and 2.9e-14 s between the two runs, soak seed 99).
        let exact = |mut s: Scenario| {
            s.solver.engine = EngineKind::Exact;
            run(&s)
        };
        let scaled = Device { m1: d.m1 * lambda, m2: d.m2 * lambda, ..d.clone() };
        let a = exact(d.scenario(3));
        let b = exact(scaled.scenario(3));
        prop_assert_eq!(a.events.len(), b.events.len());
        // Scaling changes the rounding, not the physics. A crossing of v2 = 0
        // moves by dv/|a2|: velocity rounding dv of up to 10 ulps of the
        // velocity scale (the stack's peak xp', at most n d33 U / tau) over a
        // deceleration of at least mu_k g (on a slow ramp only friction acts),
        // plus 1e-14 of the period. Measured over the default cases: 0.14 of
        // that bound for times, and steps within 6.8e-14 of the motion's
        // scale (bound 5e-13).
        let s = d.scenario(3);
        let v_scale = s.gain() * d.amplitude / s.tau();
        let time_tol = 1e-14 * a.period + 10.0 * f64::EPSILON * v_scale / (d.mu_kinetic * 9.81);
        for (x, y) in a.events.iter().zip(&b.events) {
            prop_assert_eq!(x.kind, y.kind);
            prop_close(x.t, y.t, Tol::Abs(time_tol), format_args!("{} vs {} (tolerance {})", x.t, y.t, time_tol))?;
        }
        for (x, y) in a.cycles.iter().zip(&b.cycles) {
            prop_close(x.step, y.step, Tol::Abs(5e-13 * motion_scale(&a)), format_args!("{} vs {}", x.step, y.step))?;
        }
    }

    /// Zero amplitude: nothing pushes the slider, and a held slider stays
    /// held when the external force is within the static limit.
    #[test]
    fn zero_amplitude_gives_no_motion(d in any_device()) {
        let d = Device { amplitude: 0.0, ..d };
        let m = d.total_mass();
        let f_ext = d.load + m * 9.81 * d.incline.sin();
        prop_assume!(f_ext.abs() <= d.mu_kinetic * d.mu_ratio * m * 9.81 * d.incline.cos());
        let r = run(&d.scenario(3));
        prop_assert!(r.events.is_empty(), "{:?}", r.events);
        prop_assert!(r.cycles.iter().all(|c| c.step == 0.0 && c.x2_start == 0.0));
        prop_assert_eq!(r.final_mode, Mode::Stick);
    }

    /// Shrinking rtol converges: against a run at rtol 1e-12, the error in
    /// every cycle's step is bounded by a fixed multiple of rtol: 100 rtol of
    /// the largest step (measured over the default cases: 22 rtol).
    #[test]
    fn shrinking_rtol_converges(d in any_device()) {
        let with_rtol = |rtol: f64| {
            let mut s = d.scenario(3);
            s.solver.rtol = rtol;
            run(&s)
        };
        let reference = with_rtol(1e-12);
        let scale = reference.cycles.iter().map(|c| c.step.abs()).fold(1e-12, f64::max);
        for rtol in [1e-6, 1e-9] {
            let r = with_rtol(rtol);
            prop_assert_eq!(r.events.len(), reference.events.len(), "rtol {}", rtol);
            for (x, y) in r.cycles.iter().zip(&reference.cycles) {
                prop_close(x.step, y.step, Tol::Abs(1e2 * rtol * scale), format_args!("rtol {}: step {} vs reference {}", rtol, x.step, y.step))?;
            }
        }
    }
}

/// The largest position or step magnitude of a run.
fn motion_scale(r: &Report) -> f64 {
    let steps = r.cycles.iter().map(|c| c.step.abs());
    let positions = r.events.iter().map(|e| e.x2.abs());
    steps.chain(positions).fold(f64::MIN_POSITIVE, f64::max)
}

fn check_event_order(events: &[Event]) -> Result<(), TestCaseError> {
    for w in events.windows(2) {
        prop_assert!(
            w[1].t > w[0].t,
            "event times must strictly increase: {:?}",
            w
        );
    }
    for e in events {
        match e.kind {
            EventKind::SlipToStick => prop_assert_eq!(e.mode, Mode::Stick),
            EventKind::StickToSlip | EventKind::Reversal => prop_assert!(e.mode != Mode::Stick),
            EventKind::Impulse => {}
        }
        if e.mode == Mode::Stick {
            prop_assert_eq!(e.v2, 0.0);
        }
    }
    Ok(())
}

/// Samples inside stick and slip intervals, with the required friction
/// recomputed from the trajectory's own `u` and `V` columns and the RC law:
/// `V' = (u - V)/tau`, `V'' = (du/dt - V')/tau`.
fn check_trajectory(
    s: &Scenario,
    d: &Device,
    report: &Report,
    traj: &Trajectory,
) -> Result<(), TestCaseError> {
    let tau = s.tau();
    let gain = s.gain();
    let m = d.total_mass();
    let normal = m * 9.81 * d.incline.cos();
    let fs = d.mu_kinetic * d.mu_ratio * normal;
    let f_ext = d.load + m * 9.81 * d.incline.sin();
    let [k1, c1, k3, _] = d.supports;
    let mut stick_x2: Option<f64> = None;
    let event_times: Vec<f64> = report.events.iter().map(|e| e.t).collect();
    for (i, row) in traj.rows.iter().enumerate() {
        let x = &row.state;
        // Rows at an event instant are the interval's ends (the bracket's
        // far side, v2 a rounding past zero), not its inside.
        let at_event = event_times
            .binary_search_by(|t| t.total_cmp(&row.t))
            .is_ok();
        // v2 = (p + m1 xp')/M with p close to -m1 xp': the rounding of that sum.
        let rounding = 8.0 * f64::EPSILON * (x.v1.abs() + x.v2.abs());
        match row.mode {
            Mode::Stick => {
                prop_assert_eq!(x.v2, 0.0);
                // x2 is constant over each stick interval (bit for bit).
                let held = *stick_x2.get_or_insert(x.x2);
                prop_assert_eq!(x.x2, held, "x2 moved in stick at t = {}", row.t);
                if let Some(du) = sawtooth_slope(s, row.t) {
                    let vd = (row.u - row.v) / tau;
                    let vdd = (du - vd) / tau;
                    let (xp, xpd, xpdd) = (gain * row.v, gain * vd, gain * vdd);
                    let f_req = -(d.m1 * xpdd + k1 * xp + c1 * xpd - (k1 + k3) * x.x2 - f_ext);
                    prop_assert!(
                        f_req.abs() <= fs * (1.0 + 1e-9) + 1e-12,
                        "row {i} t = {}: |F_req| = {} > Fs = {}",
                        row.t,
                        f_req.abs(),
                        fs
                    );
                }
            }
            Mode::SlipForward => {
                stick_x2 = None;
                prop_assert!(
                    at_event || x.v2 >= -rounding,
                    "slip_forward with v2 = {} at t = {}",
                    x.v2,
                    row.t
                );
            }
            Mode::SlipBackward => {
                stick_x2 = None;
                prop_assert!(
                    at_event || x.v2 <= rounding,
                    "slip_backward with v2 = {} at t = {}",
                    x.v2,
                    row.t
                );
            }
        }
    }
    // The trajectory ends where the report does.
    let last = traj.rows.last().unwrap();
    prop_assert_eq!(last.state.x2, report.final_state.x2);
    Ok(())
}

#[test]
fn released_slider_on_a_steep_incline_starts_in_slip() {
    // tan(0.5) = 0.546 > mu_s = 0.3: a slider at rest cannot be held (MODEL.md §9).
    let mut s = Scenario::table1();
    s.drive.amplitude = 0.0;
    s.environment.incline = 0.5;
    s.drive.cycles = 1;
    s.initial = Some(Initial::default());
    let r = run(&s);
    assert_eq!(r.events[0].kind, EventKind::StickToSlip);
    assert_eq!(r.events[0].mode, Mode::SlipBackward);
    // Constant acceleration g (sin - mu cos) downhill: x = -a t^2 / 2 at t = T
    // (measured 4.0e-16 relative; bound 5x).
    let a = 9.81 * (0.5f64.sin() - 0.3 * 0.5f64.cos());
    let expected = -0.5 * a * 1e-6;
    assert_close(
        r.final_state.x2,
        expected,
        Tol::Rel(2e-15),
        format_args!("{} vs {expected}", r.final_state.x2),
    );
}
