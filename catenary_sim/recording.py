"""Recording a run: a rosbag2 directory (metadata.yaml + one .mcap, ros2msg schemas, CDR data) written in
the background, and the series the statistics need, collected from the same messages in memory or read back
from a bag, by one code path (``SeriesCollector``).

The scenario's YAML text goes into the bag's custom data (metadata.yaml and the MCAP file's ``rosbag2``
metadata record), so a bag alone reproduces its run.
"""
from __future__ import annotations

import queue
import re
import threading
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from catenary_sim import messages as m
from catenary_sim.statistics import ForceSeries

BATCH = 100
"""Messages handed to the writer thread at a time: waking it per message costs the loop more than writing,
and larger batches hold the interpreter longer at a time (deadline misses in real-time runs)."""
SCENARIO_KEY = 'catenary_sim.scenario'
SETTINGS_KEY = 'catenary_sim.settings'
HIL_KEY = 'catenary_sim.hil'
RUN_ID_KEY = 'catenary_sim.run_id'
"""Custom data of a run relayed to controllers: its relay and emulated rig settings (JSON)."""
_PANTOGRAPH_TOPIC = re.compile(r'^/pantograph_(\d+)/(uplift|contact_force)$')


class RecordingError(RuntimeError):
    """The bag could not be written completely."""


class SeriesCollector:
    """Collects, from exchanged messages, what the statistics and plots need: per pantograph and step the
    position, wire height, contact force and head height, and the uplift at the supports."""

    def __init__(self) -> None:
        self.wire: dict[int, dict[int, tuple[float, float, float]]] = defaultdict(dict)
        """pantograph → step → (position, wire height, wire velocity)"""
        self.forces: dict[int, dict[int, tuple[float, float]]] = defaultdict(dict)
        """pantograph → step → (contact force, head height)"""
        self.supports: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        """step → (support positions, m; their uplift, m): a moving window's supports change as it moves"""
        self.last_step, self.last_stamp = 0, 0

    def add(self, topic: str, message: Any) -> None:
        """Take one message (any topic; those not needed are ignored)."""
        match = _PANTOGRAPH_TOPIC.match(topic)
        if match and match.group(2) == 'uplift':
            self.wire[int(match.group(1))][message.step] = (message.position, message.height, message.velocity)
            if message.step > self.last_step:
                self.last_step, self.last_stamp = message.step, m.time_ns(message.header.stamp)
        elif match:
            self.forces[int(match.group(1))][message.step] = (message.force, message.head_height)
        elif topic == '/catenary/supports':
            self.supports[message.step] = (np.asarray(message.position), np.asarray(message.uplift))

    @property
    def pantographs(self) -> list[int]:
        return sorted(self.forces)

    @property
    def exchange_step(self) -> float | None:
        """Δtₓ (s) from the stamps (t_k = k·Δtₓ), None before step 1."""
        return self.last_stamp * 1e-9 / self.last_step if self.last_step else None

    def series(self, index: int, exchange_step: float) -> ForceSeries:
        """Pantograph ``index``'s series over the steps it answered whose wire state is recorded too (time
        in s from the step index); a recorder that joined a live run late (``ros2 bag record``) may hold one
        without the other at the start."""
        forces = self.forces[index]
        steps = np.array(sorted(forces.keys() & self.wire[index].keys()), dtype=np.int64)
        wire = np.array([self.wire[index][k] for k in steps]).reshape(len(steps), 3)
        answers = np.array([forces[k] for k in steps]).reshape(len(steps), 2)
        positions, uplift = self.support_uplift(steps)
        return ForceSeries(
            time=steps * exchange_step, position=wire[:, 0], force=answers[:, 0], wire_height=wire[:, 1],
            wire_velocity=wire[:, 2], head_height=answers[:, 1], support_positions=positions,
            support_uplift=uplift)

    def support_uplift(self, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every support position seen (m, sorted) and the uplift there (m; steps × supports), NaN where a
        step has none (not recorded, or outside a moving window then)."""
        recorded = [self.supports[int(k)] for k in steps if int(k) in self.supports]
        if not recorded:
            return np.zeros(0), np.zeros((len(steps), 0))
        positions = np.unique(np.concatenate([p for p, _ in recorded]).round(6))
        uplift = np.full((len(steps), len(positions)), np.nan)
        for row, k in enumerate(steps):
            if int(k) in self.supports:
                at, values = self.supports[int(k)]
                uplift[row, np.searchsorted(positions, at.round(6))] = values
        return positions, uplift


class BagRecorder:
    """Writes messages to a rosbag2 MCAP directory from a background thread, so the loop never waits on I/O.

    ``close`` (also on error or interrupt, via the context manager) drains the queue and finalises the
    bag: it is always left closed and readable.
    """

    def __init__(self, directory: Path, custom_data: dict[str, str]):
        self.directory = Path(directory)
        self._writer = Writer(self.directory, version=9, storage_plugin=StoragePlugin.MCAP)
        for key, value in custom_data.items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self._batch: list[tuple[str, str, Any, int]] = []
        self._queue: queue.Queue[list[tuple[str, str, Any, int]] | None] = queue.Queue()
        self._error: BaseException | None = None
        self._closed = False
        self.count = 0
        self._thread = threading.Thread(target=self._drain, name='bag-writer', daemon=True)
        self._thread.start()

    def write(self, topic: str, msgtype: str, message: Any, stamp_ns: int) -> None:
        """Queue one message for writing (returns at once; handed to the writer thread in batches, since
        waking it per message costs the loop more than the writing itself)."""
        if self._error is not None:
            raise RecordingError(f'writing {self.directory} failed: {self._error}') from self._error
        self._batch.append((topic, msgtype, message, stamp_ns))
        self.count += 1
        if len(self._batch) >= BATCH:
            self._queue.put(self._batch)
            self._batch = []

    def _drain(self) -> None:
        store = m.typestore()
        while (batch := self._queue.get()) is not None:
            for topic, msgtype, message, stamp in batch:
                try:
                    connection = self._connections.get(topic)
                    if connection is None:
                        connection = self._writer.add_connection(topic, msgtype, typestore=store)
                        self._connections[topic] = connection
                    self._writer.write(connection, stamp, store.serialize_cdr(message, msgtype))
                except BaseException as error:  # keep draining; the loop hears of it at its next write
                    self._error = error

    def close(self) -> None:
        """Write everything queued and finalise the bag (metadata.yaml, MCAP summary and footer); once."""
        if self._closed:
            return
        self._closed = True
        if self._thread.is_alive():
            self._queue.put(self._batch)
            self._batch = []
            self._queue.put(None)
            self._thread.join()
        self._writer.close()
        if self._error is not None:
            raise RecordingError(f'writing {self.directory} failed, the bag is incomplete: {self._error}') \
                from self._error

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MessageCounter:
    """A recorder that keeps nothing: it counts the messages of a run whose bag is not wanted (a sweep's
    runs without --bags) and creates the run's directory for its summary.json."""

    def __init__(self, directory: Path):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True)
        self.count = 0

    def write(self, topic: str, msgtype: str, message: Any, stamp_ns: int) -> None:
        self.count += 1

    def close(self) -> None:
        """Nothing to finalise."""

    def __enter__(self) -> MessageCounter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


