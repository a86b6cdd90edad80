"""Columns: a dict of equally long NumPy arrays, the form every table of the
package takes (a report's cycles, events and trajectory, a study's rows)."""

from __future__ import annotations

from typing import Any

import numpy as np

# Columns of names (modes, event kinds, directions): pandas gets them as
# categoricals, which group, filter and plot by name.
_CATEGORICAL = ("mode", "kind", "direction")


class Columns(dict):
    """An ordered dict of column name -> 1-D NumPy array, all one length.

    The arrays of a report's or a study's tables are read-only (built once,
    shared by every access): ``np.array(c["x2"])`` is a writable copy.

    Plot a column directly (``plt.plot(c["t"], c["x2"])``), mask rows with a
    boolean array (``c.where(c["mode"] == "stick")``), or get a DataFrame
    with :meth:`to_pandas`.
    """

    def __len__(self) -> int:  # rows, not columns: a table's length
        for v in self.values():
            return len(v)
        return 0

    @property
    def names(self) -> list[str]:
        """The column names, in order."""
        return list(self.keys())

    @property
    def rows(self) -> int:
        """The number of rows."""
        return len(self)

    def where(self, mask: Any) -> "Columns":
        """The rows where the boolean array ``mask`` is true, as Columns."""
        m = np.asarray(mask, dtype=bool)
        return Columns({k: v[m] for k, v in self.items()})

    def to_pandas(self):
        """The columns as a ``pandas.DataFrame``; the name columns (mode,
        kind, direction) as categoricals; a copy, writable. Needs pandas
        (``pip install pandas``)."""
        try:
            import pandas as pd  # type: ignore[import-untyped]
        except ImportError as e:  # pragma: no cover - depends on the install
            raise ImportError(
                "to_pandas() needs pandas, which is not installed: pip install pandas"
            ) from e
        # A copy: the frame is the caller's to change, the columns are
        # read-only and shared by every access to the table.
        frame = pd.DataFrame({k: v for k, v in self.items()}, copy=True)
        for name in _CATEGORICAL:
            if name in frame.columns:
                frame[name] = frame[name].astype("category")
        return frame

    def __repr__(self) -> str:
        cols = ", ".join(f"{k}: {v.dtype}" for k, v in self.items())
        return f"Columns({len(self)} rows; {cols})"
