"""Mesh convergence of the contact-force statistics: element length 1, 0.5, 0.25 and 0.125 m per scenario.

Each case is a whole recorded run (central differences, the stable step of its mesh) in its own process; the
table gives Fm, σ, max, min and the uplift at the supports, each against the finest mesh, and marks the
coarsest mesh whose σ is within 0.5 % and max and min within 1 % of it (the shipped default's rule). An offline
study: the scenario's safety limits are off.

    python bench/mesh_convergence.py [--scenarios pantocat ...] [--lengths 1 0.5 0.25 0.125] [--workers 2]
    python bench/mesh_convergence.py --set model.rotary_inertia_scale=4    # any scenario field, for all
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import yaml

from catenary_sim.config import load_scenario, with_values
from catenary_sim.runner import run_in_process
from catenary_sim.simulation import RunSettings

SIGMA_TOLERANCE, EXTREMES_TOLERANCE = 0.005, 0.01
"""The default mesh's rule: σ within 0.5 %, max and min within 1 % of the finest mesh."""
STATISTICS = ('mean_N', 'std_N', 'max_N', 'min_N', 'max_uplift_mm')


def one(name: str, length: float, values: dict) -> dict:
    scenario = with_values(load_scenario(name), {**values, 'model.element_length': f'{length} m'},
                           f'{length} m elements')
    with tempfile.TemporaryDirectory() as folder:
        summary = run_in_process(scenario, RunSettings.from_scenario(scenario, safety_limits=False),
                                 Path(folder) / 'bag').summary
    return {'scenario': name, 'length': length, 'dofs': summary['dofs'],
            'time_step_s': summary['catenary_time_step_s'], 'wall_s': summary['wall_s'],
            **{k: summary['pantographs'][0][k] for k in STATISTICS}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenarios', nargs='+', default=['seed_tgv', 'pantocat', 'en50318_2002_like'])
    parser.add_argument('--lengths', nargs='+', type=float, default=[1.0, 0.5, 0.25, 0.125])
    parser.add_argument('--set', action='append', default=[], metavar='PATH=VALUE',
                        help='a scenario field for every run, e.g. model.rotary_inertia_scale=4')
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--one', help=argparse.SUPPRESS)
    args = parser.parse_args()
    values = {path: yaml.safe_load(value) for path, value in (item.split('=', 1) for item in args.set)}
    if args.one:
        name, length = args.one.rsplit(':', 1)
        print(json.dumps(one(name, float(length), values)))
        return

    def in_process(case: str) -> dict:
        extra = [flag for item in args.set for flag in ('--set', item)]
        output = subprocess.run([sys.executable, __file__, '--one', case, *extra], check=True,
                                capture_output=True, text=True).stdout
        return json.loads(output.strip().splitlines()[-1])

    lengths = sorted(args.lengths, reverse=True)
    cases = [f'{name}:{length!r}' for name in args.scenarios for length in lengths]
    with ThreadPoolExecutor(args.workers) as pool:
        results = list(pool.map(in_process, cases))
    print(f"mesh convergence{' with ' + ', '.join(args.set) if args.set else ''}; each statistic and its "
          'change against the finest mesh')
    print('| scenario | element [m] | DOFs | step [ms] | wall [s] | Fm [N] | σ [N] | max [N] | min [N] | '
          'uplift [mm] | within the rule |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    for name in args.scenarios:
        rows = [r for r in results if r['scenario'] == name]
        finest = rows[-1]

        def cell(row: dict, key: str) -> str:
            change = (row[key] - finest[key]) / abs(finest[key])
            return f'{row[key]:.2f}' if row is finest else f'{row[key]:.2f} ({change:+.2%})'

        for row in rows:
            inside = (abs(row['std_N'] / finest['std_N'] - 1) <= SIGMA_TOLERANCE
                      and all(abs(row[k] / finest[k] - 1) <= EXTREMES_TOLERANCE for k in ('max_N', 'min_N')))
            print(f"| {name} | {row['length']:g} | {row['dofs']} | {row['time_step_s'] * 1e3:.4g} | "
                  f"{row['wall_s']:.1f} | " + ' | '.join(cell(row, k) for k in STATISTICS) +
                  f" | {'yes' if inside else 'no'} |", flush=True)


if __name__ == '__main__':
    main()