Recorder = BagRecorder | MessageCounter


def open_recorder(directory: Path, custom_data: dict[str, str], bag: bool = True) -> Recorder:
    """A BagRecorder into ``directory``, or with ``bag`` False a MessageCounter (the directory holds only
    what the run writes beside its bag)."""
    return BagRecorder(directory, custom_data) if bag else MessageCounter(directory)


def bag_topics(directory: Path) -> dict[str, int]:
    """The topics of a bag directory and their message counts, from its metadata.yaml."""
    metadata = yaml.safe_load((Path(directory) / 'metadata.yaml').read_text(encoding='utf-8'))
    return {entry['topic_metadata']['name']: entry['message_count']
            for entry in metadata['rosbag2_bagfile_information']['topics_with_message_count']}


def _wanted(topic: str) -> bool:
    return bool(_PANTOGRAPH_TOPIC.match(topic)) or topic == '/catenary/supports'


def read_bag(directory: Path) -> tuple[SeriesCollector, dict[str, str]]:
    """The series of a recorded run and its custom data (scenario text, settings).

    A bag that was not closed (its process killed) has no metadata.yaml and its .mcap no summary: it is
    then read record by record (``scan_mcap``) up to where it breaks off.
    """
    directory = Path(directory)
    if not (directory / 'metadata.yaml').is_file():
        files = sorted(directory.glob('*.mcap'))
        if not files:
            raise FileNotFoundError(f'{directory}: neither metadata.yaml nor an .mcap file')
        collector, _ = scan_mcap(files[0])
        return collector, {}
    collector = SeriesCollector()
    with AnyReader([directory], default_typestore=m.typestore()) as reader:
        wanted = [c for c in reader.connections if _wanted(c.topic)]
        for connection, _, raw in reader.messages(connections=wanted):
            collector.add(connection.topic, reader.deserialize(raw, connection.msgtype))
    metadata = yaml.safe_load((directory / 'metadata.yaml').read_text(encoding='utf-8'))
    return collector, dict(metadata['rosbag2_bagfile_information'].get('custom_data') or {})


def scan_mcap(path: Path) -> tuple[SeriesCollector, str | None]:
    """Read an MCAP file linearly (the ``mcap`` stream reader), keeping every message up to the first
    broken record; returns the series and, if it broke off, what happened (else None).

    The writer flushes its data in chunks of about 1 MiB, so a file cut short by a crash holds every
    message of its complete chunks; those of the chunk being filled are lost.
    """
    from mcap import records as mcap_records   # the mcap reader: only for recovering a cut-short recording
    from mcap.stream_reader import StreamReader

    collector = SeriesCollector()
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    store = m.typestore()
    problem = None
    with open(path, 'rb') as stream:
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, mcap_records.Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, mcap_records.Channel):
                    channels[record.id] = (record.topic, record.schema_id)
                elif isinstance(record, mcap_records.Message):
                    topic, schema = channels[record.channel_id]
                    if _wanted(topic):
                        collector.add(topic, store.deserialize_cdr(record.data, schemas[schema]))
                elif isinstance(record, mcap_records.Footer):
                    break
        except Exception as error:  # any broken record ends the readable part
            problem = f'{path.name} breaks off after byte {stream.tell()} ({type(error).__name__}: {error})'
    if problem is None and not collector.forces:
        problem = f'{path.name}: no contact-force messages'
    return collector, problem
