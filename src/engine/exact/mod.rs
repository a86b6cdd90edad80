//! The exact engine (`solver.engine = "exact"`): on every (mode, piece)
//! both models are linear ODEs driven by `1`, `s` and `exp(-s/tau)`, so
//! the state is propagated in closed form ([`linear`]) and every guard
//! crossing is isolated with a proof ([`isolate`]), not found by sampling.
//! It shares the hybrid loop (breakpoints, transitions, events) with the
//! adaptive engine through [`Stepper`].

pub mod domain;
pub mod isolate;
pub mod linear;
mod memo;
pub(crate) mod quiet;
mod walk;

use std::rc::Rc;

use nalgebra::{SMatrix, SVector};

use crate::drive::Drive;
use crate::drive::Piece;
use crate::engine::zeno::ZenoGuard;
use crate::engine::{Crossed, Engine, EngineConfig, Observer, PieceEnd, RunEnd, Stepper};
use crate::error::SimError;
use crate::model::Guard;
use crate::model::linear::guard_functional;
use crate::model::{LinearModel, drive_terms};
use crate::vocabulary::{Mode, PhysState};

#[cfg(test)]
use isolate::sub_step;
use isolate::{ExpLinear, GuardLine, MAX_GUARDS};
use linear::{Augmented, TAYLOR_TERMS};
use walk::{Ended, Stretch};

/// The exact stepper: closed-form propagation, proven isolation.
#[derive(Debug, Default)]
pub struct Exact<const K: usize> {
    /// Per (mode, segment of the period): the propagator and the guards,
    /// the same in every period.
    /// Indexed by [`cache_slot`]: a lookup per mode start, so no hashing.
    cache: Vec<Option<Rc<ModePiece<K>>>>,
    evaluations: u64,
    /// Over the first period's pieces so far, the fewest sub-steps they can
    /// take ([`Exact::least_steps`]).
    least_steps: f64,
    /// Closed-form modes' outcomes by their inputs ([`memo`]).
    memo: memo::Memo,
}

/// The exact propagation of one mode on one segment, with its guards.
#[derive(Debug)]
struct ModePiece<const K: usize> {
    aug: Augmented<K>,
    lines: Vec<GuardLine<K>>,
    /// The RC transient, where it is taken out of the matrix.
    pulse: Option<Pulse<K>>,
    /// The norm of the mode's own balanced matrix `A`, 1/s (for messages).
    rate: f64,
    /// Whether every guard is an [`ExpLinear`] (a property of the
    /// functionals, not of the state).
    closed: bool,
    /// Whether the state rows of `B` are zero (a held slider): then every
    /// power of `B` has zero state rows, and `exp(B s)` leaves `y` as it is.
    still: bool,
    /// Whether the second guard [mirrors](GuardLine::mirrors) the first
    /// (a stick's two static limits): one polynomial serves both.
    mirrored: bool,
    /// Whether the mode's fast dynamics can die out within the piece, so
    /// that its quiet rest may be skipped ([`quiet`]).
    quiet: bool,
}

/// The RC transient `w3 = gamma e^{-s/tau}` split off a mode whose own
/// dynamics are slow against `tau` (`tau |A| <= 1/2`, [`Pulse::split`]).
///
/// Why: in the augmented matrix the transient's rate `1/tau` sets the norm,
/// so the sub-step is `tau` long on the whole piece (a cost of the piece's
/// length over `tau`), and the closed form's slope `B = g' + C/tau` is the
/// difference of two terms of size `C/tau`, all rounding once `tau` is
/// small (at `tau = 1e-12` s its error is 1e3 m/s^2 against friction's
/// 3 m/s^2). With `y = y~ + v w3`, `(I + tau A) v = -tau f3`, the state
/// `y~` obeys the mode's ODE without the transient, whose norm is `|A|`,
/// and `w3` itself is the exact exponential; each guard is then a smooth
/// part on `y~` plus `kappa w3`.
#[derive(Debug)]
struct Pulse<const K: usize> {
    /// `v` (unbalanced; zero in the drive rows).
    v: SVector<f64, K>,
    /// Per guard line, `kappa`: the guard's share of `w3` (unbalanced).
    kappa: [f64; MAX_GUARDS],
}

