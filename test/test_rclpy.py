"""The rclpy transport, where a ROS 2 Jazzy with the built catenary_msgs is sourced; skipped elsewhere."""
from __future__ import annotations

import time

import numpy as np
import pytest

from catenary_sim import messages as m

pytestmark = pytest.mark.ros


def test_messages_cross_between_rclpy_nodes():
    from catenary_sim.transport.ros import RclpyTransport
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
