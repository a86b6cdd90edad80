//! The paper's Fig. 4: the free elongation xp, the positions x1 and x2 and
//! the velocities v1 and v2 against time, one panel each over a window of
//! cycles, slip intervals shaded and events marked.

use anyhow::anyhow;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use stickslip::internals::drive::Piece;
use stickslip::report::TrajectoryRow;
use stickslip::vocabulary::{Event, EventKind, Mode, PhysState};
use stickslip::{CycleBoundary, Observer, Scenario};

use super::fmt::{num, tick};
use crate::cli::Failure;

/// At most this many cycles in a window: a figure 1000 px wide shows no
/// more (a 10^6-cycle run is plotted by a window of it).
pub(crate) const MAX_WINDOW_CYCLES: u64 = 1000;

/// At most this many trajectory points are held (about 36 MB); a window
/// with more is refused.
pub(crate) const MAX_POINTS: usize = 500_000;

/// A curve with more points than this is thinned for drawing to the first,
/// lowest, highest and last point of each pixel column: the drawn line is
/// the same, the file a fraction.
const THIN_ABOVE: usize = 8000;

/// Each step is sampled at least every this fraction of the window (and at
/// its quarters, where the run's `--trajectory` samples it), so that a
/// long exact step still draws as a smooth curve.
const SAMPLES_PER_WINDOW: f64 = 2000.0;

/// Most samples inside one step.
const MAX_STEP_SAMPLES: usize = 4 * 64;

/// Events are marked up to this many in the window; past it their markers
/// would hide the curves (and swell the file), and the legend says so.
const MAX_MARKERS: usize = 2000;

const FONT: &str = "sans-serif";

/// The shading of a slip interval.
const SLIP: RGBColor = RGBColor(255, 200, 120);
const CURVE: RGBColor = RGBColor(20, 60, 140);

/// The cycles `from <= i < to` that the figure shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Cycles {
    pub from: u64,
    pub to: u64,
}

impl Cycles {
    /// `A:B`, or the first three cycles (the paper's Fig. 4) of `cycles`.
    pub(crate) fn parse(text: Option<&str>, cycles: u64) -> anyhow::Result<Self> {
        let Some(text) = text else {
            return Ok(Self {
                from: 0,
                to: cycles.clamp(1, 3),
            });
        };
        let bad = || anyhow!("--cycles {text}: give A:B, cycles A <= i < B (e.g. 0:3)");
        let (a, b) = text.split_once(':').ok_or_else(bad)?;
        let from: u64 = a.trim().parse().map_err(|_| bad())?;
        let to: u64 = b.trim().parse().map_err(|_| bad())?;
        if from >= to {
            return Err(anyhow!(
                "--cycles {text}: the window is empty (A must be below B)"
            ));
        }
        if to - from > MAX_WINDOW_CYCLES {
            return Err(anyhow!(
                "--cycles {text}: {} cycles, more than the {MAX_WINDOW_CYCLES} a figure can show; pick a shorter window",
                to - from
            ));
        }
        Ok(Self { from, to })
    }
}

/// The window's trajectory and events, collected as the run goes; nothing
/// outside the window is held.
struct Collector {
    window: Cycles,
    /// The time between samples inside a step, s.
    spacing: f64,
    cycle: Option<u64>,
    keeping: bool,
    rows: Vec<TrajectoryRow>,
    events: Vec<Event>,
    overflow: bool,
}

impl Collector {
    fn push(&mut self, row: TrajectoryRow) {
        if self.rows.len() >= MAX_POINTS {
            self.overflow = true;
        } else {
            self.rows.push(row);
        }
    }
}