/// A transient term below this fraction of a guard's scale is its rounding.
const PULSE_NEGLIGIBLE: f64 = 1.0 / (1u64 << 60) as f64;

impl<const K: usize> Pulse<K> {
    /// `Some((M~, v))`, `M~` the augmented matrix with the transient's row
    /// and column cleared, where the transient is fast against both the
    /// mode (`tau |A| <= 1/2`: `I + tau A` is then well conditioned) and
    /// the piece (`2^10 tau` within it: a slower transient is walked as the
    /// coupled system, whose sub-step it sets anyway).
    fn split<const N: usize>(
        m: &SMatrix<f64, K, K>,
        piece: &Piece,
    ) -> Option<(SMatrix<f64, K, K>, SVector<f64, K>)> {
        let tau = piece.tau;
        if tau == 0.0 || tau * SPLIT_PIECE_TAUS > piece.duration() {
            return None;
        }
        let (a, d, norm) = state_block::<N, K>(m);
        // NaN (an overflowed norm) is no split.
        if tau * norm > 0.5 || norm.is_nan() {
            return None;
        }
        // (I + tau A_b) (D^-1 v) = -tau D^-1 f3, A_b = D^-1 A D.
        let f3 = SVector::<f64, N>::from_fn(|i, _| m[(i, K - 1)]);
        let rhs = -f3.component_div(&d) * tau;
        // A dynamic copy: nalgebra's LU needs a dimension it can name.
        let lhs = SMatrix::<f64, N, N>::identity() + a * tau;
        let u = nalgebra::DMatrix::from_iterator(N, N, lhs.iter().copied())
            .lu()
            .solve(&nalgebra::DVector::from_iterator(N, rhs.iter().copied()))?;
        let mut v = SVector::<f64, K>::zeros();
        for i in 0..N {
            v[i] = u[i] * d[i];
        }
        if !v.iter().all(|x| x.is_finite()) {
            return None;
        }
        let mut smooth = *m;
        smooth.column_mut(K - 1).fill(0.0);
        Some((smooth, v))
    }
}

