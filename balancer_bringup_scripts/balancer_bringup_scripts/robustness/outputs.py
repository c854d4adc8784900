"""The benchmark's outputs: the score and boundary tables, every run as CSV (and Parquet with
pyarrow), the JSON of one object per (controller, axis), and the heatmaps (PNG)."""

from __future__ import annotations

import csv
import importlib.util
import itertools
import json
from collections.abc import Iterable, Sequence
from pathlib import Path

from balancer_bringup_scripts.robustness.axes import AXES
from balancer_bringup_scripts.robustness.benchmark import StudyResult, overall_scores
from balancer_bringup_scripts.robustness.runs import Row
from balancer_bringup_scripts.text_table import text_table


def _number(value: float | None, digits: int = 3) -> str:
    return '—' if value is None else f'{round(value, digits) + 0.0:g}'


def score_table(results: Sequence[StudyResult]) -> str:
    """Per controller (columns): the success fraction of each study, and the overall score."""
    controllers = list(dict.fromkeys(r.controller for r in results))
    studies = list(dict.fromkeys(r.study.name for r in results))
    cell = {(r.controller, r.study.name): r for r in results}
    lines = []
    for study in studies:
        scored = next(r.study.scored for r in results if r.study.name == study)
        label = study if scored else f'{study} (not scored)'
        lines.append([label, *(_number(cell[c, study].success_fraction)
                               if (c, study) in cell else 'n/a' for c in controllers)])
    overall = overall_scores(results)
    lines.append(['overall score', *(_number(overall[c]) for c in controllers)])
    return '\n'.join(text_table(['success fraction', *controllers], lines))


def boundary_table(results: Sequence[StudyResult]) -> str:
    """Per controller and scenario: the tolerated range of each swept axis (low .. high, in its
    unit; * where it is the edge of the range swept, — where the nominal run itself fails)."""
    controllers = list(dict.fromkeys(r.controller for r in results))
    cell = {(r.controller, r.study.name): r for r in results if not r.study.grid}
    studies = list(dict.fromkeys(name for _, name in cell))
    scenarios = list(dict.fromkeys(s.scenario for r in cell.values() for s in r.scenarios))
    lines = []
    for study, scenario in itertools.product(studies, scenarios):
        axis = AXES[study]
        texts = []
        for controller in controllers:
            found = [s for s in cell[controller, study].scenarios if s.scenario == scenario
                     ] if (controller, study) in cell else []
            if not found:
                texts.append('n/a')
                continue
            item = found[0]
            high, low = (_number(value, 4) + ('*' if side in item.censored else '')
                         for side, value in (('high', item.boundary),
                                             ('low', item.boundary_low)))
            texts.append(f'{low} .. {high}' if axis.two_sided else high)
        lines.append([f'{study} ({axis.unit}) [{Path(scenario).stem}]', *texts])
    return '\n'.join(text_table(['tolerated (* edge of the range swept)', *controllers], lines))


def write_json(path: Path, results: Sequence[StudyResult]) -> None:
    """One object per (controller, axis); NaN-free (None stays null)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps([r.as_dict() for r in results], indent=2) + '\n',
                    encoding='utf-8')


def write_rows(folder: Path, rows: Iterable[Row]) -> list[Path]:
    """Every run's row as runs.csv, and runs.parquet when pyarrow is installed."""
    ordered = sorted(rows, key=lambda row: str(row['key']))
    columns = list(dict.fromkeys(name for row in ordered for name in row))
    folder.mkdir(parents=True, exist_ok=True)
    csv_path = folder / 'runs.csv'
    with csv_path.open('w', encoding='utf-8', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=columns, restval='')
        writer.writeheader()
        writer.writerows(ordered)
    written = [csv_path]
    if importlib.util.find_spec('pyarrow') is not None:
        import pyarrow as pa  # noqa: PLC0415 (optional)
        import pyarrow.parquet as pq  # noqa: PLC0415

        table = pa.Table.from_pylist([{c: row.get(c) for c in columns} for row in ordered])
        pq.write_table(table, folder / 'runs.parquet')
        written.append(folder / 'runs.parquet')
    return written


def write_heatmaps(folder: Path, results: Sequence[StudyResult]) -> list[Path]:
    """One PNG per grid study and scenario, a panel per controller."""
    from balancer_bringup_scripts.plots import (  # noqa: PLC0415 (matplotlib is slow)
        SuccessGrid,
        plot_success_grids,
    )

    written = []
    grids = [r for r in results if r.study.grid]
    for study in dict.fromkeys(r.study.name for r in grids):
        names = next(r.study.axes for r in grids if r.study.name == study)
        first, second = AXES[names[0]], AXES[names[1]]
        scenarios = dict.fromkeys(s.scenario for r in grids if r.study.name == study
                                  for s in r.scenarios)
        for scenario in scenarios:
            panels: list[SuccessGrid] = []
            for result in grids:
                if result.study.name != study:
                    continue
                for item in result.scenarios:
                    if item.scenario == scenario and item.grid is not None:
                        xs, ys, success = item.grid
                        fraction = item.success_fraction
                        panels.append((f'{result.controller} ({_number(fraction)})', xs, ys,
                                       success))
            name = Path(scenario).stem
            written.append(plot_success_grids(
                panels, folder / f'{study}_{name}.png',
                xlabel=f'{first.name} ({first.unit})', ylabel=f'{second.name} ({second.unit})',
                title=f'{study}: {name} (green: balanced; share balanced in brackets)'))
    return written