impl Observer for Collector {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        if self.is_recording() {
            self.push(TrajectoryRow::at(t, piece, mode, x));
        }
    }

    fn is_recording(&self) -> bool {
        self.keeping && !self.overflow
    }

    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        // 4k parts: the quarters among them are the run's own interior points.
        let k = ((t1 - t0) / self.spacing / 4.0)
            .ceil()
            .clamp(1.0, (MAX_STEP_SAMPLES / 4) as f64);
        let parts = 4 * k as usize;
        for i in 1..parts {
            let t = t0 + (t1 - t0) * (i as f64 / parts as f64);
            self.record(t, piece, mode, &dense(t));
        }
    }

    fn event(&mut self, event: &Event) {
        if self.is_recording() {
            self.events.push(*event);
        }
    }

    fn cycle_boundary(&mut self, _: &CycleBoundary) {
        let i = self.cycle.map_or(0, |c| c + 1);
        self.cycle = Some(i);
        self.keeping = i >= self.window.from && i < self.window.to;
    }
}

/// What the figure shows of a run.
pub(crate) struct Run {
    pub rows: Vec<TrajectoryRow>,
    pub events: Vec<Event>,
}

/// Runs `scenario` to the window's end, holding the window only.
/// A run that fails is a failure (exit 1); a window too dense to hold is
/// refused as bad input (exit 2).
pub(crate) fn simulate(scenario: &Scenario, window: Cycles) -> Result<Run, Failure> {
    let mut s = scenario.clone();
    s.drive.cycles = window.to;
    let period = 1.0 / s.drive.frequency;
    let mut c = Collector {
        window,
        spacing: period * (window.to - window.from) as f64 / SAMPLES_PER_WINDOW,
        cycle: None,
        keeping: false,
        rows: Vec::new(),
        events: Vec::new(),
        overflow: false,
    };
    stickslip::run_streamed(&s, &mut c).map_err(|e| Failure::Failed(e.into()))?;
    if c.overflow {
        return Err(Failure::BadInput(anyhow!(
            "cycles {}:{} hold more than {MAX_POINTS} trajectory points; pick a shorter --cycles window",
            window.from,
            window.to
        )));
    }
    Ok(Run {
        rows: c.rows,
        events: c.events,
    })
}

/// The slip intervals `[t_start, t_end]` of `rows`: the maximal runs of
/// rows not in stick.
pub(crate) fn slip_intervals(rows: &[TrajectoryRow]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<f64> = None;
    let mut last = 0.0;
    for r in rows {
        match (r.mode, open) {
            (Mode::Stick, Some(t0)) => {
                out.push((t0, last));
                open = None;
            }
            (Mode::SlipForward | Mode::SlipBackward, None) => open = Some(r.t),
            _ => {}
        }
        last = r.t;
    }
    if let Some(t0) = open {
        out.push((t0, last));
    }
    out
}

/// One panel: a quantity of a row, in its figure unit.
struct Panel {
    label: &'static str,
    value: fn(&TrajectoryRow) -> f64,
    /// The quantity after an event, where the event carries it.
    at_event: Option<fn(&Event) -> f64>,
}

const PANELS: [Panel; 5] = [
    Panel {
        label: "xp, PZT (µm)",
        value: |r| r.xp * 1e6,
        at_event: None,
    },
    Panel {
        label: "x1, inertial mass (µm)",
        value: |r| r.state.x1 * 1e6,
        at_event: Some(|e| e.x1 * 1e6),
    },
    Panel {
        label: "x2, slider (µm)",
        value: |r| r.state.x2 * 1e6,
        at_event: Some(|e| e.x2 * 1e6),
    },
    Panel {
        label: "v1, inertial mass (mm/s)",
        value: |r| r.state.v1 * 1e3,
        at_event: Some(|e| e.v1 * 1e3),
    },
    Panel {
        label: "v2, slider (mm/s)",
        value: |r| r.state.v2 * 1e3,
        at_event: Some(|e| e.v2 * 1e3),
    },
];