/// The state block `A` of `m`, balanced, with its scales and its norm
/// (the mode's own rate, without the drive's).
fn state_block<const N: usize, const K: usize>(
    m: &SMatrix<f64, K, K>,
) -> (SMatrix<f64, N, N>, SVector<f64, N>, f64) {
    let mut a = m.fixed_view::<N, N>(0, 0).into_owned();
    let d = crate::engine::stability::balance(&mut a);
    let norm = (0..N)
        .map(|i| a.row(i).iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    (a, d, norm)
}

/// Trajectory points over a split piece walked in one jump.
const TRAJECTORY_POINTS: f64 = 64.0;

/// A transient is split off a piece only if the piece is this many `tau` long.
const SPLIT_PIECE_TAUS: f64 = 1024.0;

/// Most sub-steps a piece may need: beyond `2^50` the count of sub-steps
/// in a jump of [`Augmented::advance_far`] is no longer exact in `f64`.
const MAX_SUB_STEPS: f64 = (1u64 << 50) as f64;

impl<const K: usize> ModePiece<K> {
    /// The mode's propagator and guards on `piece`; an error where the
    /// piece needs more sub-steps than the propagation can count.
    fn new<M, const N: usize>(model: &M, mode: Mode, piece: &Piece) -> Result<Self, SimError>
    where
        M: LinearModel<N, K>,
    {
        let m = model.augmented_matrix(mode, piece);
        let rate = state_block::<N, K>(&m).2;
        let (matrix, v) = match Pulse::split::<N>(&m, piece) {
            Some((smooth, v)) => (smooth, Some(v)),
            None => (m, None),
        };
        let aug = Augmented::new(matrix, piece.duration());
        let sub_steps = piece.duration() / aug.h;
        if sub_steps > MAX_SUB_STEPS || sub_steps.is_nan() {
            return Err(SimError::ExactDomain {
                reason: format!(
                    "a drive piece of {:e} s needs {sub_steps:e} sub-steps of {:e} s \
                     (1 over the norm of mode {mode}'s balanced matrix), more than 2^50",
                    piece.duration(),
                    aug.h
                ),
                remedy: "use solver.engine = \"adaptive\", a higher drive.frequency, \
                         or a softer device"
                    .to_string(),
            });
        }
        let mut kappa = [0.0; MAX_GUARDS];
        let lines = Guard::of_mode(mode)
            .iter()
            .enumerate()
            .map(|(i, &g)| {
                let mut c = guard_functional(model, g, mode, piece);
                if let Some(v) = &v {
                    kappa[i] = c.fixed_rows::<N>(0).dot(&v.fixed_rows::<N>(0)) + c[K - 1];
                    c[K - 1] = 0.0;
                }
                GuardLine::new(g, aug.balance_functional(&c), &aug)
            })
            .collect::<Vec<_>>();
        let closed = if v.is_some() {
            lines.iter().all(|l| l.c2.iter().all(|&x| x == 0.0))
        } else {
            let zero = SVector::<f64, K>::zeros();
            lines
                .iter()
                .all(|l| ExpLinear::of(l, &zero, piece.tau).is_some())
        };
        let still = (0..N).all(|i| aug.b.row(i).iter().all(|&x| x == 0.0));
        let mirrored = matches!(&lines[..], [a, b] if b.mirrors(a));
        let quiet = !closed && quiet::eligible(&aug, piece.duration());
        Ok(Self {
            aug,
            lines,
            pulse: v.map(|v| Pulse { v, kappa }),
            rate,
            closed,
            still,
            mirrored,
            quiet,
        })
    }

    /// `err` from the step budget, with its cause: the sub-step, what sets
    /// it, and how many of them the piece takes.
    fn over_budget(&self, err: SimError, mode: Mode, piece: &Piece) -> SimError {
        let SimError::TooManySteps { steps, t, .. } = err else {
            return err;
        };
        let source = match (&self.pulse, piece.tau) {
            (None, tau) if tau > 0.0 && 1.0 / tau > self.rate => {
                format!("the RC rate 1/tau = {:e} 1/s", 1.0 / tau)
            }
            _ => format!(
                "mode {mode}'s own rate (the stack's or the supports' frequency and damping), {:e} 1/s",
                self.rate
            ),
        };
        SimError::ExactDomain {
            reason: format!(
                "too many steps ({steps}) at t = {t:e} s: the exact engine walks mode {mode} \
                 in sub-steps of {:e} s, 1 over the norm {:e} 1/s of its balanced matrix, set by \
                 {source}; a drive piece of {:e} s takes {:e} of them",
                self.aug.h,
                self.aug.norm,
                piece.duration(),
                piece.duration() / self.aug.h
            ),
            remedy: "raise solver.max_steps, run fewer drive.cycles, or use \
                     solver.engine = \"adaptive\""
                .to_string(),
        }
    }

    /// The balanced augmented state of `state` at local time `s`.
    fn augment<M, const N: usize>(
        &self,
        model: &M,
        mode: Mode,
        piece: &Piece,
        s: f64,
        state: &PhysState,
    ) -> SVector<f64, K>
    where
        M: LinearModel<N, K>,
    {
        let y = model.coords(mode, piece, s, state);
        let w = drive_terms(piece, s);
        let mut z = SVector::<f64, K>::from_fn(|i, _| if i < N { y[i] } else { w[i - N] });
        if let Some(pulse) = &self.pulse {
            z -= pulse.v * w[2];
            z[K - 1] = 0.0;
        }
        self.aug.balance(&z)
    }

    /// The physical state of balanced `zt` at local time `s`, its positions
    /// measured from `origin`.
    fn physical<M, const N: usize>(
        &self,
        model: &M,
        mode: Mode,
        piece: &Piece,
        s: f64,
        zt: &SVector<f64, K>,
        origin: f64,
    ) -> PhysState
    where
        M: LinearModel<N, K>,
    {
        self.local(model, mode, piece, s, zt).shifted(origin)
    }

    /// [`ModePiece::physical`] before the shift to the origin (a
    /// remembered outcome is shifted to each use's own).
    fn local<M, const N: usize>(
        &self,
        model: &M,
        mode: Mode,
        piece: &Piece,
        s: f64,
        zt: &SVector<f64, K>,
    ) -> PhysState
    where
        M: LinearModel<N, K>,
    {
        let mut z = self.aug.unbalance(zt);
        if let Some(pulse) = &self.pulse {
            z += pulse.v * drive_terms(piece, s)[2];
        }
        let y = SVector::<f64, N>::from_fn(|i, _| z[i]);
        model.physical(mode, piece, s, &y)
    }

    /// Guard `i`'s transient term `kappa w3` at local time `s` (0 unsplit).
    fn pulse_term(&self, i: usize, piece: &Piece, s: f64) -> f64 {
        match &self.pulse {
            Some(pulse) if pulse.kappa[i] != 0.0 => pulse.kappa[i] * drive_terms(piece, s)[2],
            _ => 0.0,
        }
    }

    /// Whether some guard's transient term at `s` is above the rounding of
    /// the guard's value from `zt`.
    #[inline]
    fn pulse_matters(&self, piece: &Piece, s: f64, zt: &SVector<f64, K>) -> bool {
        self.pulse.is_some() && self.pulse_shows(piece, s, zt)
    }

    /// [`ModePiece::pulse_matters`] for a split piece (kept out of line).
    #[inline(never)]
    fn pulse_shows(&self, piece: &Piece, s: f64, zt: &SVector<f64, K>) -> bool {
        self.lines.iter().enumerate().any(|(i, line)| {
            let scale = line.c.abs().dot(&zt.abs());
            self.pulse_term(i, piece, s).abs() > PULSE_NEGLIGIBLE * scale
        })
    }

    /// Guard `i` as an [`ExpLinear`] from balanced `zt` at local time `s`.
    fn exp_linear(
        &self,
        i: usize,
        zt: &SVector<f64, K>,
        piece: &Piece,
        s: f64,
    ) -> Option<ExpLinear> {
        let line = &self.lines[i];
        if self.pulse.is_some() {
            return Some(ExpLinear::split(
                line,
                zt,
                self.pulse_term(i, piece, s),
                piece.tau,
            ));
        }
        ExpLinear::of(line, zt, piece.tau)
    }
}

/// The cache index of (mode, segment).
fn cache_slot(mode: Mode, segment: usize) -> usize {
    let m = match mode {
        Mode::Stick => 0,
        Mode::SlipForward => 1,
        Mode::SlipBackward => 2,
    };
    3 * segment + m
}

impl<const K: usize> Exact<K> {
    /// A fresh stepper.
    pub fn new() -> Self {
        Self {
            cache: Vec::new(),
            evaluations: 0,
            least_steps: 0.0,
            memo: memo::Memo::default(),
        }
    }

    /// The fewest sub-steps `piece` takes whatever its modes: none if some
    /// mode is closed (a jump over the piece), else its length over twice
    /// the longest sub-step of its modes (double sub-steps). A mode that
    /// cannot be built is left out (it only shortens the longest).
    fn least_steps<M, const N: usize>(&mut self, model: &M, piece: &Piece) -> (f64, f64)
    where
        M: LinearModel<N, K>,
    {
        let mut longest = 0.0f64;
        for mode in [Mode::Stick, Mode::SlipForward, Mode::SlipBackward] {
            if let Ok(cached) = self.mode_piece(model, mode, piece) {
                // A closed mode jumps over the piece, a quiet one may.
                if cached.closed || cached.quiet {
                    return (0.0, f64::INFINITY);
                }
                longest = longest.max(cached.aug.h);
            }
        }
        (piece.duration() / (2.0 * longest), longest)
    }

    /// The cached propagation of `mode` on `piece`'s segment.
    #[inline]
    fn mode_piece<M, const N: usize>(
        &mut self,
        model: &M,
        mode: Mode,
        piece: &Piece,
    ) -> Result<Rc<ModePiece<K>>, SimError>
    where
        M: LinearModel<N, K>,
    {
        let slot = cache_slot(mode, piece.segment);
        if let Some(Some(cached)) = self.cache.get(slot) {
            return Ok(Rc::clone(cached));
        }
        if self.cache.len() <= slot {
            self.cache.resize(slot + 1, None);
        }
        let built = Rc::new(ModePiece::new(model, mode, piece)?);
        self.cache[slot] = Some(Rc::clone(&built));
        Ok(built)
    }
}

/// Runs the hybrid system with the exact engine, handing its events and
/// cycle boundaries to `observer` as they happen.
pub fn simulate_exact_streamed<M, O, const N: usize, const K: usize>(
    model: &M,
    drive: &Drive,
    config: &EngineConfig,
    observer: &mut O,
) -> Result<RunEnd, SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    assert_eq!(K, N + 3, "the augmented state has three drive terms");
    let mut stepper = Exact::<K>::new();
    Engine::new(model, drive, &mut stepper, config, observer).run()
}

