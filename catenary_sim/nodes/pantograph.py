"""The pantograph node's logic: answers each step's Uplift with that step's ContactForce, then advances.

The seam for the HIL relay: ``PantographNode`` only needs something with ``contact_force(height, velocity)``
and ``advance(force)``; the pantograph model (PantographDynamics) is one, a relay to a rig will be another.
"""
from __future__ import annotations

from typing import Any, Protocol

from catenary_sim import messages as m
from catenary_sim.nodes.catenary import contact_force_topic, uplift_topic
from catenary_sim.pantograph import ContactState
from catenary_sim.transport import Transport


class Pantograph(Protocol):
    def contact_force(self, wire_height: float, wire_velocity: float) -> ContactState: ...

    def advance(self, force: float) -> None: ...


class PantographNode:
    """Pantograph ``index`` in its namespace /pantograph_<index>."""

    def __init__(self, index: int, pantograph: Pantograph, transport: Transport):
        self.index = index
        self.pantograph = pantograph
        self.expected_step = 0
        self.counts = {'stale': 0, 'early': 0, 'answered_again': 0}
        self._last_answer: Any = None
        self._frame = f'pantograph_{index}'
        self._publish = transport.publisher(contact_force_topic(index), m.CONTACT_FORCE)
        transport.subscribe(uplift_topic(index), m.UPLIFT, self.on_uplift)

    def on_uplift(self, message: Any) -> None:
        """Answer the expected step. The step just answered, sent again, means the answer was lost: send it
        again (the pantograph has moved on and cannot compute it anew). Count and drop any other."""
        if message.step == self.expected_step - 1 and self._last_answer is not None:
            self.counts['answered_again'] += 1
            self._publish(self._last_answer)
            return
        if message.step != self.expected_step:
            self.counts['stale' if message.step < self.expected_step else 'early'] += 1
            return
        answer = self.pantograph.contact_force(message.height, message.velocity)
        self._last_answer = m.message_class(m.CONTACT_FORCE)(
            header=m.header(m.time_ns(message.header.stamp), self._frame), step=message.step,
            force=answer.force, in_contact=answer.in_contact, head_height=answer.head_height,
            head_velocity=answer.head_velocity)
        self._publish(self._last_answer)
        self.pantograph.advance(answer.force)
        self.expected_step += 1