/// The marker colour and legend name of an event kind.
fn event_style(kind: EventKind) -> (RGBColor, &'static str) {
    match kind {
        EventKind::Impulse => (RGBColor(200, 0, 0), "impulse"),
        EventKind::StickToSlip => (RGBColor(0, 140, 0), "stick → slip"),
        EventKind::SlipToStick => (RGBColor(0, 90, 220), "slip → stick"),
        EventKind::Reversal => (RGBColor(150, 0, 160), "reversal"),
    }
}

const WIDTH: u32 = 1000;
const PANEL_H: u32 = 190;
const HEAD_H: u32 = 78;

/// Draws the figure as SVG text.
pub(crate) fn draw(run: &Run, title: &str) -> anyhow::Result<String> {
    if run.rows.len() < 2 {
        return Err(anyhow!("the window holds no trajectory to draw"));
    }
    let t0 = run.rows[0].t * 1e3;
    let t1 = run.rows[run.rows.len() - 1].t * 1e3;
    let slips = slip_intervals(&run.rows);
    let mut svg = String::new();
    {
        let height = HEAD_H + PANEL_H * PANELS.len() as u32 + 40;
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let (head, body) = root.split_vertically(HEAD_H);
        draw_head(&head, title, run)?;
        let mut rest = body;
        for (i, panel) in PANELS.iter().enumerate() {
            let last = i + 1 == PANELS.len();
            let h = if last { rest.dim_in_pixel().1 } else { PANEL_H };
            let (area, below) = rest.split_vertically(h);
            draw_panel(&area, panel, run, &slips, (t0, t1), last)?;
            rest = below;
        }
        root.present()?;
    }
    Ok(svg)
}

/// The title and the legend of shading and markers.
fn draw_head<DB: DrawingBackend>(
    head: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    run: &Run,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("cannot draw the figure: {e}");
    head.draw(&Text::new(
        title.to_string(),
        (WIDTH as i32 / 2, 12),
        (FONT, 26)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Top)),
    ))
    .map_err(err)?;
    let mut x = 96;
    let y = 56;
    let text = |s: &str, x: i32| {
        Text::new(
            s.to_string(),
            (x, y),
            (FONT, 17)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        )
    };
    head.draw(&Rectangle::new(
        [(x, y - 7), (x + 22, y + 7)],
        SLIP.mix(0.45).filled(),
    ))
    .map_err(err)?;
    head.draw(&text("slip (unshaded: stick)", x + 28))
        .map_err(err)?;
    x += 250;
    if run.events.len() > MAX_MARKERS {
        let note = format!("{} events in the window: not marked", run.events.len());
        head.draw(&text(&note, x)).map_err(err)?;
        return Ok(());
    }
    for kind in [
        EventKind::Impulse,
        EventKind::StickToSlip,
        EventKind::SlipToStick,
        EventKind::Reversal,
    ] {
        if !run.events.iter().any(|e| e.kind == kind) {
            continue;
        }
        let (color, name) = event_style(kind);
        head.draw(&Circle::new((x + 6, y), 5, color.filled()))
            .map_err(err)?;
        head.draw(&text(name, x + 16)).map_err(err)?;
        x += 160;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
    run: &Run,
    slips: &[(f64, f64)],
    (t0, t1): (f64, f64),
    last: bool,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("cannot draw the figure: {e}");
    let values: Vec<(f64, f64)> = run
        .rows
        .iter()
        .map(|r| (r.t * 1e3, (panel.value)(r)))
        .collect();
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.1), h.max(p.1))
        });
    let pad = if hi > lo {
        0.08 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.1
    };
    let (ylo, yhi) = (lo - pad, hi + pad);
    let mut chart = ChartBuilder::on(area)
        .margin_left(12)
        .margin_right(24)
        .margin_top(6)
        .x_label_area_size(if last { 48 } else { 0 })
        .y_label_area_size(92)
        .build_cartesian_2d(t0..t1, ylo..yhi)
        .map_err(err)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(panel.label)
        .y_labels(5)
        .x_labels(12)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .axis_desc_style((FONT, 18))
        .label_style((FONT, 16))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(220, 220, 220));
    if last {
        mesh.x_desc("time (ms)");
    }
    mesh.draw().map_err(err)?;
    chart
        .draw_series(slips.iter().map(|&(a, b)| {
            Rectangle::new([(a * 1e3, ylo), (b * 1e3, yhi)], SLIP.mix(0.45).filled())
        }))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            thin(&values, WIDTH as usize),
            CURVE.stroke_width(2),
        ))
        .map_err(err)?;
    // Markers shrink where many events crowd the window (the compliant
    // stack's ringing reverses the slider dozens of times per cycle).
    let radius = if run.events.len() > 40 { 2 } else { 4 };
    if let Some(at) = panel.at_event.filter(|_| run.events.len() <= MAX_MARKERS) {
        chart
            .draw_series(run.events.iter().map(|e| {
                let (color, _) = event_style(e.kind);
                Circle::new((e.t * 1e3, at(e)), radius, color.filled())
            }))
            .map_err(err)?;
    }
    Ok(())
}

