"""Plain-text tables for the runner's output."""

from __future__ import annotations

import math
from collections.abc import Sequence


def fmt(value: object, digits: int = 3) -> str:
    """A cell: numbers to ``digits`` significant figures, None as '-'."""
    if value is None:
        return '-'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, float):
        if math.isnan(value):
            return 'nan'
        if value != 0.0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
            return f'{value:.{digits - 1}e}'
        return f'{value:.{digits}g}' if abs(value) < 10 ** digits else f'{value:.0f}'
    return str(value)


def table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> list[str]:
    """Lines of a table with a header rule; the first column left-aligned, the rest right."""
    cells = [[fmt(cell) for cell in row] for row in rows]
    widths = [max(len(str(h)), *(len(r[i]) for r in cells)) if cells else len(str(h))
              for i, h in enumerate(headers)]

    def line(row: Sequence[str]) -> str:
        parts = [row[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(row[1:], widths[1:],
                                                                          strict=True)]
        return ' | '.join(parts).rstrip()

    return [line([str(h) for h in headers]), '-+-'.join('-' * w for w in widths),
            *(line(row) for row in cells)]
