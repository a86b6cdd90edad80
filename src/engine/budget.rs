//! The work a run needs, bounded from below before it starts, against
//! `solver.max_steps`: a device too stiff for its drive is refused at once,
//! with what would run it, instead of stepping for minutes to the cap.
//!
//! Both bounds are lower bounds on the steps the engines take, so nothing
//! that could finish is refused. Per mode, `A` (its linear form's matrix) is
//! the same on every drive piece. On a piece of length `len` a mode costs
//! at least
//! - adaptive: `len rho / r`, `rho` the spectral radius of `A` and `r` the
//!   integrator's trusted radius: [`super::stability`] caps every step at
//!   `r / rho`, damped modes included (explicit steps need it for them too);
//! - exact: `|Im lambda| min(len, E / |Re lambda|) / 2` for each eigenvalue
//!   `lambda` of `A`: a sub-step covers at most one radian of every mode
//!   (`h <= 1 / |B|`, `|B| >= rho`), a step at most two sub-steps, and a
//!   mode damped by `E` e-folds no longer counts. The RC transient and real
//!   (non-oscillating) modes count nothing.
//!
//! Which mode holds when is unknown before the run; each cost is concave in
//! the time spent in its mode, so the cheapest mode held over the whole
//! piece bounds every sequence of modes from below.
//!
//! A stick whose state is frozen (the rigid model's) has no spectrum, but
//! it can hold only while the held force stays within the static window
//! `[-Fs, Fs]`: a drive that sweeps that force across the window forces a
//! slip, and a slip costs at least a step ([`FrozenStick`]). Each engine
//! also refuses a mode at its start where its time scale lies below the
//! time resolution there ([`adaptive_underflow`], [`exact_resolvable`]).

use nalgebra::SMatrix;

use super::exact::quiet;
use crate::drive::{Drive, Piece, SATURATED_X};
use crate::error::SimError;
use crate::integrators::Integrator;
use crate::model::Guard;
use crate::model::HybridModel;
use crate::vocabulary::Direction;
use crate::vocabulary::{Mode, PhysState};

/// E-folds after which a damped mode is taken as gone (`e^-37 < 2^-53`):
/// it has decayed below the rounding of the state it was part of.
const DECAY_E_FOLDS: f64 = 37.0;

/// Steps of the exact engine in a damped mode before it may skip the
/// quiet rest of a piece: half its first try's sub-steps (each step takes
/// one or two of them).
const QUIET_STEPS: f64 = (quiet::FIRST_TRY / 2) as f64;

/// Steps of the exact engine per radian of a mode: one step carries at
/// most two sub-steps of at most one radian each.
const EXACT_RADIANS_PER_STEP: f64 = 2.0;

/// Which engine runs, as far as its work is concerned.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Work {
    /// The adaptive engine with the named integrator and its trusted radius.
    Adaptive {
        /// The integrator's name.
        method: &'static str,
        /// Its [`crate::integrators::Integrator::trusted_radius`].
        radius: f64,
    },
    /// The exact engine.
    Exact,
    /// The exact engine as it steps today, every mode at `h = 1 / |B|`
    /// however damped (`|lambda| len / 2`): what the advice promises, so
    /// that it never sends a run to an engine that would refuse it too.
    ExactUndamped,
}

impl Work {
    /// The adaptive engine with `integrator`.
    pub(crate) fn of<I: Integrator<N>, const N: usize>(integrator: &I) -> Self {
        Work::Adaptive {
            method: integrator.name(),
            radius: integrator.trusted_radius(),
        }
    }

    fn method(self) -> &'static str {
        match self {
            Work::Adaptive { method, .. } => method,
            Work::Exact | Work::ExactUndamped => "exact",
        }
    }
}

/// One mode's matrix and its eigenvalues.
struct ModeSpectrum {
    mode: Mode,
    /// `(|Re lambda|, |Im lambda|, |lambda|)` per eigenvalue.
    eigenvalues: Vec<(f64, f64, f64)>,
}

impl ModeSpectrum {
    fn of<const N: usize>(mode: Mode, a: &SMatrix<f64, N, N>) -> Option<Self> {
        let eigenvalues = super::stability::eigenvalues(a)?
            .into_iter()
            .map(|l| (l.re.abs(), l.im.abs(), l.norm()))
            .collect();
        Some(Self { mode, eigenvalues })
    }

    fn radius(&self) -> f64 {
        self.eigenvalues.iter().fold(0.0f64, |r, e| r.max(e.2))
    }

