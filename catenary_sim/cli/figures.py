"""``catenary-sim figures``: the paper's Fig. 7 and Fig. 8 as PNG files, from runs recorded to bags."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from catenary_sim.cli.run import execute
from catenary_sim.config import load_scenario
from catenary_sim.plots.dynamics import plot_contact_run, plot_scheme_comparison
from catenary_sim.recording import read_bag
from catenary_sim.simulation import RunSettings
from catenary_sim.units import KMH

FIGURES = ('fig7', 'fig8')


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'figures', help="reproduce the paper's Fig. 7 and Fig. 8 as PNG",
        description="Fig. 7: seed_tgv, wire and pantograph displacement and contact force along the line. "
                    "Fig. 8: seed_tgv_50m (L = 50 m, a train of 7 pantographs), the wire under the 7th "
                    "pantograph with explicit Euler against central differences. Each figure is drawn from "
                    "the bags of its runs, kept beside it.")
    parser.add_argument('--only', choices=FIGURES, action='append', help='draw only this figure (repeatable)')
    parser.add_argument('--out', type=Path, default=Path('out/figures'), metavar='DIR',
                        help='folder for the PNG files and the runs (default: out/figures)')
    parser.set_defaults(run=run)


def _recorded_series(name: str, stepper: str, out: Path, pantograph: int):
    scenario = load_scenario(name)
    settings = RunSettings.from_scenario(scenario, stepper=stepper)
    directory = out / f'{name}-{stepper}'
    if directory.exists():
        summary = directory / 'summary.json'
        if not summary.is_file() or not json.loads(summary.read_text()).get('complete'):
            raise FileExistsError(f'{directory} holds an incomplete run; remove it to run it again')
    elif not execute(scenario, settings, directory).summary['complete']:
        raise KeyboardInterrupt
    collector, _ = read_bag(directory)
    return scenario, settings, collector.series(pantograph, settings.exchange_step)


def fig7(out: Path) -> Path:
    scenario, settings, series = _recorded_series('seed_tgv', 'central-difference', out, 0)
    title = f'seed_tgv at {settings.speed / KMH:.0f} km/h, central differences'
    return plot_contact_run(series, scenario.pantograph.static_uplift(settings.speed),
                            scenario.line.analysis_window, title, out / 'fig7.png')


def fig8(out: Path) -> Path:
    scenario = load_scenario('seed_tgv_50m')
    last = scenario.train.pantographs - 1
    _, settings, central = _recorded_series('seed_tgv_50m', 'central-difference', out, last)
    _, _, euler = _recorded_series('seed_tgv_50m', 'euler', out, last)
    title = (f'seed_tgv_50m at {settings.speed / KMH:.0f} km/h: contact wire under pantograph {last + 1} '
             f'of {last + 1}')
    return plot_scheme_comparison(central, euler, ('central differences', 'explicit Euler'),
                                  scenario.line.analysis_window, title, out / 'fig8.png')


def run(args: argparse.Namespace) -> int:
    draw = {'fig7': fig7, 'fig8': fig8}
    for name in args.only or FIGURES:
        print(f'wrote {draw[name](args.out)}')
    return 0
