"""Paced runs: deadline misses, the loop's latency and the catenary's compute time, and --max-misses."""
from __future__ import annotations

import json

from catenary_sim.cli import main


def test_too_many_deadline_misses_stop_a_paced_run_with_a_safe_hold(tmp_path, capsys):
    # A 0.1 ms exchange step: each step's Python alone (messages, the pantograph, the recorder) takes longer
    # on any machine, so every step misses; past --max-misses 5 the run stops with a safe hold naming it,
    # its bag closed and its summary incomplete.
    out = tmp_path / 'paced'
    code = main(['run', 'seed_tgv', '--real-time', '--exchange-step', '0.0001', '--max-misses', '5',
                 '--out', str(out)])
    assert code != 0
    summary = json.loads((out / 'summary.json').read_text())
    assert not summary['complete'] and summary['stopped_at_step'] <= 7
    assert summary['safe_hold'].startswith('6 deadline misses by step')
    assert '--max-misses 5' in summary['safe_hold']
    timing = summary['loop_timing']
    assert timing['deadline_misses'] == 6 and timing['max_misses'] == 5
    assert 0 < timing['compute_p50_ms'] <= timing['compute_p99_ms'] <= timing['compute_max_ms']
    assert timing['latency_p99_ms'] <= timing['latency_p999_ms'] <= timing['latency_max_ms']


def test_max_misses_without_real_time_is_refused(tmp_path, capsys):
    assert main(['run', 'seed_tgv', '--max-misses', '3', '--out', str(tmp_path / 'x')]) == 2
    error = capsys.readouterr().err
    assert '--max-misses: got 3; it limits the deadline misses of a paced run, so it needs --real-time' in error