/// Refuses, on the first period, a run that cannot finish within
/// `solver.max_steps`: its pieces' fewest sub-steps ([`Exact::least_steps`])
/// over all cycles exceed it. (Later pieces repeat the first period's.)
fn refuse_unfinishable<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    piece: &Piece,
) -> Result<(), SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let (least, longest) = engine.stepper.least_steps(engine.model, piece);
    engine.stepper.least_steps += least;
    let cycles = engine.drive.cycles() as f64;
    let needed = engine.stepper.least_steps * cycles;
    let budget = engine.config.max_steps as f64;
    if needed <= budget {
        return Ok(());
    }
    Err(SimError::ExactDomain {
        reason: format!(
            "the run needs at least {needed:e} sub-steps, more than solver.max_steps = {budget:e}: \
             the exact engine walks this device in sub-steps of at most {longest:e} s \
             (1 over the norm of its modes' balanced matrices: the stack's or the supports' \
             frequency, or 1/tau), and a drive piece is {:e} s long, over {cycles:e} cycles",
            piece.duration()
        ),
        remedy: "raise solver.max_steps, run fewer drive.cycles or at a higher drive.frequency, \
                 or use solver.engine = \"adaptive\""
            .to_string(),
    })
}

/// The width to which a crossing near local time `s` is located: the
/// engine's (4 ulp of the absolute time), or where a transient is split
/// off (it may be shorter than that ulp) 4 ulp of the local time, and of
/// `tau` at least.
fn tolerance<M, O, const N: usize, const K: usize>(
    engine: &Engine<'_, M, Exact<K>, O, N>,
    cached: &ModePiece<K>,
    piece: &Piece,
    s: f64,
) -> f64
where
    M: LinearModel<N, K>,
    O: Observer,
{
    match cached.pulse {
        Some(_) => 4.0 * f64::EPSILON * s.abs().max(piece.tau),
        None => engine.event_tolerance(piece, s),
    }
}

