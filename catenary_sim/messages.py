"""Message types built from the interface package's ``.msg`` files (one source of truth: msg_defs/msg).

The rosbags message parser reads the ``.msg`` text into a typestore that also holds the ROS 2 Jazzy standard
types (std_msgs, builtin_interfaces, rosgraph_msgs, ...). Its Python classes are the messages the nodes
exchange without ROS, and it serialises them to CDR for recordings (and, later, DDS).
"""
from __future__ import annotations

import functools
import importlib.resources
from typing import Any

from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.typesys.store import Typestore

PACKAGE = 'catenary_msgs'
UPLIFT = f'{PACKAGE}/msg/Uplift'
CONTACT_FORCE = f'{PACKAGE}/msg/ContactForce'
CATENARY_STATE = f'{PACKAGE}/msg/CatenaryState'
LOCKSTEP_STATUS = f'{PACKAGE}/msg/LockstepStatus'
SAFE_HOLD = f'{PACKAGE}/msg/SafeHold'
CLOCK = 'rosgraph_msgs/msg/Clock'


def message_definitions() -> dict[str, str]:
    """The ``.msg`` texts of the interface package, by full type name."""
    folder = importlib.resources.files('catenary_sim') / 'msg'
    return {f'{PACKAGE}/msg/{entry.name.removesuffix(".msg")}': entry.read_text(encoding='utf-8')
            for entry in sorted(folder.iterdir(), key=lambda e: e.name) if entry.name.endswith('.msg')}


@functools.cache
def typestore() -> Typestore:
    """ROS 2 Jazzy's standard types plus catenary_msgs, parsed from the shipped ``.msg`` files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for name, text in message_definitions().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def message_class(name: str) -> type:
    """The Python class of a message type, e.g. message_class(UPLIFT)."""
    return typestore().types[name]


def stamp(nanoseconds: int) -> Any:
    """A builtin_interfaces/msg/Time for a time in whole nanoseconds."""
    seconds, remainder = divmod(nanoseconds, 1_000_000_000)
    return message_class('builtin_interfaces/msg/Time')(sec=seconds, nanosec=remainder)


def header(nanoseconds: int, frame_id: str) -> Any:
    """A std_msgs/msg/Header with the simulation time (ns) as stamp."""
    return message_class('std_msgs/msg/Header')(stamp=stamp(nanoseconds), frame_id=frame_id)


def time_ns(message_stamp: Any) -> int:
    """The whole nanoseconds of a builtin_interfaces/msg/Time."""
    return message_stamp.sec * 1_000_000_000 + message_stamp.nanosec
