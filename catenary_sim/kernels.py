"""Compiled sub-steps of the explicit schemes (numba): the whole catenary sub-step as one loop.

One call advances a run's catenary over one exchange step: for each sub-step, the net force
f + g(u, v) − K (u + βv) − αMv (M lumped, g the slack-dropper correction, f the contact forces spread onto
their DOFs with the interpolation weights given for that sub-step), the acceleration M⁻¹·net and the scheme's
update, in place, with no allocation. The numpy code of catenary_sim.steppers is the reference: the kernel
performs the same floating-point operations in the same order, so it gives the same numbers (tested).

K is held as ``BandedMatrix``: the catenary's stiffness couples each DOF with its neighbours along a wire
(offsets within ±(2k − 1), k DOFs per node) and, through droppers, steady arms and rigid ties, a few DOFs
far away. The band is stored as dense diagonals, whose products are contiguous, vectorisable loops with no
index gathers; the few far entries as short coordinate lists before and after it. Summing, row by row, the
entries left of the band, the band's diagonals in order and the entries right of it is CSR's own order of a
row with sorted columns, so the product equals scipy's to the last bit.

Compiled on first use and cached on disk (``cache=True``), so a sweep or a node start after the first pays no
compilation (measured in bench/bench_speed.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

CENTRAL_DIFFERENCE, FORWARD_EULER, SYMPLECTIC_EULER = 0, 1, 2
SCHEME_CODES = {'central-difference': CENTRAL_DIFFERENCE, 'euler': FORWARD_EULER,
                'symplectic-euler': SYMPLECTIC_EULER}


@dataclass(frozen=True)
class BandedMatrix:
    """A square sparse matrix as a band of dense diagonals plus the entries outside it (N/m for K).

    ``band[d, i]`` = A[i, i + offsets[d]] (zero where that lies outside the matrix); ``left`` and ``right``
    hold the entries left and right of the band as (rows, columns, values), sorted by row, then column."""

    offsets: NDArray[np.int64]
    band: NDArray[np.float64]
    left: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]
    right: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]

    @classmethod
    def from_sparse(cls, matrix: sp.spmatrix) -> BandedMatrix:
        """``matrix`` split into its band, the offsets 0, ±1, ... up to the last that holds an entry in at
        least a tenth of the rows, and the rest."""
        csr = sp.csr_matrix(matrix)
        csr.sum_duplicates()
        csr.sort_indices()
        n = csr.shape[0]
        coo = csr.tocoo()
        distance = np.abs(coo.col.astype(np.int64) - coo.row)
        counts = np.bincount(distance, minlength=2)
        half_width = 0
        while half_width + 1 < len(counts) and counts[half_width + 1] >= 0.1 * n:
            half_width += 1
        offsets = np.arange(-half_width, half_width + 1)
        band = np.zeros((len(offsets), n))
        for d, offset in enumerate(offsets):
            diagonal = csr.diagonal(offset)
            band[d, max(0, -offset):max(0, -offset) + len(diagonal)] = diagonal
        outside = distance > half_width
        order = np.lexsort((coo.col[outside], coo.row[outside]))
        rows, cols, values = (coo.row[outside][order].astype(np.int64), coo.col[outside][order].astype(np.int64),
                              coo.data[outside][order])
        is_left = cols < rows
        return cls(offsets, band, (rows[is_left], cols[is_left], values[is_left]),
                   (rows[~is_left], cols[~is_left], values[~is_left]))

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The kernels' arguments: offsets, band, then the left and the right entries' rows, columns, values."""
        return (self.offsets, self.band, *self.left, *self.right)


@numba.njit(cache=True, nogil=True)
def _product(offsets, band, left_rows, left_cols, left_values, right_rows, right_cols, right_values, x, out):
    """out = A x for a BandedMatrix A, each row summed in ascending column order."""
    n = x.shape[0]
    for i in range(n):
        out[i] = 0.0
    for e in range(left_rows.shape[0]):
        out[left_rows[e]] += left_values[e] * x[left_cols[e]]
    for d in range(offsets.shape[0]):
        offset = offsets[d]
        first, stop = max(0, -offset), min(n, n - offset)
        # slices starting at 0 let the compiler see contiguous, non-overlapping runs and vectorise them
        target, coefficients, source = out[first:stop], band[d, first:stop], x[first + offset:stop + offset]
        for i in range(target.shape[0]):
            target[i] += coefficients[i] * source[i]
    for e in range(right_rows.shape[0]):
        out[right_rows[e]] += right_values[e] * x[right_cols[e]]


@numba.njit(cache=True, nogil=True)
def explicit_substeps(scheme, dt, offsets, band, left_rows, left_cols, left_values, right_rows, right_cols,
                      right_values, beta, alpha_mass, inverse_mass, upper, lower, spring_stiffness,
                      spring_preload, spring_damping, point_dofs, point_weights, forces, u, v, a, work, net, load):
    """Advance (u, v, a) (m, m/s, m/s²) by ``point_dofs.shape[0]`` sub-steps of ``dt`` (s) of ``scheme``.

    K as a BandedMatrix (N/m); β (s); ``alpha_mass`` α·m and ``inverse_mass`` 1/m per DOF; the tension-only
    springs (upper, lower DOFs, k N/m, P N, c N·s/m; none: empty arrays); ``point_dofs``/``point_weights``
    (sub-steps × points × weights): where and how each point's force ``forces[s, p]`` (N) acts in sub-step s.
    ``work``, ``net`` and ``load`` are scratch vectors of the DOFs' size, ``load`` all zero on entry and on
    exit.
    """
    substeps, points, width = point_dofs.shape
    n = u.shape[0]
    half = 0.5 * dt
    for s in range(substeps):
        for p in range(points):
            for w in range(width):
                load[point_dofs[s, p, w]] += point_weights[s, p, w] * forces[s, p]
        for i in range(n):
            work[i] = v[i] * beta + u[i]
        _product(offsets, band, left_rows, left_cols, left_values, right_rows, right_cols, right_values, work,
                 net)
        for i in range(n):                              # net = f − (K (βv + u) + αm v)
            net[i] = load[i] - (net[i] + v[i] * alpha_mass[i])
        for k in range(upper.shape[0]):                 # + g: a slack spring's whole force removed
            top, bottom = upper[k], lower[k]
            force = (spring_preload[k] + spring_stiffness[k] * (u[top] - u[bottom])
                     + spring_damping[k] * (v[top] - v[bottom]))
            if force < 0.0:
                net[top] += force
                net[bottom] -= force
        for p in range(points):
            for w in range(width):
                load[point_dofs[s, p, w]] = 0.0
        if scheme == CENTRAL_DIFFERENCE:                # leapfrog: v̂_n → v_{n−1/2} → v_{n+1/2} → v̂_{n+1}
            for i in range(n):
                acceleration = net[i] * inverse_mass[i]
                velocity = v[i] + a[i] * -half
                velocity = velocity + acceleration * dt
                u[i] = u[i] + velocity * dt
                v[i] = velocity + acceleration * half
                a[i] = acceleration
        elif scheme == FORWARD_EULER:
            for i in range(n):
                acceleration = net[i] * inverse_mass[i]
                u[i] = u[i] + dt * v[i]
                v[i] = v[i] + dt * acceleration
                a[i] = acceleration
        else:
            for i in range(n):
                acceleration = net[i] * inverse_mass[i]
                v[i] = v[i] + dt * acceleration
                u[i] = u[i] + dt * v[i]
                a[i] = acceleration
