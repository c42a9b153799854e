"""The mesh along the line and the numbering of its degrees of freedom.

Both wires share one row of nodes, with a node at every support and every dropper, so that droppers,
steady arms and supports join nodes of the two wires at the same position x (m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.int64]
Array = NDArray[np.float64]

MESSENGER, CONTACT = 0, 1
"""Wire indices in the full DOF numbering: the messenger wire's DOFs come first, then the contact wire's."""


@dataclass(frozen=True)
class Mesh:
    """Nodes along the line (positions x in m) and where the supports and droppers are."""

    x: Array
    support_nodes: IntArray
    """Node of every span boundary, 0 … spans (the first and last are the line's anchors)."""
    dropper_nodes: IntArray
    """Node of every dropper along the line, in order."""
    cut_ends: bool = False
    """The mesh is a window cut out of a longer line (catenary_sim.window): its ends are supports like the
    others, where the line goes on, not anchors."""

    @property
    def interior_supports(self) -> IntArray:
        """Nodes of the supports between spans (not the anchors at the line's ends)."""
        return self.support_nodes[1:-1]

    @property
    def equipped_supports(self) -> IntArray:
        """Nodes of the supports that carry steady arms and messenger supports: the interior ones, and on a
        window's cut ends those at the ends too."""
        return self.support_nodes if self.cut_ends else self.interior_supports

    @property
    def anchors(self) -> IntArray:
        """Nodes of the two ends of the line."""
        return self.support_nodes[[0, -1]]


def build_mesh(span_length: float, spans: int, dropper_positions: tuple[float, ...],
               element_length: float, cut_ends: bool = False) -> Mesh:
    """Nodes at every support and dropper, each interval between them split into equal elements no longer
    than ``element_length`` (all lengths in m). Every span is meshed alike (the same nodes relative to its
    first support)."""
    in_span = np.concatenate([[0.0], dropper_positions])
    key_points = np.concatenate([k * span_length + in_span for k in range(spans)] + [[spans * span_length]])
    pieces = [np.linspace(a, b, max(1, math.ceil((b - a) / element_length - 1e-9)) + 1)[:-1]
              for a, b in zip(key_points[:-1], key_points[1:])]
    x = np.concatenate(pieces + [key_points[-1:]])
    key_nodes = np.searchsorted(x, key_points)
    per_span = len(dropper_positions) + 1
    support_nodes = key_nodes[::per_span]
    dropper_nodes = np.delete(key_nodes, np.arange(0, len(key_nodes), per_span))
    return Mesh(x=x, support_nodes=support_nodes, dropper_nodes=dropper_nodes, cut_ends=cut_ends)


@dataclass(frozen=True)
class DofNumbering:
    """Index of each DOF: node by node, ``dofs_per_node`` components (0: vertical displacement, 1: rotation)."""

    nodes: int
    dofs_per_node: int

    @property
    def per_wire(self) -> int:
        return self.nodes * self.dofs_per_node

    @property
    def size(self) -> int:
        """Number of DOFs of both wires."""
        return 2 * self.per_wire

    def local(self, nodes: IntArray | int, component: int = 0) -> IntArray:
        """Index within one wire's DOFs."""
        return np.asarray(nodes) * self.dofs_per_node + component

    def __call__(self, wire: int, nodes: IntArray | int, component: int = 0) -> IntArray:
        """Index among both wires' DOFs."""
        return wire * self.per_wire + self.local(nodes, component)