/// `points` (in time order) as drawn in `columns` pixel columns: all of
/// them when few, else each column's first, lowest, highest and last.
fn thin(points: &[(f64, f64)], columns: usize) -> Vec<(f64, f64)> {
    if points.len() <= THIN_ABOVE {
        return points.to_vec();
    }
    let (t0, t1) = (points[0].0, points[points.len() - 1].0);
    let width = (t1 - t0) / columns as f64;
    let mut out = Vec::with_capacity(4 * columns);
    let mut start = 0;
    while start < points.len() {
        let col = ((points[start].0 - t0) / width).floor();
        let end = points[start..]
            .iter()
            .position(|p| ((p.0 - t0) / width).floor() > col)
            .map_or(points.len(), |n| start + n);
        let bucket = &points[start..end];
        let lowest = bucket
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.1.total_cmp(&b.1.1));
        let highest = bucket
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.1.total_cmp(&b.1.1));
        let mut keep = vec![0, bucket.len() - 1];
        keep.extend(lowest.map(|(i, _)| i));
        keep.extend(highest.map(|(i, _)| i));
        keep.sort_unstable();
        keep.dedup();
        out.extend(keep.into_iter().map(|i| bucket[i]));
        start = end;
    }
    out
}

/// The figure's title: model, engine, drive, window.
pub(crate) fn title(s: &Scenario, window: Cycles) -> String {
    let model = format!("{:?}", s.model).to_lowercase();
    let engine = format!("{:?}", s.solver.engine).to_lowercase();
    format!(
        "{model} model ({engine} engine), f = {} Hz, U = {} V: cycles {} to {}",
        num(s.drive.frequency),
        num(s.drive.amplitude),
        window.from,
        window.to
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_is_read_and_checked() {
        assert_eq!(Cycles::parse(None, 10).unwrap(), Cycles { from: 0, to: 3 });
        assert_eq!(Cycles::parse(None, 2).unwrap(), Cycles { from: 0, to: 2 });
        assert_eq!(
            Cycles::parse(Some("5:7"), 10).unwrap(),
            Cycles { from: 5, to: 7 }
        );
        assert!(Cycles::parse(Some("3:3"), 10).is_err());
        assert!(Cycles::parse(Some("0:100000"), 10).is_err());
        assert!(Cycles::parse(Some("x"), 10).is_err());
    }

    #[test]
    fn thinning_keeps_each_columns_extremes() {
        let pts: Vec<(f64, f64)> = (0..20000)
            .map(|i| (i as f64, ((i * 7919) % 1000) as f64))
            .collect();
        let thin = thin(&pts, 100);
        assert!(thin.len() <= 400, "{}", thin.len());
        assert_eq!(thin.first(), pts.first());
        assert_eq!(thin.last(), pts.last());
        let max = thin.iter().map(|p| p.1).fold(0.0, f64::max);
        assert_eq!(max, 999.0);
    }
}
