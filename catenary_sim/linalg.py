"""Sparse factorisation of the symmetric positive-definite matrices of the model (K, M + Δt/2 C + Δt²/4 K)."""
from __future__ import annotations

import scipy.sparse as sp
import scipy.sparse.linalg as spla


def factorise_spd(matrix: sp.spmatrix) -> spla.SuperLU:
    """SuperLU of a symmetric positive-definite matrix: symmetric ordering, diagonal pivots only.

    Partial pivoting is never needed for such a matrix, and left to itself SuperLU may pivot off the
    diagonal and fill in catastrophically (measured on pantocat's Newmark matrix at Δt = 1 ms: 27 M
    non-zeros and 105 ms a solve, against 0.19 M and 0.8 ms with this setting).
    """
    return spla.splu(sp.csc_matrix(matrix), permc_spec='MMD_AT_PLUS_A', diag_pivot_thresh=0.0,
                     options={'SymmetricMode': True})
