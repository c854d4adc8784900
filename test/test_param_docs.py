"""docs/ros_graph.md's parameter tables are the nodes' Param tables (generated, then checked)."""

from __future__ import annotations

from pathlib import Path

from balancer_bringup_scripts.ros.param_docs import TABLES, with_tables
from balancer_plant.parameters import Param, markdown_table

DOC = Path(__file__).resolve().parents[1] / 'docs' / 'ros_graph.md'


def test_the_documented_parameter_tables_are_the_nodes_tables() -> None:
    text = DOC.read_text(encoding='utf-8')
    for node in TABLES:
        assert f'<!-- params:{node} -->' in text, node
    assert with_tables(text) == text, ('docs/ros_graph.md differs from the Param tables: run '
                                       'python -P -m balancer_bringup_scripts.ros.param_docs '
                                       'docs/ros_graph.md')


def test_a_table_row_has_the_default_unit_range_and_run_time_flag() -> None:
    table = markdown_table([Param('pole', 5.0, '1/s', 'the pole', minimum=0.0,
                                  exclusive_minimum=True, read_only=False),
                            Param('mode', 'a', '', 'a | b', choices=('a', 'b'))])
    lines = table.splitlines()
    assert lines[2] == '| `pole` | 5 | 1/s | > 0 | yes | the pole |'
    assert lines[3] == '| `mode` | a |  | a \\| b |  | a \\| b |'
