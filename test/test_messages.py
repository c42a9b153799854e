"""One source of truth for the messages: msg_defs/msg/*.msg, the interface package's build and the types used
without ROS must not drift apart."""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

from catenary_sim import messages as m

MSG_DIR = Path(__file__).parents[1] / 'msg_defs' / 'msg'


def _fields(text: str) -> list[tuple[str, str]]:
    """(type, name) of each field of a .msg text."""
    lines = (line.split('#')[0].strip() for line in text.splitlines())
    return [tuple(line.split()[:2]) for line in lines if line and '=' not in line]


def test_every_message_file_is_built_by_the_interface_package():
    listed = set(re.findall(r'"msg/(\w+)\.msg"', (MSG_DIR.parent / 'CMakeLists.txt').read_text()))
    assert listed == {p.stem for p in MSG_DIR.glob('*.msg')}


def test_the_python_types_are_the_message_files():
    # The types used without ROS are parsed from the very files the package ships (no copy to drift).
    shipped = m.message_definitions()
    assert set(shipped) == {f'catenary_msgs/msg/{p.stem}' for p in MSG_DIR.glob('*.msg')}
    for name, text in shipped.items():
        assert text == (MSG_DIR / f'{name.rsplit("/", 1)[1]}.msg').read_text()
        _, definition = m.typestore().fielddefs[name]
        assert [field for field, _ in definition] == [field for _, field in _fields(text)]


@pytest.mark.skipif(importlib.util.find_spec('catenary_msgs') is None,
                    reason='the built catenary_msgs interface package is not importable (no ROS 2 workspace)')
def test_the_built_ros_interfaces_have_the_same_fields():
    import importlib
    module = importlib.import_module('catenary_msgs.msg')
    for name in m.message_definitions():
        ros_class = getattr(module, name.rsplit('/', 1)[1])
        _, definition = m.typestore().fielddefs[name]
        assert list(ros_class.get_fields_and_field_types()) == [field for field, _ in definition]
