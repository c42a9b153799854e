"""The bag writer process of a run (recording.ProcessBagRecorder): ``python -m catenary_sim.bag_writer DIR``.

It reads frames from stdin (recording.FRAME_LENGTH: the bag's custom data, then batches of serialised
messages), writes them to the rosbag2 directory DIR (recording.BagFile) and reports on stdout, a JSON object
per line: ``opened``, then ``error`` once if a write failed (the rest is read and dropped), and at the end
``closed`` or ``failed`` (the RecordingError of the bag's closing, the part written repaired). When stdin
ends (the run closed it, or the run's process died) it closes the bag and exits. Ctrl-C and SIGTERM are
ignored: the run ends it by closing the pipe, so the bag is finalised whatever stops the run.
"""
from __future__ import annotations

import contextlib
import json
import pickle
import signal
import sys
from pathlib import Path
from typing import Any, BinaryIO

from catenary_sim.recording import FRAME_LENGTH, BagFile, RecordingError


def read_frame(stream: BinaryIO) -> Any | None:
    """The next frame's payload, or None at the end of the stream (a frame cut short by a writer that died
    is dropped)."""
    header = stream.read(FRAME_LENGTH.size)
    if len(header) < FRAME_LENGTH.size:
        return None
    length, = FRAME_LENGTH.unpack(header)
    data = stream.read(length)
    return pickle.loads(data) if len(data) == length else None


def report(status: dict[str, Any]) -> None:
    """A status line for the run (none if the run has gone: the bag is closed all the same)."""
    with contextlib.suppress(OSError):
        sys.stdout.write(json.dumps(status) + '\n')
        sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.SIG_IGN)
    directory, = sys.argv[1:] if argv is None else argv
    frames = sys.stdin.buffer
    custom_data = read_frame(frames)
    if custom_data is None:                  # the run ended before it asked for a bag
        return 1
    try:
        bag = BagFile(Path(directory), custom_data)
    except RecordingError as error:
        report({'failed': str(error)})
        return 1
    report({'opened': True})
    while (batch := read_frame(frames)) is not None:
        if bag.error is None and not all(bag.write(*message) for message in batch):
            report({'error': bag.problem})   # once: later batches are read and dropped
    try:
        bag.close()
    except RecordingError as error:
        report({'failed': str(error)})
        return 1
    report({'closed': True})
    return 0


if __name__ == '__main__':
    sys.exit(main())
