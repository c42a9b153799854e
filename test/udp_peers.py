"""Bare sockets standing in for either end of the rig UDP protocol in tests: they send what a test says,
well-formed or not, from their own address (loopback only)."""
from __future__ import annotations

import socket

from catenary_sim.hil import protocol as p


class Peer:
    """A loopback UDP socket that speaks the protocol datagram by datagram."""

    def __init__(self, key: bytes | None = None, timeout: float = 5.0):
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind(('127.0.0.1', 0))
        self.socket.settimeout(timeout)
        self.key = key
        self.session = 0
        self.sequence = 0
        self.peer: tuple[str, int] | None = None

    @property
    def address(self) -> tuple[str, int]:
        return self.socket.getsockname()

    def datagram(self, payload: p.Payload, step: int = 0, sequence: int | None = None, session: int | None = None
                 ) -> bytes:
        """The next datagram of this peer's session (or of ``session``, numbered ``sequence``)."""
        if sequence is None:
            sequence, self.sequence = self.sequence, self.sequence + 1
        header = p.Header(p.kind_of(payload), self.session if session is None else session, sequence, step,
                          step * 1_000_000, 0)
        return p.encode(header, payload, self.key)

    def send(self, payload: p.Payload, step: int = 0, to: tuple[str, int] | None = None, **fields: int) -> None:
        self.socket.sendto(self.datagram(payload, step, **fields), to or self.peer)

    def receive(self) -> tuple[p.Header, p.Payload]:
        data, self.peer = self.socket.recvfrom(2048)
        return p.decode(data, self.key)

    def close(self) -> None:
        self.socket.close()


class StandInRig(Peer):
    """The rig's end: it accepts the relay's hello and answers as a test says."""

    def accept(self) -> p.Header:
        """Wait for the relay's hello and accept its session."""
        header, payload = self.receive()
        assert isinstance(payload, p.Hello), payload
        self.session = header.session
        self.send(p.Accept())
        return header

    def measure(self, step: int, force: float, actuator_position: float = 0.0, **fields: int) -> None:
        self.send(p.Measurement(force, actuator_position), step, **fields)