/// The transient term's Taylor polynomial, `e (-u len/tau)^k / k!`, added
/// to a guard's polynomial over a sub-step of length `len <= tau`.
fn add_pulse(p: &mut [f64; TAYLOR_TERMS], e: f64, len: f64, inv_tau: f64) {
    let ratio = -len * inv_tau;
    let mut term = e;
    for (k, pk) in p.iter_mut().enumerate() {
        *pk += term;
        term *= ratio / (k + 1) as f64;
    }
}

impl<M, const N: usize, const K: usize> Stepper<M, N> for Exact<K>
where
    M: LinearModel<N, K>,
{
    // The stepper works in piece-local time `s` (as the adaptive engine
    // does): a transient shorter than the ulp of the absolute time is then
    // still resolved, and absolute times are formed only for events.
    fn integrate_piece<O: Observer>(
        engine: &mut Engine<'_, M, Self, O, N>,
        piece: &Piece,
        mut mode: Mode,
        mut state: PhysState,
        zeno: &mut ZenoGuard,
    ) -> Result<PieceEnd, SimError> {
        if piece.period == 0 {
            refuse_unfinishable(engine, piece)?;
        }
        let mut s = 0.0;
        let mut mode_start = s;
        loop {
            let stretch = Stretch::start(engine, piece, (mode, mode_start), s, &state)?;
            let (guard, se, at_se) = match walk::walk(engine, &stretch, s, &state)? {
                Ended::Piece(end) => return Ok(end),
                Ended::Event { guard, se, at_se } => (guard, se, at_se),
            };
            match engine.cross(zeno, piece, mode, guard, se, at_se)? {
                Crossed::AtPieceEnd(end) => return Ok(end),
                Crossed::Continue { mode: m, state: st } => {
                    mode = m;
                    state = st;
                    s = se;
                    mode_start = se;
                }
            }
        }
    }

    fn evaluations(&self) -> u64 {
        self.evaluations
    }
}

