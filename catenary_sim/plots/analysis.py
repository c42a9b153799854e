"""Figures of recorded runs, one or several overlaid: contact force along the line (raw and 20 Hz), its
histogram and spectrum, the wire and head heights, and the uplift at the supports."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy import signal

from catenary_sim.analysis import Recording
from catenary_sim.plots import save_figure
from catenary_sim.statistics import low_pass


def _inside(position: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (position >= window[0]) & (position <= window[1])


def plot_recordings(recordings: list[Recording], window: tuple[float, float], folder: Path) -> list[Path]:
    """Four PNG files in ``folder``; every recording's pantographs overlaid, labelled bag/pantograph."""
    traces = [(f'{r.name}/{i}', r.series(i)) for r in recordings for i in r.collector.pantographs]
    force = plt.figure(figsize=(10, 9))
    along = force.add_subplot(3, 1, 1)
    histogram = force.add_subplot(3, 2, 3)
    spectrum = force.add_subplot(3, 2, 4)
    heights = force.add_subplot(3, 1, 3)
    for label, series in traces:
        rate = 1.0 / float(np.median(np.diff(series.time)))
        filtered = low_pass(series.force, rate)
        inside = _inside(series.position, window)
        line, = along.plot(series.position[inside], filtered[inside], label=f'{label} (20 Hz)')
        along.plot(series.position[inside], series.force[inside], lw=0.4, alpha=0.4, color=line.get_color())
        histogram.hist(filtered[inside], bins=40, histtype='step', color=line.get_color(), label=label)
        frequency, density = signal.welch(series.force[inside], fs=rate, nperseg=min(1024, int(inside.sum())))
        spectrum.semilogy(frequency, density, color=line.get_color(), lw=0.8)
        heights.plot(series.position[inside], series.wire_height[inside] * 1e3, color=line.get_color(),
                     label=f'{label} wire')
        heights.plot(series.position[inside], series.head_height[inside] * 1e3, '--', color=line.get_color(),
                     lw=0.8, label=f'{label} head')
    along.set(xlabel='position [m]', ylabel='contact force [N]', title='contact force (raw faint, 20 Hz bold)')
    histogram.set(xlabel='contact force, 20 Hz [N]', ylabel='samples')
    spectrum.set(xlabel='frequency [Hz]', ylabel='PSD of the raw force [N²/Hz]', xlim=(0, 100))
    heights.set(xlabel='position [m]', ylabel='height [mm]', title='contact wire under the pantograph, and head')
    for axis in (along, histogram, spectrum, heights):
        axis.grid(alpha=0.3)
    along.legend(fontsize=7)
    heights.legend(fontsize=7, ncol=2)
    paths = [save_figure(force, Path(folder) / 'contact_force.png')]

    figure, axis = plt.subplots(figsize=(10, 4))
    for recording in recordings:
        series = recording.series(recording.collector.pantographs[0])
        supports = _inside(series.support_positions, window)
        for k in np.flatnonzero(supports):
            axis.plot(series.time, series.support_uplift[:, k] * 1e3, lw=0.8,
                      label=f'{recording.name}: support at {series.support_positions[k]:g} m')
    axis.set(xlabel='time [s]', ylabel='uplift [mm]', title='contact-wire uplift at the steady arms in the window')
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)
    paths.append(save_figure(figure, Path(folder) / 'support_uplift.png'))
    return paths