    /// Steps at least, on a piece of length `len` held in this mode.
    fn cost(&self, work: Work, len: f64) -> f64 {
        match work {
            Work::Adaptive { radius, .. } => len * self.radius() / radius,
            Work::Exact => self
                .eigenvalues
                .iter()
                .map(|&(re, im, _)| {
                    let walked = im * len.min(DECAY_E_FOLDS / re) / EXACT_RADIANS_PER_STEP;
                    // A mode that dies out within the piece may have its
                    // quiet rest skipped from the first try on, which can
                    // come before the 37 e-folds.
                    if re * len >= quiet::DECAY_E_FOLDS {
                        walked.min(QUIET_STEPS)
                    } else {
                        walked
                    }
                })
                .fold(0.0, f64::max),
            Work::ExactUndamped => len * self.radius() / EXACT_RADIANS_PER_STEP,
        }
    }

    /// The time scale of the mode the cost counts, s.
    fn scale(&self, work: Work) -> f64 {
        match work {
            Work::Adaptive { .. } | Work::ExactUndamped => 1.0 / self.radius(),
            Work::Exact => 1.0 / self.eigenvalues.iter().fold(0.0f64, |r, e| r.max(e.1)),
        }
    }
}

/// The lower bound on a run's steps, and the mode that sets it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Estimate {
    /// Steps per cycle, at least.
    pub per_cycle: f64,
    /// The cheapest mode (it sets the bound).
    pub mode: Mode,
    /// Its time scale, s.
    pub scale: f64,
}

/// The lower bound on the steps of one cycle with `work`; `None` where a
/// mode's eigenvalues cannot be had (no bound, no refusal).
pub(crate) fn estimate<M: HybridModel<N>, const N: usize>(
    model: &M,
    drive: &Drive,
    work: Work,
) -> Option<Estimate> {
    let pieces = cycle_pieces(drive);
    let spectra = [Mode::Stick, Mode::SlipForward, Mode::SlipBackward]
        .into_iter()
        .map(|mode| {
            let form = model.linear_form(mode, &pieces[0])?;
            ModeSpectrum::of(mode, &form.a)
        })
        .collect::<Option<Vec<_>>>()?;
    let frozen = spectra[0].radius() == 0.0;
    let mut per_cycle = 0.0;
    let mut costliest: (f64, Mode, f64) = (-1.0, Mode::Stick, f64::INFINITY);
    for piece in &pieces {
        let len = piece.length;
        fn cheapest(spectra: &[ModeSpectrum], work: Work, len: f64) -> (f64, &ModeSpectrum) {
            spectra
                .iter()
                .map(|s| (s.cost(work, len), s))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .expect("a mode")
        }
        let (cost, mode, scale) = match FrozenStick::of(model, piece).filter(|_| frozen) {
            // Stick costs by its window, the slips by their spectra.
            Some(stick) => {
                let (_, slip) = cheapest(&spectra[1..], work, len);
                let split = stick.split(len, |t| slip.cost(work, t));
                if split.stick >= split.slip {
                    (split.total(), Mode::Stick, stick.scale(len))
                } else {
                    (split.total(), slip.mode, slip.scale(work))
                }
            }
            None => {
                let (cost, s) = cheapest(&spectra, work, len);
                (cost, s.mode, s.scale(work))
            }
        };
        per_cycle += cost;
        if cost > costliest.0 {
            costliest = (cost, mode, scale);
        }
    }
    Some(Estimate {
        per_cycle,
        mode: costliest.1,
        scale: costliest.2,
    })
}

/// A stick with a frozen state on one piece: the held force is `f(s) =
/// c y + d1 + d2 s + d3 e^{-s/tau}` with `y` constant, so it moves at the
/// drive's rate `f'(s) = d2 - (d3/tau) e^{-s/tau}`, the same at every `y`.
/// One stick phase on a stretch where `f` is monotone spans at most the
/// static window, `|Delta f| <= window`; a phase that holds across a zero of
/// `f'` spans at most twice it. So `K` stick phases cover at most
/// `window (K + zeros)` of `int |f'|`, and between two of them the slider
/// slips, at least one step.
struct FrozenStick {
    /// `d2` and `d3 / tau`, N/s.
    slope: f64,
    transient: f64,
    inv_tau: f64,
    /// `Fs_forward + Fs_backward`, N.
    window: f64,
}

/// How one piece's least cost splits between stick and slip. The steps
/// that end stick phases are slip steps, so the two bounds hold at once
/// and do not add: the piece costs the larger.
struct Split {
    /// Stick phases forced, at least.
    stick: f64,
    /// Slip steps, at least.
    slip: f64,
}

impl Split {
    fn total(&self) -> f64 {
        self.stick.max(self.slip)
    }
}

/// Sub-intervals of a piece the stick rate is bounded on.
const STICK_SAMPLES: usize = 64;

