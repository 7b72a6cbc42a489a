"""Where bench results go: CSV rows, a PNG figure and a printed table, all written atomically."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

from softsim.atomic_file import write_atomically  # noqa: E402


def write_csv(path: Path, rows: Sequence[dict]) -> Path:
    """Rows (dicts with the same keys) as CSV, floats with full precision; makes the folder."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: _cell(v) for k, v in row.items()} for row in rows)
    return write_atomically(path, buffer.getvalue().encode())


def save_figure(figure: Figure, path: Path) -> Path:
    """A matplotlib figure as PNG; makes the folder."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    return write_atomically(path, buffer.getvalue())


def format_table(rows: Sequence[dict], columns: Sequence[str]) -> str:
    """A plain-text table of the given columns, numbers with 4 significant digits."""
    cells = [[_short(row[c]) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths)) for r in cells]
    return "\n".join(lines)


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(float(value))  # numpy's float64 repr reads "np.float64(...)"
    return str(value)


def _short(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    return str(value)