/// The augmented state (unbalanced) at local time `s`, coupled form.
#[cfg(test)]
fn augment<M: LinearModel<N, K>, const N: usize, const K: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
    s: f64,
    state: &PhysState,
) -> SVector<f64, K> {
    let y = model.coords(mode, piece, s, state);
    let w = drive_terms(piece, s);
    SVector::<f64, K>::from_fn(|i, _| if i < N { y[i] } else { w[i - N] })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::Observer;
    use crate::model::{Compliant, HybridModel};
    use crate::scenario::{ModelKind, Scenario};
    use proptest::prelude::*;

    /// The compliant Table 1 device on an incline with a load (so that the
    /// force on the slider has a constant part); it sticks between slips.
    fn device() -> Scenario {
        let mut s = Scenario::table1();
        s.model = ModelKind::Compliant;
        s.environment.incline = 0.05;
        s.environment.load = 0.001;
        s
    }

    /// A stick's two static limits on `piece`, with the piece's propagator.
    fn stick_lines_on(model: &Compliant, piece: &Piece) -> ([GuardLine<7>; 2], Augmented<7>) {
        let aug = Augmented::new(model.augmented_matrix(Mode::Stick, piece), piece.duration());
        let line = |g: Guard| {
            let c = guard_functional(model, g, Mode::Stick, piece);
            GuardLine::new(g, aug.balance_functional(&c), &aug)
        };
        let [forward, backward] = Guard::of_mode(Mode::Stick) else {
            panic!("a stick has two guards");
        };
        ([line(*forward), line(*backward)], aug)
    }

    fn stick_lines() -> (GuardLine<7>, GuardLine<7>, Augmented<7>) {
        let s = device();
        let ([forward, backward], aug) = stick_lines_on(
            &Compliant::of(&s),
            &Drive::new(&s.drive, &s.piezo).first_piece(),
        );
        (forward, backward, aug)
    }

    /// Stick states of a run, as the engine meets them.
    #[derive(Default)]
    struct Sticks(Vec<(f64, Piece, PhysState)>);

    impl Observer for Sticks {
        fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
            if mode == Mode::Stick && t < piece.t1 {
                self.0.push((t, *piece, *x));
            }
        }
    }

    #[test]
    fn a_double_sub_step_is_cleared_only_where_the_guards_stay_clear() {
        // At every stick state of three cycles (the ringing after each edge
        // and its decay), wherever the test clears a double sub-step, both
        // guards are positive at 400 points of [0, 2h], sampled on the
        // state propagated in closed form, each half from its own start.
        let s = device();
        let model = Compliant::of(&s);
        let mut s3 = s.clone();
        s3.drive.cycles = 3;
        let mut sticks = Sticks::default();
        crate::run_observed(&s3, &mut sticks).unwrap();
        let (mut tried, mut cleared) = (0, 0);
        for (t, piece, x) in sticks.0.iter().step_by(3) {
            let (lines, aug) = stick_lines_on(&model, piece);
            let z = aug.balance(&augment::<_, 4, 7>(
                &model,
                Mode::Stick,
                piece,
                *t - piece.t0,
                x,
            ));
            let mut evaluations = 0;
            tried += 1;
            let mut polys = [[0.0; TAYLOR_TERMS]; MAX_GUARDS];
            if !sub_step(&lines, true, &z, aug.h, true, &mut polys, &mut evaluations) {
                continue;
            }
            cleared += 1;
            let mid = aug.step * z;
            for i in 0..=400 {
                let s = 2.0 * aug.h * f64::from(i) / 400.0;
                let zs = if s <= aug.h {
                    aug.advance(&z, s)
                } else {
                    aug.advance(&mid, s - aug.h)
                };
                for line in &lines {
                    let g = line.value(&zs);
                    assert!(g > 0.0, "{:?} from t = {t:e}, at +{s:e}: {g:e}", line.guard);
                }
            }
        }
        // Not vacuous: most of a stick is far from its limits.
        assert!(cleared * 2 > tried, "{cleared} of {tried} cleared");
    }

    #[test]
    fn a_split_transient_propagates_as_the_coupled_system_does() {
        // The compliant device with tau = 1 ns: the transient split off
        // (y = y~ + v w3) gives the state the coupled augmented system gives
        // by sub-steps of at most 1/|M| (some tau), at 50 tau (the
        // transient's end) and at 2 us (the stack's ringing), to rounding.
        let mut s = device();
        s.piezo.resistance = 1.0;
        s.piezo.capacitance = 1e-9;
        let model = Compliant::of(&s);
        let piece = Drive::new(&s.drive, &s.piezo).first_piece();
        let mode = Mode::SlipForward;
        let split = ModePiece::new(&model, mode, &piece).unwrap();
        assert!(split.pulse.is_some(), "tau |A| is small: split");
        let coupled = Augmented::new(model.augmented_matrix(mode, &piece), piece.duration());
        assert!(coupled.h < 2.0 * piece.tau && split.aug.h > 100.0 * piece.tau);
        let start = PhysState {
            x1: 1e-7,
            v1: -0.3,
            x2: 2e-7,
            v2: 0.2,
        };
        let zs = split.augment(&model, mode, &piece, 0.0, &start);
        let mut zc = coupled.balance(&augment::<_, 4, 7>(&model, mode, &piece, piece.t0, &start));
        let mut s0 = 0.0;
        for target in [50.0 * piece.tau, 2e-6] {
            while s0 + coupled.h < target {
                zc = coupled.step * zc;
                s0 += coupled.h;
            }
            zc = coupled.advance(&zc, target - s0);
            s0 = target;
            let y = coupled.unbalance(&zc);
            let by_coupled =
                model.physical(mode, &piece, target, &y.fixed_rows::<4>(0).into_owned());
            let by_split = split.physical(
                &model,
                mode,
                &piece,
                target,
                &split.aug.advance_far(&zs, target),
                0.0,
            );
            for (a, b, scale) in [
                (by_split.x1, by_coupled.x1, 1e-6),
                (by_split.x2, by_coupled.x2, 1e-6),
                (by_split.v1, by_coupled.v1, 1.0),
                (by_split.v2, by_coupled.v2, 1.0),
            ] {
                // The coupled walk's rounding: some 2e3 sub-steps of a few ulps.
                assert!(
                    (a - b).abs() <= 1e-12 * scale,
                    "at {target:e}: {a:e} vs {b:e}"
                );
            }
        }
    }

    #[test]
    fn a_sticks_static_limits_mirror_each_other_and_no_guard_mirrors_itself() {
        let (forward, backward, _) = stick_lines();
        assert!(backward.mirrors(&forward));
        // A guard is its own mirror only if its rows past the first are zero.
        assert!(!forward.mirrors(&forward));
    }

    proptest! {
        /// The mirrored polynomial is the one the second guard's own rows give,
        /// to the last bit.
        #[test]
        fn the_mirrored_polynomial_is_the_guards_own(
            z in prop::array::uniform7(-1e3..1e3f64),
            fraction in 0.01..1.0f64,
        ) {
            let (forward, backward, aug) = stick_lines();
            let h = aug.h;
            let z = SVector::<f64, 7>::from(z);
            for len in [h, fraction * h] {
                let p = forward.polynomial(&z, len);
                let own = backward.polynomial(&z, len);
                let mirrored = backward.mirrored(&p, &z);
                prop_assert_eq!(own.map(f64::to_bits), mirrored.map(f64::to_bits));
            }
            // A double sub-step that is not clear hands on its polynomials
            // halved: the single sub-step's own, to the last bit.
            let lines = [forward, backward];
            let mut evaluations = 0;
            let mut halved = [[0.0; TAYLOR_TERMS]; MAX_GUARDS];
            if !sub_step(&lines, true, &z, h, true, &mut halved, &mut evaluations) {
                for (line, p) in lines.iter().zip(halved) {
                    let own = line.polynomial(&z, h);
                    prop_assert_eq!(own.map(f64::to_bits), p.map(f64::to_bits));
                }
            }
        }
    }
}
