"""Recording a run: a rosbag2 directory (metadata.yaml + one .mcap, ros2msg schemas, CDR data) written in
the background, and the series the statistics need, collected from the same messages in memory or read back
from a bag, by one code path (``SeriesCollector``).

The scenario's YAML text goes into the bag's custom data (metadata.yaml and the MCAP file's ``rosbag2``
metadata record), so a bag alone reproduces its run.
"""
from __future__ import annotations

import atexit
import contextlib
import fcntl
import json
import math
import os
import pickle
import queue
import re
import select
import signal
import subprocess
import sys
import threading
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rosbags.highlevel import AnyReader

from catenary_sim import messages as m
from catenary_sim.bag_writer import FRAME_LENGTH, BagFile, RecordingError
from catenary_sim.statistics import ForceSeries

BATCH = 100
"""Messages handed to the writer at a time (``hand_over``, between steps): waking it per message costs the
loop more than writing, and larger batches hold the interpreter longer at a time (deadline misses in
real-time runs)."""
MAX_BATCH = 4 * BATCH
"""Messages a recorder holds before ``write`` hands them over itself (a loop that does not call
``hand_over``, or a step that makes many): bounded memory."""
SCENARIO_KEY = 'catenary_sim.scenario'
SETTINGS_KEY = 'catenary_sim.settings'
HIL_KEY = 'catenary_sim.hil'
RUN_ID_KEY = 'catenary_sim.run_id'
"""Custom data of a run relayed to controllers: its relay and emulated rig settings (JSON)."""
_PANTOGRAPH_TOPIC = re.compile(r'^/pantograph_(\d+)/(uplift|contact_force)$')


class SeriesCollector:
    """Collects, from exchanged messages, what the statistics and plots need: per pantograph and step the
    position, wire height, contact force and head height, and the uplift at the supports.

    With ``keep`` (m, from ``statistics.kept_positions``) it keeps only the steps whose contact point lies
    in that range, and counts the rest (how many answers, how many without contact, the positions passed),
    so a run's memory stays bounded however long it runs (an endless line) and its statistics are those of
    the whole series (``contact_statistics`` uses no more). That needs the messages in the order a run
    makes them: a pantograph's uplift of a step before its answer and before the step's supports. Without
    ``keep`` (a bag read back, in any order) it keeps everything.
    """

    def __init__(self, keep: tuple[float, float] | None = None) -> None:
        self.keep = keep
        self.wire: dict[int, dict[int, tuple[float, float, float]]] = defaultdict(dict)
        """pantograph → step → (position, wire height, wire velocity)"""
        self.forces: dict[int, dict[int, tuple[float, float]]] = defaultdict(dict)
        """pantograph → step → (contact force, head height)"""
        self.supports: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        """step → (support positions, m; their uplift, m): a moving window's supports change as it moves"""
        self.last_step, self.last_stamp = 0, 0
        self._latest: dict[int, tuple[int, float]] = {}
        """with ``keep``: pantograph → (step, position in m) of its latest uplift"""
        self._answered: dict[int, list[float]] = {}
        """with ``keep``: pantograph → [answers, answers without contact, lowest, highest position (m)]"""

    def add(self, topic: str, message: Any) -> None:
        """Take one message (any topic; those not needed are ignored)."""
        match = _PANTOGRAPH_TOPIC.match(topic)
        if match and match.group(2) == 'uplift':
            index = int(match.group(1))
            self._latest[index] = (message.step, message.position)
            if self._kept(message.position):
                self.wire[index][message.step] = (message.position, message.height, message.velocity)
            if message.step > self.last_step:
                self.last_step, self.last_stamp = message.step, m.time_ns(message.header.stamp)
        elif match:
            index = int(match.group(1))
            if self.keep is None:
                self.forces[index][message.step] = (message.force, message.head_height)
                return
            step, position = self._latest.get(index, (-1, math.nan))
            if step != message.step:
                return                      # no wire state for it: not part of the series
            counts = self._answered.setdefault(index, [0, 0, position, position])
            counts[0] += 1
            counts[1] += message.force <= 0.0
            counts[2], counts[3] = min(counts[2], position), max(counts[3], position)
            if self._kept(position):
                self.forces[index][message.step] = (message.force, message.head_height)
        elif topic == '/catenary/supports' and (self.keep is None or any(
                step == message.step and self._kept(position) for step, position in self._latest.values())):
            self.supports[message.step] = (np.asarray(message.position), np.asarray(message.uplift))

    def _kept(self, position: float) -> bool:
        return self.keep is None or self.keep[0] <= position <= self.keep[1]

    @property
    def pantographs(self) -> list[int]:
        return sorted(self.forces.keys() | self._answered.keys())

    @property
    def exchange_step(self) -> float | None:
        """Δtₓ (s) from the stamps (t_k = k·Δtₓ), None before step 1."""
        return self.last_stamp * 1e-9 / self.last_step if self.last_step else None

    def series(self, index: int, exchange_step: float) -> ForceSeries:
        """Pantograph ``index``'s series over the steps it answered whose wire state is recorded too (time
        in s from the step index); a recorder that joined a live run late (``ros2 bag record``) may hold one
        without the other at the start. With ``keep``: only the steps kept, with the whole run's separation
        ratio and positions."""
        forces = self.forces[index]
        steps = np.array(sorted(forces.keys() & self.wire[index].keys()), dtype=np.int64)
        wire = np.array([self.wire[index][k] for k in steps]).reshape(len(steps), 3)
        answers = np.array([forces[k] for k in steps]).reshape(len(steps), 2)
        positions, uplift = self.support_uplift(steps)
        counts = self._answered.get(index)
        return ForceSeries(
            time=steps * exchange_step, position=wire[:, 0], force=answers[:, 0], wire_height=wire[:, 1],
            wire_velocity=wire[:, 2], head_height=answers[:, 1], support_positions=positions,
            support_uplift=uplift, separated_ratio=None if counts is None else counts[1] / counts[0],
            covered=None if counts is None else (counts[2], counts[3]))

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


