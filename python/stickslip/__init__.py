"""stickslip: exact hybrid simulation of piezoelectric inertial stick-slip
drives, from Python.

The Rust library behind the ``stickslip`` command line, one call away::

    import stickslip
    report = stickslip.run(stickslip.Scenario.table1())
    report.steady_velocity            # m/s, the same bits as `stickslip run`
    report.cycles["step"]             # a NumPy array per column

- :class:`Scenario` -- the scenario file (a dict, a JSON path, ``table1()``,
  ``prototype()``), changed by ``.set("drive.cycles", 2000)``.
- :func:`run` -> :class:`Report` -- scalars as attributes, cycles, events
  and the trajectory as :class:`Columns` of NumPy arrays (``.to_pandas()``).
- :func:`sweep`, :func:`thrust`, :func:`response` -- the CLI's studies, the
  same rows as its CSV (:class:`Table`).
- :func:`compare`, :func:`check` -- the CLI's verification.
- :class:`ScenarioError` (a ``ValueError`` naming the field),
  :class:`SimulationError` (``.time``, ``.mode``, ``.state``),
  :class:`TrajectoryTooLong` (a SimulationError: ``run(...,
  trajectory=True)`` holds at most ``max_rows`` rows, default 2,000,000,
  some 160 MB), :class:`StudyError`.

Every simulation runs with the GIL released: threads (``threading``,
``concurrent.futures.ThreadPoolExecutor``) run in parallel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union
import os

from . import _stickslip
from ._columns import Columns
from ._stickslip import (
    Report,
    Scenario,
    ScenarioError,
    SimulationError,
    StudyError,
    Table,
    TrajectoryTooLong,
    read_report,
    run,
    sweep,
)

__version__ = _stickslip.__version__

__all__ = [
    "Scenario",
    "Report",
    "Columns",
    "Table",
    "ScenarioError",
    "SimulationError",
    "TrajectoryTooLong",
    "StudyError",
    "run",
    "read_report",
    "sweep",
    "thrust",
    "response",
    "compare",
    "check",
    "Stall",
    "Thrust",
    "Threshold",
    "Response",
    "Comparison",
    "Check",
]

Directions = Union[None, str, Sequence[str]]
Values = Union[str, Sequence[Any]]


@dataclass(frozen=True)
class Stall:
    """The stall force of one drive direction (``stickslip thrust``'s
    stdout line): the opposing load at which the stage stops, bracketed."""

    direction: str
    """``"forward"`` or ``"backward"``."""
    force: float
    """The stall force (opposing load magnitude), N: the bracket's midpoint."""
    bracket: Tuple[float, float]
    """``(lo, hi)``, N: it moves at ``lo``, not at ``hi``."""
    tol: float
    """The relative tolerance asked for."""
    load: float
    """``environment.load`` at the stall (signed), N."""
    velocity_at_lo: float
    """Steady velocity at ``lo``, m/s."""
    velocity_at_hi: float
    """Steady velocity at ``hi``, m/s."""
    cycles_at_lo: int
    """Cycles run at ``lo``."""
    cycles_at_hi: int
    """Cycles run at ``hi``."""
    settled: bool
    """Whether both bracket points settled."""
    monotone: bool
    """Whether velocity falls monotonically with the load along the curve."""
    earlier_sign_change: bool
    """Whether the curve changes sign below the bracket."""
    runs: int
    """Runs the search took."""


@dataclass(frozen=True)
class Thrust:
    """:func:`thrust`'s result: the load-velocity curve and the stalls."""

    rows: Table
    """The curve: the rows ``thrust --out`` writes."""
    stalls: List[Stall]
    """One per direction, in the order asked."""


@dataclass(frozen=True)
class Threshold:
    """The threshold amplitude of one direction (``response --threshold``)."""

    direction: str
    """``"forward"`` or ``"backward"``."""
    amplitude: float
    """The bracket's midpoint, V."""
    bracket: Tuple[float, float]
    """``(lo, hi)``, V: no slip at ``lo``, a slip at ``hi``."""
    tol: float
    """The relative tolerance asked for."""
    closed_form: Optional[float]
    """The rigid model's closed form, where it applies."""
    runs: int
    """Runs the search took."""


@dataclass(frozen=True)
class Response:
    """:func:`response`'s result."""

    rows: Optional[Table]
    """The curve (the rows ``response --out`` writes); None without
    frequency or amplitude."""
    thresholds: List[Threshold] = field(default_factory=list)
    """With ``threshold=True``, one per direction."""


@dataclass(frozen=True)
class Comparison:
    """:func:`compare`'s result: ``stickslip compare --json``."""

    within: bool
    """Whether the candidate is the reference's result to the tolerances."""
    data: Dict[str, Any]
    """Everything ``compare --json`` prints: matched, missed, extra,
    max_event_dt, reference_cycles, candidate_cycles, cycle_step,
    steady_step, tolerances, within."""

    def __getattr__(self, name: str) -> Any:
        try:
            return self.data[name]
        except KeyError:
            raise AttributeError(name) from None

    def __bool__(self) -> bool:
        return self.within

    def __repr__(self) -> str:
        d = self.data
        return (
            f"Comparison(within={self.within}, matched={len(d['matched'])}, "
            f"missed={len(d['missed'])}, extra={len(d['extra'])}, "
            f"max_event_dt={d['max_event_dt']:e} s, "
            f"steady_step rel={d['steady_step']['rel']:e})"
        )


