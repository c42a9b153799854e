"""Figures of recorded runs, one or several overlaid: contact force along the line (raw and 20 Hz), its
histogram and spectrum, the wire and head heights, and the uplift at the supports.

Every recording is drawn over its own analysis window. Where the windows differ (runs of other lines or
spans), the positions are drawn from each window's start, which the axis and the legends say."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy import signal

from catenary_sim.analysis import Recording
from catenary_sim.plots import save_figure
from catenary_sim.statistics import low_pass

Window = tuple[float, float]
"""An analysis window: start and end, m."""


def _inside(position: np.ndarray, window: Window) -> np.ndarray:
    return (position >= window[0]) & (position <= window[1])


def support_kind(recording: Recording) -> str:
    """What holds the contact wire at a support in the recording's scenario: 'steady arm' if the scenario
    has steady arms, else 'support' (also for a bag that carries no scenario)."""
    scenario = recording.scenario
    return 'steady arm' if scenario is not None and scenario.steady_arms is not None else 'support'


def plot_recordings(recordings: list[Recording], windows: list[Window], folder: Path) -> list[Path]:
    """Two PNG files in ``folder``; every recording's pantographs overlaid, labelled bag/pantograph, each
    recording over its own window (``windows[i]`` of ``recordings[i]``, m)."""
    aligned = len(set(windows)) > 1
    force = plt.figure(figsize=(10, 9))
    along = force.add_subplot(3, 1, 1)
    histogram = force.add_subplot(3, 2, 3)
    spectrum = force.add_subplot(3, 2, 4)
    heights = force.add_subplot(3, 1, 3)
    for recording, window in zip(recordings, windows):
        origin = window[0] if aligned else 0.0
        for index in recording.collector.pantographs:
            series = recording.series(index)
            label = f'{recording.name}/{index}' + (f' ({window[0]:g}–{window[1]:g} m)' if aligned else '')
            rate = 1.0 / float(np.median(np.diff(series.time)))
            filtered = low_pass(series.force, rate)
            inside = _inside(series.position, window)
            position = series.position[inside] - origin
            line, = along.plot(position, filtered[inside], label=f'{label} (20 Hz)')
            colour = line.get_color()
            along.plot(position, series.force[inside], lw=0.4, alpha=0.4, color=colour)
            histogram.hist(filtered[inside], bins=40, histtype='step', color=colour, label=label)
            frequency, density = signal.welch(series.force[inside], fs=rate,
                                              nperseg=min(1024, int(inside.sum())))
            spectrum.semilogy(frequency, density, color=colour, lw=0.8)
            heights.plot(position, series.wire_height[inside] * 1e3, color=colour, label=f'{label} wire')
            heights.plot(position, series.head_height[inside] * 1e3, '--', color=colour, lw=0.8,
                         label=f'{label} head')
    position_label = ("position from the start of each bag's analysis window [m]" if aligned
                      else 'position [m]')
    along.set(xlabel=position_label, ylabel='contact force [N]', title='contact force (raw faint, 20 Hz bold)')
    histogram.set(xlabel='contact force, 20 Hz [N]', ylabel='samples')
    spectrum.set(xlabel='frequency [Hz]', ylabel='PSD of the raw force [N²/Hz]', xlim=(0, 100))
    heights.set(xlabel=position_label, ylabel='height [mm]', title='contact wire under the pantograph, and head')
    for axis in (along, histogram, spectrum, heights):
        axis.grid(alpha=0.3)
    along.legend(fontsize=7)
    heights.legend(fontsize=7, ncol=2)
    paths = [save_figure(force, Path(folder) / 'contact_force.png')]

    figure, axis = plt.subplots(figsize=(10, 4))
    kinds: set[str] = set()
    for recording, window in zip(recordings, windows):
        series = recording.series(recording.collector.pantographs[0])
        kind = support_kind(recording)
        kinds.add(kind)
        for k in np.flatnonzero(_inside(series.support_positions, window)):
            axis.plot(series.time, series.support_uplift[:, k] * 1e3, lw=0.8,
                      label=f'{recording.name}: {kind} at {series.support_positions[k]:g} m')
    held = ' / '.join(f'{kind}s' for kind in sorted(kinds, reverse=True))
    where = "each bag's analysis window" if aligned else 'the analysis window'
    axis.set(xlabel='time [s]', ylabel='uplift [mm]', title=f'contact-wire uplift at the {held} in {where}')
    axis.grid(alpha=0.3)
    if axis.lines:
        axis.legend(fontsize=7)
    else:                                   # a window shorter than a span may hold no support
        axis.text(0.5, 0.5, f'no support inside {where}', transform=axis.transAxes, ha='center')
    paths.append(save_figure(figure, Path(folder) / 'support_uplift.png'))
    return paths
