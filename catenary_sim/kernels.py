"""Compiled kernels (numba): the explicit catenary sub-step as one pass over the DOFs, and the contact wire's
interpolation at moving points.

``explicit_substeps`` advances one or several runs of one catenary (the state as DOFs × runs arrays) over
one exchange step: for each sub-step the net force f + g(u, v) − K (u + βv) − αMv (M lumped, g the
slack-dropper correction, f the contact forces spread onto their DOFs with the interpolation weights of that
sub-step), the acceleration M⁻¹·net and the scheme's update, in place, with no allocation. One pass over the
DOFs does all of it row by row: the row's product K·w reads w = u + βv from the sub-step's start (kept in
one of two buffers while the other receives the new one), so updating u and v in the same pass is safe. The
numpy code of catenary_sim.steppers is the reference: the kernel performs the same floating-point operations
in the same order, so it gives the same numbers (tested).

K is held as ``BandedMatrix``: the catenary's stiffness couples each DOF with its neighbours along a wire
(offsets within ±(2k − 1), k DOFs per node) and, through droppers, steady arms and rigid ties, a few DOFs
far away. The band is stored row by row (a row's coefficients are contiguous), the few far entries as a
compressed row list split at the band. Summing, per row, the entries left of the band, the band in order and
the entries right of it is CSR's own order of a row with sorted columns, so the product equals scipy's to the
last bit.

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
STRING, BEAM = 0, 1
"""Element kinds of ``interpolate_wire``: linear (one DOF per node) and Hermite-cubic (displacement, rotation)."""


HALF_WIDTH = 3
"""The band's half-width: ±(2k − 1) for k = 2 DOFs per node (beams); a string's ±1 is padded with zeros.
A fixed width lets the compiler unroll a row's band and vectorise the pass across rows."""


