"""Plain-text tables, the one layout every report of the project prints (metrics, benchmarks)."""

from __future__ import annotations

from collections.abc import Sequence


def text_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """The lines of a table of text cells: a header, a rule, the rows; the first column
    left-aligned (the row's label), the others right-aligned (numbers), columns joined by ' | '."""
    lines = [list(headers), *(list(row) for row in rows)]
    widths = [max(len(line[i]) for line in lines) for i in range(len(headers))]
    text = [' | '.join(cell.ljust(width) if i == 0 else cell.rjust(width)
                       for i, (cell, width) in enumerate(zip(line, widths, strict=True))).rstrip()
            for line in lines]
    text.insert(1, '-+-'.join('-' * width for width in widths))
    return text