class _Batches:
    """What both bag writers' loops share: messages kept in ``_batch`` and sent on (``_send_batch``) between
    steps, or by ``write`` itself at MAX_BATCH."""

    _batch: list[Any]

    def hand_over(self) -> None:
        """Between steps: send the writer the batch once it holds BATCH messages (for the writer process its
        pickling and the pipe write, about 0.1 ms, then fall outside any step's round trip)."""
        if len(self._batch) >= BATCH:
            self._send_batch()

    def _send_batch(self) -> None:
        raise NotImplementedError


class BagRecorder(_Batches):
    """Writes messages to a rosbag2 MCAP directory from a background thread, so the loop never waits on I/O.

    The thread serialises and writes under the loop's interpreter lock: in a loop paced to the wall clock
    that costs deadlines (ProcessBagRecorder does not). ``close`` (also on error or interrupt, via the
    context manager) drains the queue and finalises the bag: it is always left closed and readable. If
    writing fails (a full disk), the writer stops there, the loop hears of it once (a RecordingError at its
    next ``write``; what it writes after that is dropped) and ``close`` makes the part written readable
    (``repair``) and raises a RecordingError saying what it holds (BagFile).
    """

    def __init__(self, directory: Path, custom_data: dict[str, str]):
        self.directory = Path(directory)
        self._bag = BagFile(self.directory, custom_data)
        self._batch: list[tuple[str, str, Any, int]] = []
        self._queue: queue.Queue[list[tuple[str, str, Any, int]] | None] = queue.Queue()
        self._reported = False
        self._closed = False
        self.count = 0
        self._thread = threading.Thread(target=self._drain, name='bag-writer', daemon=True)
        self._thread.start()

    def write(self, topic: str, msgtype: str, message: Any, stamp_ns: int) -> None:
        """Queue one message for writing (returns at once; handed to the writer thread in batches, since
        waking it per message costs the loop more than the writing itself). RecordingError, once, after
        writing failed; then the messages are dropped (the run is being stopped)."""
        if self._bag.error is not None:
            if not self._reported:
                self._reported = True
                raise RecordingError(self._bag.problem)
            return
        self._batch.append((topic, msgtype, message, stamp_ns))
        self.count += 1
        if len(self._batch) >= MAX_BATCH:
            self._send_batch()

    def _send_batch(self) -> None:
        self._queue.put(self._batch)
        self._batch = []

    def _drain(self) -> None:
        while (batch := self._queue.get()) is not None:
            for topic, msgtype, message, stamp in batch:
                if not self._bag.write(topic, msgtype, stamp, m.serialize(message, msgtype)):
                    break               # the storage failed: nothing more goes in (BagFile)

    def close(self) -> None:
        """Write everything queued and finalise the bag (BagFile.close); once."""
        if self._closed:
            return
        self._closed = True
        if self._thread.is_alive():
            self._queue.put(self._batch)
            self._batch = []
            self._queue.put(None)
            self._thread.join()
        self._bag.close()

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM}
"""Signals held while a frame goes to a bag writer process: those that stop a run (KeyboardInterrupt)."""


