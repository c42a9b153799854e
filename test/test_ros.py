"""What a ROS 2 user does with the project, on a real ROS 2 Jazzy (marked ros: CI's ROS step runs them with
--require-ros in the colcon workspace of this checkout; elsewhere they skip with the reason).

Every process is started as a ROS 2 user starts it (colcon, ros2 run, ros2 launch, ros2 bag, plain rclpy
nodes written here), on a domain of its own, with the loopback-only Cyclone configuration of the sourced
ROS 2 (CYCLONEDDS_URI).
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import dds_domain

from catenary_sim.config import with_values
from catenary_sim.recording import read_bag
from catenary_sim.runner import run_in_process
from catenary_sim.simulation import RunSettings

pytestmark = pytest.mark.ros

REPOSITORY = Path(__file__).resolve().parents[1]
MESSAGES = ['Uplift', 'ContactForce', 'CatenaryState', 'LockstepStatus', 'SafeHold']
EXECUTABLES = ['catenary-sim', 'catenary_node', 'pantograph_node', 'rig_emulator_node']


class Processes:
    """The processes a test starts on its domain; whatever still runs at the end is killed."""

    def __init__(self, domain: int, directory: Path):
        self.domain = domain
        self.directory = directory
        self.environment = {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1'}
        self.started: list[subprocess.Popen] = []

    def start(self, *command: str, name: str) -> subprocess.Popen:
        """Start ``command``, its output in ``name``.out / .err under the test's directory."""
        process = subprocess.Popen(list(command), env=self.environment, cwd=self.directory, text=True,
                                   stdout=(self.directory / f'{name}.out').open('w'),
                                   stderr=(self.directory / f'{name}.err').open('w'), start_new_session=True)
        self.started.append(process)
        return process

    def output(self, name: str) -> str:
        return (self.directory / f'{name}.out').read_text() + (self.directory / f'{name}.err').read_text()

    def ros2(self, *arguments: str, timeout: float = 60) -> str:
        """A ``ros2`` command to its end; its stdout (a failure shows its stderr)."""
        done = subprocess.run(['ros2', *arguments], env=self.environment, cwd=self.directory, text=True,
                              capture_output=True, timeout=timeout)
        assert done.returncode == 0, f'ros2 {" ".join(arguments)}: {done.stderr}'
        return done.stdout

    def wait_for_output(self, name: str, text: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.output(name):
            assert time.monotonic() < deadline, f'{name} did not print {text!r} within {timeout:g} s: ' \
                                                f'{self.output(name)[-2000:]}'
            time.sleep(0.1)

    def kill_all(self) -> None:
        for process in self.started:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


@pytest.fixture
def ros_on(tmp_path):
    """``ros_on(offset)``: a ``Processes`` on this run's DDS domain ``offset`` (conftest.dds_domain)."""
    made: list[Processes] = []

    def make(offset: int) -> Processes:
        made.append(Processes(dds_domain(offset), tmp_path))
        return made[-1]

    yield make
    for processes in made:
        processes.kill_all()


def _forces(directory: Path, index: int = 0) -> np.ndarray:
    collector, _ = read_bag(directory)
    return collector.series(index, 1e-3).force


def _in_process(scenario_name: str, directory: Path, changes: dict | None = None, **settings) -> Path:
    """The bag of the same run in one process (the reference every transport must equal)."""
    from catenary_sim.config import load_scenario
    scenario = load_scenario(scenario_name)
    if changes:
        scenario = with_values(scenario, changes, 'test')
    return run_in_process(scenario, RunSettings.from_scenario(scenario, **settings), directory).directory


# --- building and installing ---------------------------------------------------------------------------------

def test_colcon_builds_both_packages_and_ros2_finds_them(ros_on, tmp_path):
    ros = ros_on(0)
    # A ROS 2 user's workspace: the repository in src/, both packages named (colcon does not look inside one
    # package for another), a plain (copying) install: the executables where `ros2 run` looks
    workspace = tmp_path / 'ws'
    (workspace / 'src').mkdir(parents=True)
    (workspace / 'src' / 'catenary_sim').symlink_to(REPOSITORY)
    subprocess.run([sys.executable, '-m', 'colcon', 'build', '--base-paths', 'src/catenary_sim',
                    'src/catenary_sim/msg_defs', '--event-handlers', 'console_cohesion-'],
                   cwd=workspace, env=ros.environment, check=True, capture_output=True, timeout=600)
    installed = workspace / 'install' / 'catenary_sim' / 'lib' / 'catenary_sim'
    assert sorted(p.name for p in installed.iterdir()) == sorted(EXECUTABLES)
    assert all(os.access(installed / name, os.X_OK) for name in EXECUTABLES)
    sourced = f'source {workspace}/install/setup.bash && '

    def shell(command: str) -> str:
        done = subprocess.run(['bash', '-c', sourced + command], env=ros.environment, text=True,
                              capture_output=True, timeout=120)
        assert done.returncode == 0, done.stderr
        return done.stdout

    assert all(f'catenary_sim {name}' in shell('ros2 pkg executables catenary_sim') for name in EXECUTABLES)
    for name in MESSAGES:          # every field of each definition, as ROS 2 shows the built interface
        shown = shell(f'ros2 interface show catenary_msgs/msg/{name}')
        fields = [line.split('#')[0].strip() for line in (REPOSITORY / 'msg_defs' / 'msg' / f'{name}.msg')
                  .read_text().splitlines()]
        assert [field for field in fields if field and field not in shown] == []


def test_pip_puts_the_scripts_in_the_environment_bin(tmp_path):
    # Debian's Python and pip (23.0.1), as a ROS 2 user's venv: an editable install's console scripts land in
    # the venv's bin/ (setup.cfg's lib/catenary_sim is colcon's), so `.venv/bin/catenary-sim` runs
    environment = tmp_path / 'venv'
    subprocess.run(['/usr/bin/python3', '-m', 'venv', '--system-site-packages', str(environment)], check=True)
    subprocess.run([str(environment / 'bin' / 'pip'), 'install', '-q', '--no-deps', '--no-build-isolation', '-e',
                    str(REPOSITORY)], check=True, capture_output=True, timeout=300)
    assert all((environment / 'bin' / name).is_file() for name in EXECUTABLES)
    assert not (environment / 'lib' / 'catenary_sim').exists()


# --- the nodes under ros2 run ----------------------------------------------------------------------------------

SIM_TIME_LISTENER = textwrap.dedent('''
    # A plain rclpy node with use_sim_time: reads its clock until it shows 2 s (or a minute has passed), then
    # prints the last reading (ns) and how often the clock went back.
    import time
    import rclpy
    from rclpy.parameter import Parameter
    rclpy.init()
    node = rclpy.create_node('sim_time_listener', parameter_overrides=[Parameter('use_sim_time', value=True)])
    readings, deadline = [0], time.monotonic() + 60
    while readings[-1] < 2e9 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        readings.append(node.get_clock().now().nanoseconds)
    print(readings[-1], sum(b < a for a, b in zip(readings, readings[1:])), flush=True)
''')


def test_ros2_run_nodes_lockstep_and_show_in_the_graph(ros_on, tmp_path):
    ros = ros_on(1)
    # seed_tgv on 12 spans paced at 1 kHz: about 11 s of run, the time to look at it with the ros2 tools
    parameters = ['-p', 'scenario:=seed_tgv', '-p', 'spans:=12', '-p', 'real_time:=true']
    catenary = ros.start('ros2', 'run', 'catenary_sim', 'catenary_node', '--ros-args', *parameters,
                         '-p', f'out:={tmp_path / "run"}', name='catenary')
    # before the pantograph comes, the catenary waits for it (the start-up timeout): its node and parameters
    deadline = time.monotonic() + 30
    while '/catenary_node' not in ros.ros2('node', 'list', '--no-daemon'):
        assert time.monotonic() < deadline, 'catenary_node did not appear in ros2 node list'
    parameter_names = ros.ros2('param', 'list', '/catenary_node', '--no-daemon').split()
    assert {'scenario', 'speed', 'pantographs', 'spans', 'real_time', 'out', 'timeout'} <= set(parameter_names)
    assert 'seed_tgv' in ros.ros2('param', 'get', '/catenary_node', 'scenario', '--no-daemon')
    topics = ros.ros2('topic', 'list', '-t', '--no-daemon')
    for topic, kind in (('/clock', 'rosgraph_msgs/msg/Clock'), ('/pantograph_0/uplift', 'catenary_msgs/msg/Uplift'),
                        ('/catenary/supports', 'catenary_msgs/msg/CatenaryState'),
                        ('/catenary/lockstep', 'catenary_msgs/msg/LockstepStatus')):
        assert f'{topic} [{kind}]' in topics
    listener_script = tmp_path / 'sim_time_listener.py'
    listener_script.write_text(SIM_TIME_LISTENER)
    listener = ros.start(sys.executable, str(listener_script), name='listener')
    # the pantograph with flags only (no --ros-args): its node is still /pantograph_0/pantograph_node
    pantograph = ros.start('ros2', 'run', 'catenary_sim', 'pantograph_node', '--scenario', 'seed_tgv',
                           '--spans', '12', '--index', '0', name='pantograph')
    ros.wait_for_output('catenary', 'step 1', 60)
    assert '/pantograph_0/pantograph_node' in ros.ros2('node', 'list', '--no-daemon')
    rates = subprocess.run(['timeout', '-s', 'INT', '5', 'ros2', 'topic', 'hz', '/clock'], env=ros.environment,
                           text=True, capture_output=True).stdout
    measured = [float(rate) for rate in re.findall(r'average rate: ([\d.]+)', rates)]
    # paced at 1 kHz: the exchanges come at 1 kHz, behind by any misses (their count is in the summary).
    # The bound below is loose because ros2 topic hz, a Python subscriber keeping the last 10, falls behind on
    # a loaded 2-core machine running three other ROS processes; as fast as possible the run would go at
    # about 500 steps/s over rclpy here, and the bound above catches pacing that runs ahead.
    assert measured and 200 < measured[-1] < 1100, rates
    assert catenary.wait(timeout=120) == 0, ros.output('catenary')
    assert pantograph.wait(timeout=30) == 0, ros.output('pantograph')
    assert listener.wait(timeout=30) == 0, ros.output('listener')
    # the use_sim_time node read our /clock: sim time (since the run's start, not the wall's 1.7e9 s), never
    # going back, past 2 s and within the run (12 spans of 63 m at 250 km/h: 10.9 s)
    last_ns, backwards = map(int, ros.output('listener').split()[:2])
    assert 2e9 <= last_ns <= 11e9 and backwards == 0
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['complete'] and summary['loop_timing']['paced']
    # over rclpy as in one process, bit for bit
    reference = _in_process('seed_tgv', tmp_path / 'reference', {'line.spans': 12})
    assert np.array_equal(_forces(tmp_path / 'run'), _forces(reference))


@pytest.mark.parametrize('catenary_transport, pantograph_transport', [('ros', 'dds'), ('dds', 'ros')])
def test_rclpy_and_plain_dds_nodes_lockstep_together(ros_on, tmp_path, catenary_transport, pantograph_transport):
    ros = ros_on(2)
    # one node over rclpy, the other over the PyPI Cyclone DDS binding: the same wire conventions
    nodes = [sys.executable, '-m', 'catenary_sim.nodes']
    common = ['--scenario', 'seed_tgv', '--domain', str(ros.domain)]
    pantograph = ros.start(*nodes, 'pantograph', *common, '--transport', pantograph_transport, name='pantograph')
    catenary = ros.start(*nodes, 'catenary', *common, '--transport', catenary_transport, '--out',
                         str(tmp_path / 'mixed'), name='catenary')
    assert catenary.wait(timeout=120) == 0, ros.output('catenary')
    assert pantograph.wait(timeout=30) == 0, ros.output('pantograph')
    assert np.array_equal(_forces(tmp_path / 'mixed'), _forces(_in_process('seed_tgv', tmp_path / 'reference')))


# --- ros2 launch -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize('launch_file, arguments', [
    ('nodes.launch.py', ['pantographs:=2', 'spacing:=40.0']),
    ('hil.launch.py', []),
    ('run.launch.py', [])])
