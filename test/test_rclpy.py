"""The rclpy transport, where a ROS 2 Jazzy with the built catenary_msgs is sourced; skipped elsewhere."""
from __future__ import annotations

import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy does not import here (ROS 2 Jazzy is not sourced)')
pytest.importorskip('catenary_msgs', reason='the catenary_msgs interface package is not built/sourced')

from catenary_sim import messages as m  # noqa: E402
from catenary_sim.transport.ros import RclpyTransport  # noqa: E402


def test_messages_cross_between_rclpy_nodes():
    sender, receiver = RclpyTransport('test_sender'), RclpyTransport('test_receiver')
    received = []
    receiver.subscribe('/pantograph_0/uplift', m.UPLIFT, received.append)
    publish = sender.publisher('/pantograph_0/uplift', m.UPLIFT)
    sender.wait_for(lambda: sender.matched('/pantograph_0/uplift') > 0, 10, 'no subscriber matched')
    message = m.message_class(m.UPLIFT)(header=m.header(5, 'catenary'), step=3, position=1.5, height=0.01,
                                        velocity=0.2)
    publish(message)
    deadline = time.monotonic() + 10
    while not received and time.monotonic() < deadline:
        receiver.spin_once(0.05)
    assert received and received[0].step == 3 and np.isclose(received[0].position, 1.5)
    sender.close()
    receiver.close()