impl FrozenStick {
    fn of<M: HybridModel<N>, const N: usize>(model: &M, piece: &Piece) -> Option<Self> {
        let terms = model
            .guard_form(Mode::Stick, piece, Guard::StaticLimit(Direction::Forward))
            .drive?;
        let [_, d2, d3] = terms.d;
        let friction = model.friction();
        let window =
            friction.static_limit(Direction::Forward) + friction.static_limit(Direction::Backward);
        (window > 0.0).then_some(Self {
            slope: d2,
            transient: if terms.inv_tau.is_finite() {
                d3 * terms.inv_tau
            } else {
                0.0
            },
            inv_tau: terms.inv_tau,
            window,
        })
    }

    /// `f'(s)`, N/s (the transient dropped where every form of the drive drops it).
    fn rate(&self, s: f64) -> f64 {
        let x = s * self.inv_tau;
        if self.transient == 0.0 || x >= SATURATED_X {
            self.slope
        } else {
            self.slope - self.transient * (-x).exp()
        }
    }

    /// The least cost of the piece over every split of its time between
    /// stick and slip, `slip(t)` the least cost of slipping for `t` (concave,
    /// so one stretch of it bounds any number). `f'` is monotone in `s`, so
    /// on a sub-interval without its zero `|f'|` is least at an end: the
    /// stick cost of a stick time `sigma` is at least the `sigma` cheapest
    /// sub-intervals filled first.
    fn split(&self, len: f64, slip: impl Fn(f64) -> f64) -> Split {
        let h = len / STICK_SAMPLES as f64;
        let ends: Vec<f64> = (0..=STICK_SAMPLES)
            .map(|i| self.rate(i as f64 * h))
            .collect();
        let mut zeros = 0.0;
        let mut rates: Vec<f64> = ends
            .windows(2)
            .map(|w| {
                if w[0].signum() != w[1].signum() {
                    zeros += 1.0;
                    0.0
                } else {
                    w[0].abs().min(w[1].abs()) * h / self.window
                }
            })
            .collect();
        rates.sort_by(f64::total_cmp);
        // `K` phases need `K - 1` slips between them; the piece's ends and
        // the zeros of `f'` may hold phases the window does not count.
        let forced = |swept: f64| (swept - zeros - 1.0).max(0.0);
        let mut best = Split {
            stick: f64::INFINITY,
            slip: f64::INFINITY,
        };
        let mut swept = 0.0;
        for k in 0..=STICK_SAMPLES {
            // Stick time in [k h, (k+1) h]: at least the k cheapest
            // sub-intervals swept, and the rest of the piece slipped.
            let candidate = Split {
                stick: forced(swept),
                slip: slip((len - (k + 1) as f64 * h).max(0.0)),
            };
            if candidate.total() < best.total() {
                best = candidate;
            }
            swept += rates.get(k).copied().unwrap_or(0.0);
        }
        best
    }

    /// The mean time a stick phase can last on the piece, s.
    fn scale(&self, len: f64) -> f64 {
        let swept = self
            .split(len, |t| if t > 0.0 { f64::INFINITY } else { 0.0 })
            .stick;
        if swept > 0.0 {
            len / swept
        } else {
            f64::INFINITY
        }
    }
}

/// The drive pieces of the first cycle (every cycle has their lengths).
fn cycle_pieces(drive: &Drive) -> Vec<Piece> {
    let mut pieces = vec![drive.first_piece()];
    while let Some(next) = drive.next_piece(pieces.last().expect("one piece"))
        && next.period == 0
    {
        pieces.push(next);
    }
    pieces
}

/// Refuses a run whose steps, bounded from below, exceed `max_steps`,
/// naming the mode and time scale that set the bound, and what would run
/// it (fewer cycles, a larger budget, another method or engine).
pub(crate) fn check<M: HybridModel<N>, const N: usize>(
    model: &M,
    drive: &Drive,
    work: Work,
    max_steps: u64,
) -> Result<(), SimError> {
    let Some(estimate) = estimate(model, drive, work) else {
        return Ok(());
    };
    let steps = estimate.per_cycle * drive.cycles() as f64;
    if steps <= max_steps as f64 {
        return Ok(());
    }
    Err(SimError::WorkEstimate {
        engine: match work {
            Work::Adaptive { method, .. } => format!("adaptive engine ({method})"),
            Work::Exact | Work::ExactUndamped => "exact engine".to_string(),
        },
        steps,
        cycles: drive.cycles(),
        max_steps,
        mode: estimate.mode,
        scale: estimate.scale,
        advice: advice(model, drive, work, &estimate, max_steps),
    })
}