def test_ros2_launch_runs_to_the_end(ros_on, tmp_path, launch_file, arguments):
    ros = ros_on(3)
    # seed_tgv at its own speed (250 km/h: a launch file that defaulted to 320 km/h ended in a safe hold)
    out = tmp_path / 'launched'
    launch = ros.start('ros2', 'launch', 'catenary_sim', launch_file, 'scenario:=seed_tgv', f'out:={out}',
                       *arguments, name='launch')
    assert launch.wait(timeout=180) == 0, ros.output('launch')
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['complete'] and summary['speed_kmh'] == pytest.approx(250.0)
    pantographs = 2 if 'pantographs:=2' in arguments else 1
    assert len(summary['pantographs']) == pantographs
    settings = {'pantographs': 2, 'spacing': 40.0} if pantographs == 2 else {}
    reference = _in_process('seed_tgv', tmp_path / 'reference', **settings)
    for index in range(pantographs):      # every node over rclpy (or the HIL relay to its emulated rig) as in
        assert np.array_equal(_forces(out, index), _forces(reference, index))     # one process, bit for bit


def test_ros2_launch_fails_when_a_node_fails(ros_on, tmp_path):
    ros = ros_on(4)
    # the catenary node refuses an --out that exists (exit 2): the launch says so and exits 1, its pantograph
    # node stopped with it
    out = tmp_path / 'exists'
    out.mkdir()
    launch = ros.start('ros2', 'launch', 'catenary_sim', 'nodes.launch.py', 'scenario:=seed_tgv', f'out:={out}',
                       name='launch')
    assert launch.wait(timeout=120) == 1
    assert 'catenary_node-1 exited with status 2' in ros.output('launch')
