//! The search: time within the cycle, the width to which events are
//! located, and the bracketing helpers of the adaptive engine's guard scan
//! (the dip test and the golden-section searches).

use crate::drive::{Drive, Piece};
use crate::integrators::Integrator;
use crate::model::{Guard, HybridModel};
use crate::vocabulary::EventTime;

use super::dense_guards::DenseGuards;
use super::{Engine, Observer, Stepper};

/// Whether a dip in three guard samples (the middle one lowest) may reach
/// the trigger between them: the parabola through them bottoms out below
/// half the middle value, or the middle value is within one neighbour's
/// rise of zero. Flat guards whose samples differ by rounding alone, and
/// dips far above the trigger, are not searched.
pub(super) fn dip_may_trigger(
    (ta, ga): (f64, f64),
    (tb, gb): (f64, f64),
    (tc, gc): (f64, f64),
) -> bool {
    let (h1, h2) = (tb - ta, tc - tb);
    let (d1, d2) = ((gb - ga) / h1, (gc - gb) / h2);
    let curvature = 2.0 * (d2 - d1) / (h1 + h2);
    let slope = (d1 * h2 + d2 * h1) / (h1 + h2);
    let bottom = if curvature > 0.0 {
        gb - slope * slope / (2.0 * curvature)
    } else {
        gb
    };
    // Or the lowest sample is within one neighbour's rise of the trigger:
    // a sharp dip can outrun the parabola.
    bottom <= 0.5 * gb || gb <= (ga - gb).max(gc - gb)
}

/// A golden-section search for the lowest value of a function on an
/// interval: the bracket `[lo, hi]` and its two inner points with their
/// values. The dip search and the peak search both narrow it.
struct GoldenSection {
    lo: f64,
    hi: f64,
    x1: f64,
    f1: f64,
    x2: f64,
    f2: f64,
}

impl GoldenSection {
    const INV_PHI: f64 = 0.618_033_988_749_894_8;

    /// The search on `[a, b]`, with `f` evaluated at its two inner points.
    fn new(a: f64, b: f64, f: impl Fn(f64) -> f64) -> Self {
        let x1 = b - Self::INV_PHI * (b - a);
        let x2 = a + Self::INV_PHI * (b - a);
        Self {
            lo: a,
            hi: b,
            x1,
            f1: f(x1),
            x2,
            f2: f(x2),
        }
    }

    /// Drops the side of the higher inner point, one new evaluation of `f`
    /// (NaN drops the left side).
    fn narrow(&mut self, f: impl Fn(f64) -> f64) {
        if self.f1 < self.f2 {
            (self.hi, self.x2, self.f2) = (self.x2, self.x1, self.f1);
            self.x1 = self.hi - Self::INV_PHI * (self.hi - self.lo);
            self.f1 = f(self.x1);
        } else {
            (self.lo, self.x1, self.f1) = (self.x1, self.x2, self.f2);
            self.x2 = self.lo + Self::INV_PHI * (self.hi - self.lo);
            self.f2 = f(self.x2);
        }
    }

    /// The lower inner point and its value (the right one on a tie).
    fn lowest(&self) -> (f64, f64) {
        if self.f1 < self.f2 {
            (self.x1, self.f1)
        } else {
            (self.x2, self.f2)
        }
    }
}

/// Per segment of a period, its start and end within the cycle: cycle 0's
/// breakpoints, every breakpoint's time in its cycle.
pub(super) fn cycle_spans(drive: &Drive) -> Vec<(f64, f64)> {
    let mut spans = Vec::new();
    let mut piece = Some(drive.first_piece());
    while let Some(p) = piece.filter(|p| p.period == 0) {
        spans.push((p.t0, p.t1));
        piece = drive.next_piece(&p);
    }
    spans
}