@dataclass(frozen=True)
class Check:
    """:func:`check`'s result: ``stickslip check --json``, one line per
    invariant (dicts: invariant, status ``ok``/``fail``/``skipped``,
    residual, bound, unit, items, at, note)."""

    holds: bool
    """Whether no invariant failed (skipped ones do not fail)."""
    lines: List[Dict[str, Any]]
    """One dict per invariant."""

    @property
    def failed(self) -> List[str]:
        """The invariants that failed."""
        return [l["invariant"] for l in self.lines if l["status"] == "fail"]

    def line(self, invariant: str) -> Optional[Dict[str, Any]]:
        """The line of ``invariant`` (e.g. ``"momentum"``), if any."""
        for l in self.lines:
            if l["invariant"] == invariant:
                return l
        return None

    def __bool__(self) -> bool:
        return self.holds

    def __repr__(self) -> str:
        marks = ", ".join(f"{l['invariant']}={l['status']}" for l in self.lines)
        return f"Check(holds={self.holds}; {marks})"


def thrust(
    scenario: Scenario,
    *,
    tol: float = 1e-6,
    points: int = 21,
    to: Optional[float] = None,
    directions: Directions = None,
    settle: bool = True,
    max_cycles: int = 100_000,
) -> Thrust:
    """``stickslip thrust``: the load-velocity curve (``points`` loads from 0
    to ``to``, default the stall bracket's upper end) and the stall force of
    each direction to relative ``tol``. Points settle (cycles doubled until
    the last two steps agree, up to ``max_cycles``) unless ``settle=False``.
    ``directions``: None (the scenario's), ``"forward"``, ``"backward"``,
    ``"forward,backward"`` or a list. Runs outside the GIL, in parallel."""
    table, stalls = _stickslip.thrust(
        scenario,
        tol=tol,
        points=points,
        to=to,
        directions=directions,
        settle=settle,
        max_cycles=max_cycles,
    )
    return Thrust(rows=table, stalls=[Stall(**s) for s in stalls])


def response(
    scenario: Scenario,
    *,
    frequency: Optional[Values] = None,
    amplitude: Optional[Values] = None,
    directions: Directions = None,
    settle: bool = False,
    max_cycles: int = 100_000,
    threshold: bool = False,
    tol: float = 1e-6,
) -> Response:
    """``stickslip response``: steady velocity over ``frequency`` (Hz) by
    ``amplitude`` (V) -- lists of numbers or the CLI's VALUES text
    (``"100:10000:9:log"``) -- and with ``threshold=True`` the threshold
    amplitude below which the slider never slips, to relative ``tol``.
    Points run the scenario's cycles unless ``settle=True``."""
    table, found = _stickslip.response(
        scenario,
        frequency=frequency,
        amplitude=amplitude,
        directions=directions,
        settle=settle,
        max_cycles=max_cycles,
        threshold=threshold,
        tol=tol,
    )
    return Response(rows=table, thresholds=[Threshold(**t) for t in found])


def compare(
    reference: Union[Report, str, os.PathLike],
    candidate: Union[Report, str, os.PathLike],
    *,
    event_tol: float = 1e-9,
    step_rtol: float = 1e-9,
    step_atol: float = 0.0,
) -> Comparison:
    """``stickslip compare``: is ``candidate`` the ``reference``'s result to
    the tolerances? Each a Report or the path of a report's JSON file (both
    complete: every event and cycle). Events of one kind match within
    ``event_tol`` s; steps agree within ``step_rtol`` relative or
    ``step_atol`` m. Raises ValueError on a bad tolerance."""
    data = _stickslip.compare(
        reference,
        candidate,
        event_tol=event_tol,
        step_rtol=step_rtol,
        step_atol=step_atol,
    )
    return Comparison(within=data["within"], data=data)


def check(
    scenario: Scenario,
    report: Union[Report, str, os.PathLike, None] = None,
    trajectory: Union[str, os.PathLike, None] = None,
) -> Check:
    """``stickslip check``: the invariants the physics implies. Without
    ``report``, on a run of ``scenario`` (with the engines' agreement and the
    mirrored drive); with it, on that report and its trajectory (a Report
    from ``run(..., trajectory=True)``, or the files of ``run --out`` and
    ``--trajectory``). Raises SimulationError when the run fails, and
    TrajectoryTooLong (a SimulationError) when the trajectory it holds would
    pass 2,000,000 rows (some 160 MB): check fewer cycles."""
    data = _stickslip.check(scenario, report, trajectory)
    return Check(holds=data["holds"], lines=data["lines"])
