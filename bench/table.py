"""Plain-text tables for the runner's output."""

from __future__ import annotations

import math
from collections.abc import Sequence

from balancer_bringup_scripts.text_table import text_table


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
    """Lines of a table of values (cells by :func:`fmt`), in the project's one table layout."""
    return text_table([str(h) for h in headers], [[fmt(cell) for cell in row] for row in rows])