impl<M, S, O, const N: usize> Engine<'_, M, S, O, N>
where
    M: HybridModel<N>,
    S: Stepper<M, N>,
    O: Observer,
{
    /// Time since the start of `piece`'s cycle at local time `s`: exactly
    /// the breakpoint at the piece's end, and bit for bit the absolute time
    /// in cycle 0.
    #[inline]
    pub(crate) fn cycle_time(&self, piece: &Piece, s: f64) -> f64 {
        let (start, end) = self.spans[piece.segment];
        if s == piece.duration() {
            end
        } else {
            start + s
        }
    }

    /// Local time `s` on `piece` as an event time: absolute (for output),
    /// and cycle with time within it (for comparisons and full resolution).
    pub(crate) fn time_at(&self, piece: &Piece, s: f64) -> EventTime {
        EventTime {
            t: piece.absolute_time(s),
            cycle: piece.period,
            t_cycle: self.cycle_time(piece, s),
        }
    }

    /// Width to which a crossing at local time `s` on `piece` is located:
    /// 4 ulp of the time within the cycle (of `1e-6 T` near the cycle's
    /// start), so that events are as precise in cycle 10^4 as in cycle 0,
    /// where this is 4 ulp of the absolute time.
    pub(crate) fn event_tolerance(&self, piece: &Piece, s: f64) -> f64 {
        super::LOCATE_ULPS
            * f64::EPSILON
            * self
                .cycle_time(piece, s)
                .abs()
                .max(1e-6 * self.drive.period())
    }
}

impl<M, I, O, const N: usize> Engine<'_, M, I, O, N>
where
    M: HybridModel<N>,
    I: Integrator<N>,
    O: Observer,
{
    /// Golden-section search for the lowest value of `guard` on `[a, b]`
    /// (local times on the dense output of the last step); the time there
    /// if it is triggered. The search stops at 4 ulp of the time within the
    /// cycle, as fine as an event is located.
    pub(super) fn dip_bottom(
        &mut self,
        piece: &Piece,
        along: &DenseGuards<'_, M, N>,
        guard: Guard,
        a: f64,
        b: f64,
        mode_start: f64,
    ) -> Option<f64> {
        let g = |t: f64| along.value(guard, t);
        let mut search = GoldenSection::new(a, b, g);
        let mut evaluations = 2;
        for _ in 0..60 {
            for (x, gx) in [(search.x1, search.f1), (search.x2, search.f2)] {
                if guard.is_triggered(gx, x == mode_start) {
                    self.stats.guard_evaluations += evaluations;
                    return Some(x);
                }
            }
            search.narrow(g);
            evaluations += 1;
            if search.hi - search.lo
                <= super::LOCATE_ULPS * f64::EPSILON * self.cycle_time(piece, search.hi).abs()
            {
                break;
            }
        }
        self.stats.guard_evaluations += evaluations;
        None
    }

    /// The time of the highest value of `guard` on `[a, b]` (local times on
    /// the dense output of the last step, the guard triggered at `b`), by a
    /// golden-section search to a thousandth of the interval; `a` itself
    /// where no later point is higher or the highest is triggered. Between
    /// samples a guard is taken to rise at most once before it falls (the
    /// sampling's own premise), so it is not triggered before its peak.
    pub(super) fn guard_peak(
        &mut self,
        along: &DenseGuards<'_, M, N>,
        guard: Guard,
        a: f64,
        b: f64,
    ) -> f64 {
        let g = |t: f64| along.value(guard, t);
        // The highest value of g is the lowest of -g.
        let minus_g = |t: f64| -g(t);
        let mut search = GoldenSection::new(a, b, minus_g);
        let mut evaluations = 2;
        // 15 narrowings reach a thousandth; the cap ends a search on an
        // interval a few ulps wide, which cannot narrow that far.
        while search.hi - search.lo > 1e-3 * (b - a) && evaluations < 64 {
            search.narrow(minus_g);
            evaluations += 1;
        }
        let start = g(a);
        self.stats.guard_evaluations += evaluations + 1;
        let (peak, value) = search.lowest();
        let value = -value;
        if peak > a && !guard.is_triggered(value, false) && value > start {
            peak
        } else {
            a
        }
    }
}
