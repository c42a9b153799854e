"""The rig UDP protocol, version 1: fixed-size datagrams between a pantograph relay and a rig PC.

Every datagram is network byte order (big-endian) and starts with the same 36-byte header:

=========  =======  ===================================================================================
offset     type     field
=========  =======  ===================================================================================
0          4 bytes  magic ``CSRG`` (catenary_sim rig)
4          uint16   protocol version, 1
6          uint16   kind: 1 command (relay → rig), 2 measurement (rig → relay), 3 hold (relay → rig)
8          uint32   sequence number of the sender's datagrams, +1 per datagram, from 0
12         uint64   exchange step index k
20         uint64   simulation time t_k of that step, ns
28         uint64   sender's send time, ns (its own monotonic clock)
=========  =======  ===================================================================================

then the kind's payload, then a CRC-32 (zlib, IEEE 802.3) of every byte before it as uint32.

- command (56 bytes): float64 position (m, the contact wire's height at the contact point: where the
  actuator is to be at t_k), float64 velocity (m/s, the rate of that height as the contact point moves
  on, up positive: the actuator's velocity feed-forward).
- measurement (88 bytes): float64 force (N, the load cell's contact force on the wire, up positive),
  float64 actuator position (m), float64 head height (m), float64 head velocity (m/s) (NaN when the rig
  does not measure it), uint64 echo (the send time of the command it answers, ns, for round-trip times),
  uint32 flags (bit 0 in contact, 1 stroke saturated, 2 velocity saturated, 3 force saturated), uint32 0.
- hold (184 bytes): float64 position (m, where to hold: the last commanded one; NaN before any command:
  where it is), uint32 reason code (``HOLD_REASONS``), uint32 0, 128 bytes reason text (UTF-8, zero
  padded, cut at a character boundary). The rig holds and the run ends.

A measurement answers the command of the same step index. What is not exactly one of these datagrams is
rejected with a category (``PacketError.category``): ``truncated``, ``malformed`` (another protocol, an
unknown kind, trailing bytes), ``version`` or ``checksum``.
"""
from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

MAGIC = b'CSRG'
VERSION = 1
COMMAND, MEASUREMENT, HOLD = 1, 2, 3

_HEADER = struct.Struct('!4sHHIQQQ')
_CRC = struct.Struct('!I')
_PAYLOADS = {COMMAND: struct.Struct('!dd'), MEASUREMENT: struct.Struct('!ddddQII'), HOLD: struct.Struct('!dII128s')}
SIZES = {kind: _HEADER.size + payload.size + _CRC.size for kind, payload in _PAYLOADS.items()}
"""Datagram size in bytes, by kind."""

REASON_BYTES = 128
"""Room for a hold's reason text."""

IN_CONTACT, STROKE_SATURATED, VELOCITY_SATURATED, FORCE_SATURATED = 1, 2, 4, 8
"""Measurement flag bits."""

HOLD_REASONS = {'run complete': 0, 'limit': 1, 'peer silent': 2, 'controller silent': 3, 'interrupted': 4,
                'other': 5}
"""Hold reason codes."""

REJECTIONS = ('truncated', 'malformed', 'version', 'checksum')


class PacketError(ValueError):
    """A datagram that is not a valid one of this protocol; ``category`` is one of REJECTIONS."""

    def __init__(self, category: str, detail: str):
        super().__init__(f'{category}: {detail}')
        self.category = category


@dataclass(frozen=True)
class Header:
    kind: int
    sequence: int
    step: int
    sim_time_ns: int
    sent_ns: int


@dataclass(frozen=True)
class Command:
    position: float
    """m"""
    velocity: float
    """m/s"""


@dataclass(frozen=True)
class Measurement:
    force: float
    """N, up positive (on the wire)"""
    actuator_position: float
    """m"""
    head_height: float = math.nan
    """m; NaN when not measured"""
    head_velocity: float = math.nan
    """m/s; NaN when not measured"""
    echo_ns: int = 0
    """the send time of the command answered, ns"""
    flags: int = 0


@dataclass(frozen=True)
class Hold:
    position: float
    """m"""
    code: int
    reason: str


Payload = Command | Measurement | Hold


def encode(header: Header, payload: Payload) -> bytes:
    """One datagram."""
    head = _HEADER.pack(MAGIC, VERSION, header.kind, header.sequence, header.step, header.sim_time_ns,
                        header.sent_ns)
    if isinstance(payload, Command):
        body = _PAYLOADS[COMMAND].pack(payload.position, payload.velocity)
    elif isinstance(payload, Measurement):
        body = _PAYLOADS[MEASUREMENT].pack(payload.force, payload.actuator_position, payload.head_height,
                                           payload.head_velocity, payload.echo_ns, payload.flags, 0)
    else:
        text = payload.reason.encode('utf-8')[:REASON_BYTES].decode('utf-8', errors='ignore').encode('utf-8')
        body = _PAYLOADS[HOLD].pack(payload.position, payload.code, 0, text)
    data = head + body
    return data + _CRC.pack(zlib.crc32(data))


def kind_of(payload: Payload) -> int:
    return COMMAND if isinstance(payload, Command) else MEASUREMENT if isinstance(payload, Measurement) else HOLD


def decode(data: bytes) -> tuple[Header, Payload]:
    """Header and payload of a datagram; PacketError (with its category) for anything else."""
    if len(data) < _HEADER.size:
        raise PacketError('truncated', f'{len(data)} bytes, shorter than the {_HEADER.size}-byte header')
    magic, version, kind, sequence, step, sim_time_ns, sent_ns = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise PacketError('malformed', f'magic {magic!r}, expected {MAGIC!r}')
    if version != VERSION:
        raise PacketError('version', f'protocol version {version}, this side speaks {VERSION}')
    if kind not in _PAYLOADS:
        raise PacketError('malformed', f'unknown kind {kind}')
    if len(data) != SIZES[kind]:
        category = 'truncated' if len(data) < SIZES[kind] else 'malformed'
        raise PacketError(category, f'{len(data)} bytes for kind {kind}, expected {SIZES[kind]}')
    (checksum,) = _CRC.unpack_from(data, len(data) - _CRC.size)
    if checksum != zlib.crc32(data[:-_CRC.size]):
        raise PacketError('checksum', 'CRC-32 does not match')
    fields = _PAYLOADS[kind].unpack_from(data, _HEADER.size)
    header = Header(kind, sequence, step, sim_time_ns, sent_ns)
    if kind == COMMAND:
        return header, Command(*fields)
    if kind == MEASUREMENT:
        return header, Measurement(*fields[:6])
    position, code, _, text = fields
    return header, Hold(position, code, text.rstrip(b'\0').decode('utf-8', errors='replace'))


class SequenceCheck:
    """Rejects datagrams that arrive out of order or twice, by the sender's sequence number."""

    def __init__(self) -> None:
        self.last: int | None = None

    def check(self, sequence: int) -> str | None:
        """None for the next datagram in order, else the rejection: 'duplicate' or 'out_of_order'."""
        if self.last is not None:
            if sequence == self.last:
                return 'duplicate'
            if sequence < self.last:
                return 'out_of_order'
        self.last = sequence
        return None
