"""The launch file (where ROS 2's launch package imports) and a real SIGTERM to a running `catenary-sim run`."""
from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from catenary_sim.recording import read_bag

LAUNCH = Path(__file__).parents[1] / 'launch'


def _ros_launch_available() -> bool:
    try:
        from launch import LaunchDescription  # noqa: F401  (ROS 2's package, not this repository's folder)
    except ImportError:
        return False
    return True


@pytest.mark.skipif(not _ros_launch_available(),
                    reason='ROS 2 launch is not installed here (it comes with a sourced ROS 2 Jazzy)')
@pytest.mark.parametrize('name, entities', [('run.launch.py', 5), ('nodes.launch.py', 7), ('hil.launch.py', 12)])
def test_launch_files_describe_their_runs(name, entities):
    spec = importlib.util.spec_from_file_location(name.replace('.', '_'), LAUNCH / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert len(module.generate_launch_description().entities) == entities


def test_sigterm_leaves_a_closed_bag_and_an_incomplete_summary(tmp_path):
    out = tmp_path / 'run'
    process = subprocess.Popen([sys.executable, '-m', 'catenary_sim', 'run', 'pantocat', '--out', str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, 'PYTHONUNBUFFERED': '1'})
    deadline = time.monotonic() + 60
    while not out.exists() and time.monotonic() < deadline:
        time.sleep(0.1)  # the bag directory appears once set-up is done and the loop starts
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['complete'] is False and 'SIGTERM' in summary['reason']
    collector, _ = read_bag(out)
    # every step before the one interrupted is in the bag; that step's answer may be too (the signal can
    # land between its arrival and the catenary's advance)
    stopped = summary['stopped_at_step']
    assert stopped > 0 and stopped <= len(collector.series(0, 1e-3).force) <= stopped + 1
