"""Speed of the catenary: compiled sub-steps against the numpy reference, set-up, whole runs, compilation.

For each shipped scenario (central differences, the shipped mesh, 1 ms exchange step) it prints:
- µs per catenary sub-step with the compiled kernel and with the numpy reference, their ratio, and ns per
  DOF-step (a sub-step's time over the number of DOFs), best of several repeats;
- set-up time (model, form finding, stable step, static start) as a run reports it;
- the whole run's wall time recorded to a bag (lock-stepped in-process nodes, ``catenary-sim run``) and
  without a recorder (the monolithic exchange loop), the recorder's share, and the real-time factor;
- the first-call compilation of the kernel in a fresh process with an empty cache, and the cached load.
Each measurement runs in a fresh process.

    python bench/bench_speed.py [--scenarios pantocat ...]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from catenary_sim.config import load_scenario
from catenary_sim.dynamics import CatenaryDynamics
from catenary_sim.model import build_model
from catenary_sim.runner import run_in_process
from catenary_sim.simulation import CatenarySide, RunSettings, exchange, make_pantographs

REPEATS = 7
EXCHANGES = 200


def substep_cost(name: str, compiled: bool) -> dict:
    """µs per sub-step, best of REPEATS blocks of EXCHANGES exchange steps under one moving pantograph."""
    scenario = load_scenario(name)
    model = build_model(scenario)
    speed = scenario.train.speed
    dynamics = CatenaryDynamics(model, 'central-difference', 1e-3, speed, compiled=compiled)
    start = scenario.line.span_length
    force = np.array([scenario.pantograph.static_uplift(speed)])
    dynamics.start(np.array([start]), force)
    dynamics.advance(np.array([start]), force)                    # compiles or loads the kernel
    best, step = np.inf, 0
    for _ in range(REPEATS):
        began = time.perf_counter()
        for _ in range(EXCHANGES):
            step += 1
            dynamics.advance(np.array([start + speed * step * 1e-3]), force)
        best = min(best, (time.perf_counter() - began) / (EXCHANGES * dynamics.substeps))
    return {'us': best * 1e6, 'dofs': model.n_dofs, 'substeps': dynamics.substeps}


def whole_run(name: str, record: bool) -> dict:
    scenario = load_scenario(name)
    settings = RunSettings.from_scenario(scenario)
    began = time.perf_counter()
    if record:
        with tempfile.TemporaryDirectory() as folder:
            summary = run_in_process(scenario, settings, Path(folder) / 'bag').summary
        return {'wall_s': time.perf_counter() - began, 'setup_s': summary['setup_s'],
                'simulated_s': summary['simulated_s'], 'steps': summary['exchange_steps']}
    side = CatenarySide(build_model(scenario), settings)
    pantographs = make_pantographs(scenario, settings)
    setup = time.perf_counter() - began
    for step in range(side.steps):
        exchange(side, pantographs, step)
    return {'wall_s': time.perf_counter() - began, 'setup_s': setup, 'simulated_s': side.steps * 1e-3,
            'steps': side.steps}


def compilation() -> dict:
    """Seconds to the first compiled sub-step with an empty cache, and with the cache just written."""
    code = ('import time, numpy as np; t = time.perf_counter(); '
            'from catenary_sim.kernels import explicit_substeps, _product; import catenary_sim.steppers; '
            'from catenary_sim.config import load_scenario; from catenary_sim.model import build_model; '
            'from catenary_sim.dynamics import CatenaryDynamics; imported = time.perf_counter() - t; '
            'd = CatenaryDynamics(build_model(load_scenario("seed_tgv")), "central-difference", 1e-3, 60.0); '
            'd.start(np.array([70.0]), np.array([50.0])); t = time.perf_counter(); '
            'd.advance(np.array([70.0]), np.array([50.0])); print(imported, time.perf_counter() - t)')
    with tempfile.TemporaryDirectory() as cache:
        environment = {**os.environ, 'NUMBA_CACHE_DIR': cache}
        times = [subprocess.run([sys.executable, '-c', code], env=environment, check=True, capture_output=True,
                                text=True).stdout.split() for _ in range(2)]
    return {'import_s': float(times[1][0]), 'first_call_empty_cache_s': float(times[0][1]),
            'first_call_cached_s': float(times[1][1])}


def measure(what: str, name: str) -> dict:
    return {'kernel': lambda: substep_cost(name, True), 'reference': lambda: substep_cost(name, False),
            'recorded': lambda: whole_run(name, True), 'bare': lambda: whole_run(name, False),
            'compilation': compilation}[what]()


def fresh(what: str, name: str = '') -> dict:
    output = subprocess.run([sys.executable, __file__, '--one', what, name], check=True, capture_output=True,
                            text=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenarios', nargs='+', default=['seed_tgv', 'pantocat', 'en50318_2002_like'])
    parser.add_argument('--one', nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(measure(*args.one)))
        return
    c = fresh('compilation')
    print(f"kernel compilation: {c['first_call_empty_cache_s']:.2f} s with an empty cache, "
          f"{c['first_call_cached_s'] * 1e3:.1f} ms from the cache (imports {c['import_s']:.2f} s)")
    print('| scenario | DOFs | sub-steps / ms | kernel [µs/sub-step] | reference [µs] | ratio | ns per DOF-step | '
          'set-up [s] | run + bag [s] | run, no recorder [s] | recorder share | real-time factor |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    for name in args.scenarios:
        kernel, reference = fresh('kernel', name), fresh('reference', name)
        recorded, bare = fresh('recorded', name), fresh('bare', name)
        share = (recorded['wall_s'] - recorded['setup_s']) / (bare['wall_s'] - bare['setup_s']) - 1
        factor = recorded['simulated_s'] / (recorded['wall_s'] - recorded['setup_s'])
        print(f"| {name} | {kernel['dofs']} | {kernel['substeps']} | {kernel['us']:.1f} | {reference['us']:.1f} | "
              f"{reference['us'] / kernel['us']:.1f} | {kernel['us'] * 1e3 / kernel['dofs']:.2f} | "
              f"{recorded['setup_s']:.2f} | {recorded['wall_s']:.2f} | {bare['wall_s']:.2f} | {share:+.0%} | "
              f"{factor:.2f} |", flush=True)


if __name__ == '__main__':
    main()
