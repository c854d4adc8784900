"""The parameter tables of docs/ros_graph.md, generated from the nodes' Param tables.

``python -P -m balancer_bringup_scripts.ros.param_docs docs/ros_graph.md`` rewrites every block
between ``<!-- params:NODE -->`` and ``<!-- /params:NODE -->``; test_param_docs fails when the
document and the tables differ.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Sequence
from pathlib import Path

from balancer_bringup_scripts.ros import reference_node
from balancer_control.ros import controller_node, sensor_node
from balancer_plant.parameters import Param, markdown_table
from balancer_plant.ros import link_node, plant_node


def node_parameters(controller: str = 'angular_momentum') -> dict[str, list[Param]]:
    """Every node's parameters, by node name (the controller node's with ``controller`` as the
    default law): what the docs list and what the bringup checks ``--params`` against."""
    return {'plant': list(plant_node.PARAMS), 'sensors': list(sensor_node.PARAMS),
            'controller': controller_node.node_params(controller),
            'reference': list(reference_node.PARAMS), 'link': list(link_node.PARAMS)}


TABLES = node_parameters()
"""Every node's parameters, by node name, as the docs list them."""
BLOCK = re.compile(r'(<!-- params:(\w+) -->\n).*?(<!-- /params:\2 -->)', re.DOTALL)


def with_tables(text: str) -> str:
    """``text`` with every parameter block replaced by its node's generated table."""
    return BLOCK.sub(lambda m: f'{m[1]}{markdown_table(TABLES[m[2]])}\n{m[3]}', text)


def main(argv: Sequence[str] | None = None) -> int:
    """Rewrite the parameter blocks of the given Markdown files."""
    for name in (sys.argv[1:] if argv is None else argv):
        path = Path(name)
        path.write_text(with_tables(path.read_text(encoding='utf-8')), encoding='utf-8')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
