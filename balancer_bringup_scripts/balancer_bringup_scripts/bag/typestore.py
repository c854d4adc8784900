"""A rosbags typestore that knows balancer_msgs, registered from the package's own .msg files.

The .msg files are looked up where an installed balancer_msgs puts them (``share/balancer_msgs/msg``
under each AMENT_PREFIX_PATH entry, then under this environment's prefix: pip, colcon and
/opt/ros installs alike), and last in the source tree next to this package (a repository checkout).
"""

from __future__ import annotations

import os
import sys
from functools import cache
from pathlib import Path

from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from balancer_plant.errors import BalancerError

PACKAGE = 'balancer_msgs'


class MessageDefinitionError(BalancerError):
    """The balancer_msgs .msg files cannot be found or parsed."""


def msg_folder_candidates() -> list[Path]:
    """Folders that may hold balancer_msgs' .msg files, in the order they are tried."""
    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    installed = [prefix / 'share' / PACKAGE / 'msg' for prefix in prefixes]
    source = Path(__file__).resolve().parents[3] / PACKAGE / 'msg'
    return [*installed, source]


def msg_folder() -> Path:
    """The first folder of :func:`msg_folder_candidates` that holds .msg files."""
    candidates = msg_folder_candidates()
    for folder in candidates:
        if any(folder.glob('*.msg')):
            return folder
    raise MessageDefinitionError(f'no {PACKAGE} .msg files in any of: '
                                 f'{", ".join(map(str, candidates))}')


@cache
def balancer_typestore() -> Typestore:
    """The ROS 2 Jazzy typestore plus every balancer_msgs message type."""
    store = get_typestore(Stores.ROS2_JAZZY)
    folder = msg_folder()
    for path in sorted(folder.glob('*.msg')):
        name = f'{PACKAGE}/msg/{path.stem}'
        try:
            store.register(get_types_from_msg(path.read_text(encoding='utf-8'), name))
        except TypesysError as error:
            raise MessageDefinitionError(f'{path}: cannot parse {name}: {error}') from None
    return store
