"""The catenary node's logic: the lock-step protocol of DESIGN §4 around CatenarySide, driven by messages.

At exchange step k it publishes, for each pantograph, the wire under its contact point (Uplift, step k),
and /clock at t_k; it waits for the ContactForce of step k from every pantograph, then advances the
catenary over [t_k, t_{k+1}) with those forces held. A message for another step is stale (older) or early
(later), a second answer to the same step a duplicate: each is counted and dropped, never applied. Every
message it sends or accepts goes to the recorder.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from catenary_sim import messages as m
from catenary_sim.simulation import CatenarySide
from catenary_sim.transport import Transport

Record = Callable[[str, str, Any, int], None]
"""record(topic, msgtype, message, stamp_ns)"""

FRAME = 'catenary'


def uplift_topic(index: int) -> str:
    return f'/pantograph_{index}/uplift'


def contact_force_topic(index: int) -> str:
    return f'/pantograph_{index}/contact_force'


class CatenaryNode:
    """Lock-step driver of the catenary; ``finished`` once every step of the run is exchanged."""

    def __init__(self, side: CatenarySide, transport: Transport, record: Record,
                 snapshot_period: float = 0.02, status_period: float = 0.1, snapshot_spacing: float = 1.0):
        self.side = side
        self.record = record
        self.step = 0
        self.finished = False
        self.counts = {'stale': 0, 'early': 0, 'duplicate': 0}
        pantographs = side.settings.pantographs
        self._forces: list[Any | None] = [None] * pantographs
        self._publish_uplift = [transport.publisher(uplift_topic(i), m.UPLIFT) for i in range(pantographs)]
        self._publishers = {topic: (msgtype, transport.publisher(topic, msgtype)) for topic, msgtype in (
            ('/clock', m.CLOCK), ('/catenary/supports', m.CATENARY_STATE), ('/catenary/state', m.CATENARY_STATE),
            ('/catenary/lockstep', m.LOCKSTEP_STATUS))}
        for i in range(pantographs):
            transport.subscribe(contact_force_topic(i), m.CONTACT_FORCE,
                                lambda message, index=i: self.on_contact_force(index, message))
        mesh = side.model.mesh
        self._support_nodes = mesh.interior_supports
        grid = np.arange(0.0, mesh.x[-1] + snapshot_spacing / 2, snapshot_spacing)
        self._snapshot_nodes = np.unique(np.abs(mesh.x[None, :] - grid[:, None]).argmin(axis=1))
        self._snapshot_every = max(1, round(snapshot_period / side.settings.exchange_step))
        self._status_every = max(1, round(status_period / side.settings.exchange_step))
        self._started: float | None = None

    @property
    def time_ns(self) -> int:
        return self.step * self.side.exchange_ns

    def start(self) -> None:
        """Publish step 0: every expected pantograph must be listening (the transport's matching)."""
        self._started = time.perf_counter()
        self._publish_step()

    def missing(self) -> list[int]:
        """The pantographs whose answer to the current step has not arrived."""
        return [i for i, force in enumerate(self._forces) if force is None]

    def on_contact_force(self, index: int, message: Any) -> None:
        """A pantograph's answer: applied only if it answers the current step, once."""
        if self.finished or message.step < self.step:
            self.counts['stale'] += 1
            return
        if message.step > self.step:
            self.counts['early'] += 1
            return
        if self._forces[index] is not None:
            self.counts['duplicate'] += 1
            return
        self._forces[index] = message
        self.record(contact_force_topic(index), m.CONTACT_FORCE, message, self.time_ns)
        if all(f is not None for f in self._forces):
            self._advance()

    def _advance(self) -> None:
        forces = np.array([f.force for f in self._forces])
        self.side.advance(self.step, forces)
        self._forces = [None] * len(self._forces)
        self.step += 1
        if self.step == self.side.steps:
            self.finished = True
            self._publish_status()
        else:
            self._publish_step()

    def _publish_step(self) -> None:
        stamp = self.time_ns
        wire = self.side.wire_state(self.step)
        positions = self.side.positions(self.step)
        uplift_class = m.message_class(m.UPLIFT)
        for i, publish in enumerate(self._publish_uplift):
            message = uplift_class(header=m.header(stamp, FRAME), step=self.step, position=float(positions[i]),
                                   height=float(wire.height[i]), velocity=float(wire.velocity[i]))
            self.record(uplift_topic(i), m.UPLIFT, message, stamp)
            publish(message)
        self._send('/clock', m.message_class(m.CLOCK)(clock=m.stamp(stamp)))
        self._send_state('/catenary/supports', self._support_nodes)
        if self.step % self._snapshot_every == 0:
            self._send_state('/catenary/state', self._snapshot_nodes)
        if self.step % self._status_every == 0:
            self._publish_status()

    def _send(self, topic: str, message: Any) -> None:
        msgtype, publish = self._publishers[topic]
        self.record(topic, msgtype, message, self.time_ns)
        publish(message)

    def _send_state(self, topic: str, nodes: np.ndarray) -> None:
        uplift = self.side.dynamics.contact_wire_displacement(nodes)
        self._send(topic, m.message_class(m.CATENARY_STATE)(
            header=m.header(self.time_ns, FRAME), step=self.step,
            position=self.side.model.mesh.x[nodes].astype(float), uplift=uplift))

    def _publish_status(self) -> None:
        wall = time.perf_counter() - (self._started or time.perf_counter())
        simulated = self.time_ns * 1e-9
        self._send('/catenary/lockstep', m.message_class(m.LOCKSTEP_STATUS)(
            header=m.header(self.time_ns, FRAME), step=self.step, pantographs=len(self._forces),
            stale=self.counts['stale'], early=self.counts['early'], duplicate=self.counts['duplicate'],
            wall_time=wall, real_time_factor=simulated / wall if wall > 0 else 0.0))