@dataclass(frozen=True)
class BandedMatrix:
    """A square sparse matrix as a band of 2·HALF_WIDTH + 1 dense diagonals plus the entries outside it
    (N/m for K).

    ``band[d, i]`` = A[i, i + d − HALF_WIDTH] (zero where that lies outside the matrix or holds no entry);
    the entries outside the band as coordinate lists (rows, columns, values) left and right of it, sorted
    by row, then column."""

    band: NDArray[np.float64]
    left: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]
    right: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]

    @classmethod
    def from_sparse(cls, matrix: sp.spmatrix) -> BandedMatrix:
        csr = sp.csr_matrix(matrix)
        csr.sum_duplicates()
        csr.sort_indices()
        n = csr.shape[0]
        band = np.zeros((2 * HALF_WIDTH + 1, n))
        for d, offset in enumerate(range(-HALF_WIDTH, HALF_WIDTH + 1)):
            diagonal = csr.diagonal(offset)
            band[d, max(0, -offset):max(0, -offset) + len(diagonal)] = diagonal
        coo = csr.tocoo()                                       # CSR order: by row, then column
        rows, columns = coo.row.astype(np.int64), coo.col.astype(np.int64)
        outside = np.abs(columns - rows) > HALF_WIDTH
        rows, columns, values = rows[outside], columns[outside], coo.data[outside]
        is_left = columns < rows
        return cls(band, (rows[is_left], columns[is_left], values[is_left]),
                   (rows[~is_left], columns[~is_left], values[~is_left]))

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The kernels' arguments: band, then the left and the right entries' rows, columns, values."""
        return (self.band, *self.left, *self.right)


@numba.njit(cache=True, nogil=True, inline='always')
def _outside(rows, columns, values, x, pad, out):
    """out[row] += value · x[column] over the entries, in order; x padded with ``pad`` leading zeros."""
    for e in range(rows.shape[0]):
        out[rows[e]] += values[e] * x[pad + columns[e]]


@numba.njit(cache=True, nogil=True, inline='always')
def _banded_row(i, band, x, left, right):
    """Row i of A·x in CSR's order: the sum of the entries left of the band (``left[i]``), the band's seven
    diagonals in order (x padded with HALF_WIDTH zeros at each end: x[i + d] is entry i + d − HALF_WIDTH)
    and the sum of those right of it."""
    return ((((((((left[i] + band[0, i] * x[i]) + band[1, i] * x[i + 1]) + band[2, i] * x[i + 2])
               + band[3, i] * x[i + 3]) + band[4, i] * x[i + 4]) + band[5, i] * x[i + 5])
             + band[6, i] * x[i + 6]) + right[i])


@numba.njit(cache=True, nogil=True, inline='always')
def _acceleration(i, band, w, left, right, load, correction, damped, v, alpha_mass, inverse_mass):
    """DOF i's acceleration M⁻¹ (f − ((K w + αm v) + C_d v) + g) (m/s²), with w = u + βv, the load f, the
    discrete dampers' force C_d v (``damped``) and the springs' correction g (N)."""
    return (load[i] - ((_banded_row(i, band, w, left, right) + v[i] * alpha_mass[i]) + damped[i])
            + correction[i]) * inverse_mass[i]


@numba.njit(cache=True, nogil=True)
def banded_product(band, left_rows, left_columns, left_values, right_rows, right_columns, right_values, x, out):
    """out = A x for a BandedMatrix A and vectors x (runs × DOFs), each row summed in ascending column order."""
    runs, n = x.shape
    padded = np.zeros(n + 2 * HALF_WIDTH)
    left, right = np.zeros(n), np.zeros(n)
    for r in range(runs):
        padded[HALF_WIDTH:HALF_WIDTH + n] = x[r]
        left[:], right[:] = 0.0, 0.0
        _outside(left_rows, left_columns, left_values, padded, HALF_WIDTH, left)
        _outside(right_rows, right_columns, right_values, padded, HALF_WIDTH, right)
        for i in range(n):
            out[r, i] = _banded_row(i, band, padded, left, right)


@numba.njit(cache=True, nogil=True)
def explicit_substeps(scheme, dt, band, left_rows, left_columns, left_values, right_rows, right_columns,
                      right_values, beta, alpha_mass, inverse_mass, damper_pointers, damper_columns, damper_values,
                      upper, lower, spring_stiffness, spring_preload, spring_damping, point_dofs, point_weights,
                      forces, u, v, a, work, scratch):
    """Advance the runs' states (u, v, a) (m, m/s, m/s²; runs × DOFs) by ``point_dofs.shape[0]`` sub-steps
    of ``dt`` (s) of ``scheme``.

    K as a BandedMatrix (N/m); β (s); ``alpha_mass`` α·m and ``inverse_mass`` 1/m per DOF; discrete dampers
    C_d (N·s/m) as CSR arrays (pointers, columns, values; none: one zero pointer per row and one more); the
    tension-only springs (upper, lower DOFs, k N/m, P N, c N·s/m; none: empty arrays; a DOF belongs to at
    most one); ``point_dofs``/``point_weights`` (sub-steps × runs × points × weights): where and how each
    point's force ``forces[s, r, p]`` (N) acts in sub-step s. Scratch: ``work`` (2 × DOFs + 2·HALF_WIDTH;
    its padding zero) and ``scratch`` (5 × DOFs: the load, the springs' correction, the sums left and right
    of the band and the dampers' force; the first four zero on entry and on exit).
    """
    substeps, runs, points, width = point_dofs.shape
    n = u.shape[1]
    pad = HALF_WIDTH
    half = 0.5 * dt
    load, correction, left, right, damped = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    for r in range(runs):
        uu, vv, aa = u[r], v[r], a[r]
        for i in range(n):
            work[0, pad + i] = vv[i] * beta + uu[i]
        for s in range(substeps):
            source, target = work[s % 2], work[(s + 1) % 2]
            for p in range(points):
                for w in range(width):
                    load[point_dofs[s, r, p, w]] += point_weights[s, r, p, w] * forces[s, r, p]
            for k in range(upper.shape[0]):             # g: a slack spring's whole force removed
                top, bottom = upper[k], lower[k]
                force = (spring_preload[k] + spring_stiffness[k] * (uu[top] - uu[bottom])
                         + spring_damping[k] * (vv[top] - vv[bottom]))
                if force < 0.0:
                    correction[top] = force
                    correction[bottom] = -force
            _outside(left_rows, left_columns, left_values, source, pad, left)
            _outside(right_rows, right_columns, right_values, source, pad, right)
            for i in range(damper_pointers.shape[0] - 1 if damper_values.shape[0] else 0):
                total = 0.0                             # C_d v, each row in CSR order
                for e in range(damper_pointers[i], damper_pointers[i + 1]):
                    total += damper_values[e] * vv[damper_columns[e]]
                damped[i] = total
            # one pass over the DOFs: the acceleration, the scheme's update and the next w = u + βv
            if scheme == CENTRAL_DIFFERENCE:            # leapfrog: v̂_n → v_{n−1/2} → v_{n+1/2} → v̂_{n+1}
                for i in range(n):
                    acceleration = _acceleration(i, band, source, left, right, load, correction, damped, vv,
                                                 alpha_mass, inverse_mass)
                    velocity = vv[i] + aa[i] * -half
                    velocity = velocity + acceleration * dt
                    uu[i] = uu[i] + velocity * dt
                    vv[i] = velocity + acceleration * half
                    aa[i] = acceleration
                    target[pad + i] = vv[i] * beta + uu[i]
            elif scheme == FORWARD_EULER:
                for i in range(n):
                    acceleration = _acceleration(i, band, source, left, right, load, correction, damped, vv,
                                                 alpha_mass, inverse_mass)
                    uu[i] = uu[i] + dt * vv[i]
                    vv[i] = vv[i] + dt * acceleration
                    aa[i] = acceleration
                    target[pad + i] = vv[i] * beta + uu[i]
            else:
                for i in range(n):
                    acceleration = _acceleration(i, band, source, left, right, load, correction, damped, vv,
                                                 alpha_mass, inverse_mass)
                    vv[i] = vv[i] + dt * acceleration
                    uu[i] = uu[i] + dt * vv[i]
                    aa[i] = acceleration
                    target[pad + i] = vv[i] * beta + uu[i]
            for p in range(points):
                for w in range(width):
                    load[point_dofs[s, r, p, w]] = 0.0
            for k in range(upper.shape[0]):
                correction[upper[k]] = correction[lower[k]] = 0.0
            for e in range(left_rows.shape[0]):
                left[left_rows[e]] = 0.0
            for e in range(right_rows.shape[0]):
                right[right_rows[e]] = 0.0


@numba.njit(cache=True, nogil=True, inline='always')
def _functions(kind, xi, length, shape, slope):
    """An element's shape functions at local coordinate xi in [0, 1] of an element ``length`` (m) long, and
    their derivatives along the line (1/m; 1 for rotational DOFs), into ``shape`` and ``slope``."""
    if kind == STRING:
        shape[0], shape[1] = 1.0 - xi, xi
        slope[0], slope[1] = -1.0 / length, 1.0 / length
    else:
        xi2, xi3 = xi * xi, xi * xi * xi
        shape[0] = 1.0 - 3.0 * xi2 + 2.0 * xi3
        shape[1] = length * (xi - 2.0 * xi2 + xi3)
        shape[2] = 3.0 * xi2 - 2.0 * xi3
        shape[3] = length * (xi3 - xi2)
        slope[0] = (6.0 * xi2 - 6.0 * xi) / length
        slope[1] = 1.0 - 4.0 * xi + 3.0 * xi2
        slope[2] = (6.0 * xi - 6.0 * xi2) / length
        slope[3] = 3.0 * xi2 - 2.0 * xi


@numba.njit(cache=True, nogil=True)
def element_functions(kind, xi, length, width):
    """Shape functions and their derivatives (points × ``width``) at local coordinates xi of elements of the
    given lengths (m), one row per point."""
    shape, slope = np.empty((xi.shape[0], width)), np.empty((xi.shape[0], width))
    for j in range(xi.shape[0]):
        _functions(kind, xi[j], length[j], shape[j], slope[j])
    return shape, slope


@numba.njit(cache=True, nogil=True)
def interpolate_wire(kind, x, first_dofs, dofs_per_node, reduced_of_full, design, positions):
    """The wire's interpolation at ``positions`` (m): for each, the reduced DOFs of its element
    (``first_dofs`` + k·element in the full numbering, mapped by ``reduced_of_full``; a fixed DOF, −1 there,
    becomes DOF 0 with weight 0), the shape functions and their derivatives along the line (1/m; 1 for
    rotations), and the design height (m) and slope interpolated from ``design`` (per full DOF). Returns
    those five and the index of the first position off the mesh [x[0], x[-1]] (or NaN), −1 if none is."""
    count, width = positions.shape[0], first_dofs.shape[0]
    dofs, shape, slope = np.zeros((count, width), np.int64), np.zeros((count, width)), np.zeros((count, width))
    design_height, design_slope = np.zeros(count), np.zeros(count)
    last = x.shape[0] - 2
    for j in range(count):
        if not (x[0] <= positions[j] <= x[-1]):
            return dofs, shape, slope, design_height, design_slope, j
        element = min(np.searchsorted(x, positions[j], side='right') - 1, last)
        length = x[element + 1] - x[element]
        _functions(kind, (positions[j] - x[element]) / length, length, shape[j], slope[j])
        height, rise = 0.0, 0.0
        for w in range(width):
            full = first_dofs[w] + dofs_per_node * element
            height += shape[j, w] * design[full]
            rise += slope[j, w] * design[full]
            dofs[j, w] = reduced_of_full[full]
            if dofs[j, w] < 0:
                dofs[j, w] = 0
                shape[j, w] = 0.0
                slope[j, w] = 0.0
        design_height[j], design_slope[j] = height, rise
    return dofs, shape, slope, design_height, design_slope, -1


@numba.njit(cache=True, nogil=True)
def wire_motion(shape, slope, design_height, design_slope, displacement, velocity, speeds):
    """The wire's height (m) at points interpolated by ``shape`` from the displacements (m) of their DOFs
    (points × weights, as ``interpolate_wire`` gives them), and its rate (m/s) as each point moves on at its
    speed (m/s): Σ N v + speed · (design slope + Σ N′ u)."""
    count, width = shape.shape
    height, rate = np.zeros(count), np.zeros(count)
    for j in range(count):
        displaced, moving, turned = 0.0, 0.0, 0.0
        for w in range(width):
            displaced += shape[j, w] * displacement[j, w]
            moving += shape[j, w] * velocity[j, w]
            turned += slope[j, w] * displacement[j, w]
        height[j] = design_height[j] + displaced
        rate[j] = moving + speeds[j] * (design_slope[j] + turned)
    return height, rate