class BagWriterProcess:
    """A bag writer process (catenary_sim.bag_writer): it writes the bags of ProcessBagRecorders (a run's,
    every run's of a batch, the later runs' of this process: ``kept_bag_writer``), each under a key of its
    own, on another CPU than the loop. Frames from several threads are sent whole, one at a time.

    ``end`` closes its pipe and waits for it: it then finalises every bag still open (as when this process
    dies: its pipe closes all the same). One that never opened a bag is ended at once and leaves nothing
    behind.
    """

    PIPE_BYTES = 1 << 20
    """The pipe's capacity asked for (Linux's default limit for a process: 1 MiB; else its default 64 KiB)."""

    def __init__(self, cpus: set[int] | None = None):
        """Start it, on ``cpus`` where given."""
        self._process = subprocess.Popen([sys.executable, '-m', 'catenary_sim.bag_writer'], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, bufsize=0, start_new_session=True)
        with contextlib.suppress(OSError, AttributeError):    # a larger pipe where the platform allows it
            fcntl.fcntl(self._process.stdin.fileno(), fcntl.F_SETPIPE_SZ, self.PIPE_BYTES)
        if cpus:
            os.sched_setaffinity(self._process.pid, cpus)
        self._lock = threading.RLock()
        self._bags = 0
        self._received = b''
        self._statuses: dict[int, list[dict[str, Any]]] = defaultdict(list)
        self._ended = False

    @property
    def usable(self) -> bool:
        """Whether it still runs for this process (neither ended nor gone)."""
        return not self._ended and self._process.poll() is None

    def abandon(self) -> None:
        """In a fork of the process that started it: close this copy's ends of its pipes, and never use it
        (the writer then sees its pipe end when the process that started it ends it or dies)."""
        self._ended = True
        for stream in (self._process.stdin, self._process.stdout):
            with contextlib.suppress(OSError):
                stream.close()

    def place(self, cpus: set[int] | None) -> None:
        """Run it on ``cpus`` (a paced run's writer CPUs), or None: on every CPU this process may use."""
        with contextlib.suppress(OSError):
            os.sched_setaffinity(self._process.pid, cpus or os.sched_getaffinity(0))

    def open_bag(self, directory: Path, custom_data: dict[str, str]) -> int:
        """Ask for a bag in ``directory``; its key (its ``opened`` or ``failed`` status follows). The path goes
        absolute: a kept writer's working directory is the one this process had when it started it."""
        with self._lock:
            key = self._bags
            self._bags += 1
            self.send(('open', key, str(Path(directory).absolute()), custom_data))
        return key

    def send(self, payload: tuple[Any, ...], then: Callable[[], None] | None = None) -> None:
        """One frame (a pickled payload), and ``then()`` once it is written. Ctrl-C and SIGTERM are held while
        the frame is written (HELD_SIGNALS), so a frame is always whole: an interrupt comes before it (while it
        is pickled: nothing sent) or after it and ``then``. Until 0.12.0 one could cut a frame short, and the
        writer dropped it with its steps (once in a CI run). BrokenPipeError if the writer has gone."""
        data = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
        frame = memoryview(FRAME_LENGTH.pack(len(data)) + data)
        with self._lock:
            held = signal.pthread_sigmask(signal.SIG_BLOCK, HELD_SIGNALS)
            try:
                while frame:                      # a write to a pipe may take part of it
                    frame = frame[self._process.stdin.write(frame):]
                if then is not None:
                    then()
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, held)

    def status(self, key: int, block: bool) -> dict[str, Any] | None:
        """Bag ``key``'s next status line (a JSON object), or None: none yet (``block`` False), or the
        writer has ended. Those of other bags read on the way are kept for them."""
        with self._lock:
            waiting = self._statuses[key]
            while not waiting:
                line = self._line(block)
                if line is None:
                    return None
                status = json.loads(line)
                self._statuses[status['bag']].append(status)
            return waiting.pop(0)

    def _line(self, block: bool) -> bytes | None:
        stream = self._process.stdout
        while b'\n' not in self._received:
            if not block and not select.select([stream], [], [], 0)[0]:
                return None
            chunk = stream.read(4096)
            if not chunk:
                return None
            self._received += chunk
        line, self._received = self._received.split(b'\n', 1)
        return line

    def gone(self, directory: Path) -> str:
        """That the writer ended before it closed the bag in ``directory``, with its exit status."""
        return (f'{directory}: the bag writer process ended (exit status {self._process.poll()}) before it '
                f'closed the bag; catenary-sim repair {directory}')

    def end(self) -> None:
        """Close the pipe and wait for the writer to finalise its open bags and exit (their statuses kept);
        once. One that has opened no bag is killed (it holds nothing)."""
        if self._ended:
            return
        self._ended = True
        if not self._bags:
            self._process.kill()
        else:
            with contextlib.suppress(BrokenPipeError):
                self._process.stdin.close()
            while (line := self._line(block=True)) is not None:
                status = json.loads(line)
                self._statuses[status['bag']].append(status)
        self._process.wait()