/// What would run a refused scenario, as a sentence.
fn advice<M: HybridModel<N>, const N: usize>(
    model: &M,
    drive: &Drive,
    work: Work,
    refused: &Estimate,
    max_steps: u64,
) -> String {
    let steps = refused.per_cycle * drive.cycles() as f64;
    let mut ways = Vec::new();
    // The integrator with the largest trusted radius.
    let dop853 = Work::of(&crate::integrators::Dop853::<N>::new());
    let fit = (max_steps as f64 / refused.per_cycle).floor();
    if fit >= 1.0 {
        ways.push(format!("drive.cycles <= {fit}"));
    }
    // The budget is a u64: a bound beyond it cannot be granted.
    if steps < u64::MAX as f64 {
        ways.push(format!("solver.max_steps >= {:.3e}", steps.ceil()));
    }
    let others: &[Work] = match work {
        Work::Adaptive { method, .. } if method != dop853.method() => {
            &[dop853, Work::ExactUndamped]
        }
        Work::Adaptive { .. } => &[Work::ExactUndamped],
        Work::Exact | Work::ExactUndamped => &[dop853],
    };
    for &other in others {
        let Some(e) = estimate(model, drive, other) else {
            continue;
        };
        let needed = e.per_cycle * drive.cycles() as f64;
        if needed <= max_steps as f64 {
            ways.push(match other {
                Work::Adaptive { method, .. } => {
                    format!("solver.method = \"{method}\" (at least {needed:.3e} steps)")
                }
                Work::Exact | Work::ExactUndamped => {
                    format!("solver.engine = \"exact\" (some {needed:.3e} steps)")
                }
            });
        }
    }
    ways.push("a softer or more damped device".to_string());
    let mut text = ways.join(", or ");
    if matches!(work, Work::Adaptive { .. }) {
        text.push_str(
            "; solver.rtol does not change this bound (it is the step that keeps the \
             integrator stable, not accurate)",
        );
    }
    text
}

/// The step sizes at an adaptive step below the time resolution.
pub(crate) struct ShortStep {
    /// The step asked for.
    pub(crate) h: f64,
    /// The mode's stability cap on the step.
    pub(crate) stable: f64,
    /// The integrator's trusted stability radius behind that cap.
    pub(crate) radius: f64,
    /// The shortest step the time resolution allows.
    pub(crate) min_step: f64,
}

/// The step error of the adaptive engine at absolute time `t` where a step
/// of length `h` is below `min_step`, the shortest the time
/// resolution allows: [`SimError::Unresolvable`] where the mode's stability
/// cap `stable` (radius `radius`) set it, else a plain underflow.
pub(crate) fn adaptive_underflow(
    short: ShortStep,
    t: f64,
    mode: Mode,
    state: PhysState,
) -> SimError {
    let ShortStep {
        h,
        stable,
        radius,
        min_step,
    } = short;
    if stable < min_step {
        SimError::Unresolvable {
            engine: "adaptive engine",
            t,
            mode,
            scale: stable / radius,
            step: stable,
            resolution: min_step,
            state,
        }
    } else {
        SimError::StepSizeUnderflow { t, h, mode, state }
    }
}

/// Beyond this rate the exact engine's Taylor terms (`B^k / k!`, `k <=
/// 19`, each formed as `B (B^(k-1) / (k-1)!)` over `K` entries, then
/// divided by `k`) overflow: `x^19 K / 18! <= f64::MAX` up to 1.05e17.
const EXACT_MAX_RATE: f64 = 1e17;

/// Refuses a mode of the exact engine, entered at `t`, whose rate (the
/// state block of its balanced matrix `b`, `N` state rows) the engine
/// cannot resolve: sub-steps of `1 / rate` below the event tolerance
/// `resolution` there, or Taylor terms that overflow.
pub(crate) fn exact_resolvable<const K: usize>(
    b: &SMatrix<f64, K, K>,
    n: usize,
    t: f64,
    resolution: f64,
    mode: Mode,
    state: impl FnOnce() -> PhysState,
) -> Result<(), SimError> {
    let rate = (0..n)
        .map(|i| (0..n).map(|j| b[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    if rate * resolution <= 1.0 && rate <= EXACT_MAX_RATE {
        return Ok(());
    }
    // The engine's rate is a norm; the time scale to report is the motion's.
    let block = SMatrix::<f64, K, K>::from_fn(|i, j| if i < n && j < n { b[(i, j)] } else { 0.0 });
    let radius = super::stability::eigenvalues(&block)
        .map_or(rate, |ls| ls.iter().map(|l| l.norm()).fold(0.0, f64::max));
    Err(SimError::Unresolvable {
        engine: "exact engine",
        t,
        mode,
        scale: 1.0 / radius,
        step: 1.0 / rate,
        resolution: resolution.max(1.0 / EXACT_MAX_RATE),
        state: state(),
    })
}
