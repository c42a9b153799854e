"""Figures of the statics: the paper's Fig. 1 (uplift under a static force) and Fig. 2 (stiffness)."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from catenary_sim.mesh import CONTACT, MESSENGER, Array
from catenary_sim.model import CatenaryModel
from catenary_sim.plots import save_figure
from catenary_sim.statics import ElasticityProfile


def plot_statics(model: CatenaryModel, profile: ElasticityProfile, deflection: Array, path: Path) -> Path:
    """Three panels over one span: uplift at the point of the force and the wire's deflected shape with the
    force at mid-span (Fig. 1); stiffness along the span (Fig. 2); the design geometry with the droppers.

    ``deflection`` is the contact wire's nodal displacement (m) with the force at the middle position.
    """
    scenario = model.scenario
    start = profile.positions[0]
    x = model.mesh.x
    in_span = (x >= start) & (x <= profile.positions[-1])
    droppers = start + np.asarray(scenario.droppers.positions_in_span)
    figure, (uplift_axis, stiffness_axis, geometry_axis) = plt.subplots(3, 1, figsize=(9, 10), sharex=True)

    uplift_axis.plot(profile.positions - start, profile.uplift * 1e3, lw=2,
                     label='uplift at the point of the force')
    uplift_axis.plot(x[in_span] - start, deflection[in_span] * 1e3, '--',
                     label='contact wire, force at mid-span')
    uplift_axis.set_ylabel('uplift [mm]')
    uplift_axis.set_title(f'{scenario.name}: static uplift under P0 = {profile.force:.1f} N '
                          f'(paper Fig. 1), u = {profile.uniformity:.3f}')
    uplift_axis.legend(loc='lower center')

    stiffness_axis.plot(profile.positions - start, profile.stiffness, lw=2, color='C2')
    stiffness_axis.set_ylabel('stiffness [N/m]')
    stiffness_axis.set_title('static stiffness at the contact point (paper Fig. 2)')

    heights = model.form.heights
    messenger = model.vertical(MESSENGER, heights)
    contact = model.vertical(CONTACT, heights)
    geometry_axis.plot(x[in_span] - start, messenger[in_span], label='messenger wire')
    geometry_axis.plot(x[in_span] - start, contact[in_span], label='contact wire')
    for i, xd in enumerate(np.searchsorted(x, droppers)):
        geometry_axis.plot([x[xd] - start] * 2, [contact[xd], messenger[xd]], 'k-', lw=0.8,
                           label='droppers' if i == 0 else None)
    geometry_axis.set_ylabel('height [m]')
    geometry_axis.set_xlabel('position in span [m]')
    geometry_axis.set_title(f'design geometry under gravity (contact-wire presag '
                            f'{scenario.line.contact_wire_presag * 1e3:.0f} mm)')
    geometry_axis.legend(loc='center right')

    for axis in (uplift_axis, stiffness_axis, geometry_axis):
        for xd in droppers:
            axis.axvline(xd - start, color='0.8', lw=0.6, zorder=0)
        axis.grid(alpha=0.3)
    return save_figure(figure, path)