_kept: BagWriterProcess | None = None
_kept_lock = threading.Lock()


def kept_bag_writer(cpus: set[int] | None = None) -> BagWriterProcess:
    """This process's bag writer process for its runs' bags, placed on ``cpus`` (a paced run's writer CPUs;
    None: every CPU this process may use). Started on first use, before that run's set-up and beside it (its
    interpreter and rosbags' import take about 0.35 s), and kept for the later runs: a sweep's worker, a
    node's or a script's later runs pay no start (each bag is closed at its run's end, under its own key). A
    new one if it has ended, or in a fork of the process that started it. Ended when this process exits, and
    by its pipe's end if it dies."""
    global _kept
    with _kept_lock:
        if _kept is None or not _kept.usable:
            _kept = BagWriterProcess(cpus)
            atexit.register(_kept.end)
        else:
            _kept.place(cpus)
        return _kept


def _forget_kept_writer() -> None:
    """In a forked child: the parent's kept writer abandoned (else the child's copy of its pipe would keep the
    writer waiting after the parent ended it), and a lock held by another thread at the fork made anew."""
    global _kept, _kept_lock
    _kept_lock = threading.Lock()
    if _kept is not None:
        _kept.abandon()
        _kept = None


os.register_at_fork(after_in_child=_forget_kept_writer)


class ProcessBagRecorder(_Batches):
    """Writes messages to a rosbag2 MCAP directory from a process of its own (BagWriterProcess), alone or
    with the other bags of a batch: the loop serialises each message (``messages.serialize``, 0.5-3 µs) and
    hands them over a pipe in batches; the writing (MCAP, the file system) runs on another CPU, without the
    loop's interpreter lock. That is what a loop paced to the wall clock needs: with the writer thread
    (BagRecorder) the EN window's paced run missed 7-27 % of its deadlines, without any recording 0.2-0.6 %
    (README, Real time), and on two CPUs it takes less of an unpaced run's loop than the thread does
    (PantoCat: 6 % of its CPU time against 16 %; README, Performance).

    Memory is bounded: the pipe holds at most BagWriterProcess.PIPE_BYTES; a writer that falls behind makes
    ``write`` wait. The writer process closes the bag when the pipe closes, also when this process is killed
    (SIGKILL): the bag is then closed and readable, only summary.json is missing. It ignores Ctrl-C and
    SIGTERM (it is in a session of its own) and ends when its pipe does. Errors as BagRecorder's: a
    failed write is reported once, at a ``write`` after the writer said so, and ``close`` raises the
    writer's RecordingError.
    """

    def __init__(self, directory: Path, custom_data: dict[str, str], cpus: set[int] | None = None,
                 process: BagWriterProcess | None = None):
        """Ask the writer (``process``, shared or kept, whose owner ends it; else one of its own started now
        on ``cpus``, where given, and ended at ``close``) for the bag and wait until it has opened it
        (RecordingError if it cannot)."""
        self.directory = Path(directory)
        self._batch: list[tuple[str, str, int, bytes]] = []
        self._problem: str | None = None
        self._reported = False
        self._closed = False
        self.count = 0
        self._own = process is None
        self._writer = BagWriterProcess(cpus) if process is None else process
        try:
            self._key = self._writer.open_bag(self.directory, custom_data)
            opened = self._writer.status(self._key, block=True)
        except BaseException:
            self._end_own()
            raise
        if opened is None or 'failed' in opened:
            self._end_own()
            raise RecordingError(self._ended(opened))

    def write(self, topic: str, msgtype: str, message: Any, stamp_ns: int) -> None:
        """Serialise one message and queue it (sent to the writer in batches: ``hand_over``). RecordingError,
        once, after the writer said a write failed; then the messages are dropped."""
        if self._problem is not None:
            if not self._reported:
                self._reported = True
                raise RecordingError(self._problem)
            return
        self._batch.append((topic, msgtype, stamp_ns, m.serialize(message, msgtype)))
        self.count += 1
        if len(self._batch) >= MAX_BATCH:
            self._send_batch()

    def _send_batch(self) -> None:
        self._flush()
        if (status := self._writer.status(self._key, block=False)) is not None and 'error' in status:
            self._problem = status['error']

    def close(self) -> None:
        """Send what is queued, ask the writer to close the bag and wait until it has finalised it (the
        writer's RecordingError if it could not); once."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(BrokenPipeError):
            self._flush()
            self._writer.send(('close', self._key))
        final = None
        while (status := self._writer.status(self._key, block=True)) is not None:
            final = status
            if 'closed' in status or 'failed' in status:
                break
        self._end_own()
        if final is None or 'closed' not in final:
            raise RecordingError(self._ended(final))

    def _flush(self) -> None:
        """Send the batch. It leaves the batch only once sent: an interrupt while it is pickled (most of a
        flush) leaves it whole for ``close`` to send (a CI run's SIGTERM there lost a batch, 24 steps), and
        none comes between its sending and its leaving (BagWriterProcess.send)."""
        if self._batch:
            try:
                self._writer.send(('write', self._key, self._batch), then=self._batch.clear)
            except BrokenPipeError:
                self._problem = self._problem or self._ended(None)
                self._batch.clear()

    def _end_own(self) -> None:
        if self._own:
            self._writer.end()

    def _ended(self, status: dict[str, Any] | None) -> str:
        """What the writer's last status says, or that it ended without one."""
        if status is not None and 'failed' in status:
            return status['failed']
        return self._writer.gone(self.directory)

    def __enter__(self) -> ProcessBagRecorder:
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

    def hand_over(self) -> None:
        """Nothing to hand over."""

    def close(self) -> None:
        """Nothing to finalise."""

    def __enter__(self) -> MessageCounter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


Recorder = BagRecorder | ProcessBagRecorder | MessageCounter

BAG_WRITERS = ('thread', 'process')
"""Where a bag is written: a thread of the run's process (BagRecorder) or a process of its own
(ProcessBagRecorder)."""


def open_recorder(directory: Path, custom_data: dict[str, str], bag: bool = True, writer: str = 'thread',
                  cpus: set[int] | None = None, process: BagWriterProcess | None = None) -> Recorder:
    """A recorder into ``directory`` with its ``writer`` (BAG_WRITERS; a process on ``cpus`` where given, or
    ``process``, started ahead), or with ``bag`` False a MessageCounter (the directory holds only what the run
    writes beside its bag)."""
    if not bag:
        return MessageCounter(directory)
    if writer == 'process':
        return ProcessBagRecorder(directory, custom_data, cpus, process)
    return BagRecorder(directory, custom_data)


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
