"""The catenary in time: the FE model advanced by a stepper, loaded by contact forces at moving points.

One exchange step Δtₓ at a time (the lock-step of DESIGN §4): the contact forces of the step are held over
it while the contact points move on at the train speed, the catenary sub-stepping with its own stable Δt.
Tension-only droppers act through the nonlinear force g(u, u̇) (catenary_sim.steppers.TensionOnlySprings):
zero while a dropper is in tension (P + k B u ≥ 0: P the preload, k the stiffness, B u the elongation), and
the removal of its whole force once slack, the elastic part and its share β·k of the Rayleigh damping.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from catenary_sim.mesh import CONTACT, Array, IntArray
from catenary_sim.modal import Modes, compute_modes
from catenary_sim.model import CatenaryModel
from catenary_sim.statics import StaticSolver
from catenary_sim.steppers import (EXPLICIT, SecondOrderSystem, StepError, TensionOnlySprings, make_stepper,
                                   stable_step)

DEFAULT_MODAL_FMAX = 100.0
"""Hz: the modal scheme keeps every mode below this by default."""
STABILITY_MARGIN = 0.9
"""Fraction of the stable step an explicit scheme uses when the catenary step is chosen automatically."""


def exchange_step_ns(exchange_step: float) -> int:
    """Δtₓ in whole nanoseconds (time stamps are exact integers k·Δtₓ); refuses a step that is not."""
    nanoseconds = round(exchange_step * 1e9)
    if nanoseconds <= 0 or abs(nanoseconds - exchange_step * 1e9) > 1e-6:
        raise StepError(f'exchange step: got {exchange_step!r} s; expected a positive whole number of '
                        'nanoseconds')
    return nanoseconds


def slack_droppers(model: CatenaryModel) -> TensionOnlySprings | None:
    """The model's tension-only droppers on the reduced DOFs (None if there are none), each with its share
    β·k (N·s/m) of the stiffness-proportional damping, which it loses with its stiffness when slack."""
    springs = model.droppers
    if not model.scenario.droppers.tension_only or len(springs.lower) == 0:
        return None
    reduced = ContactPoints.reduced_index(model)
    return TensionOnlySprings(
        elongation=(springs.elongation_operator(model.dofs.size) @ model.transform).tocsr(),
        upper=reduced[springs.upper], lower=reduced[springs.lower],
        stiffness=springs.stiffness, preload=springs.preload,
        damping=model.scenario.damping.rayleigh_beta * springs.stiffness)


@dataclass(frozen=True)
class WireState:
    """The contact wire at the contact points: height above its support level (m) and its rate of change
    at the moving points (m/s)."""

    height: Array
    velocity: Array


@dataclass(frozen=True)
class WirePoint:
    """The contact wire's interpolation at one point: reduced DOFs, their shape-function weights and the
    weights' derivatives along the line (1/m), the design height (m) and design slope there."""

    dofs: IntArray
    shape: Array
    slope: Array
    design_height: float
    design_slope: float


class ContactPoints:
    """Maps a point on the contact wire to reduced DOFs and shape-function weights: the same interpolation
    as CatenaryModel.contact_wire_operator, evaluated for one point at a time without building a matrix."""

    def __init__(self, model: CatenaryModel):
        self.model = model
        k = model.element.dofs_per_node
        self._x = model.mesh.x
        self._nodes = list(model.mesh.x)
        self._local = model.dofs(CONTACT, 0) + np.arange(2 * k)
        self._k = k
        self.reduced_of_full = self.reduced_index(model)
        self._design = model.form.heights

    @staticmethod
    def reduced_index(model: CatenaryModel) -> IntArray:
        """For each full DOF its reduced DOF (T has one 1 per row), or −1 where the DOF is fixed."""
        reduced = np.full(model.dofs.size, -1)
        rows, cols = model.transform.nonzero()
        reduced[rows] = cols
        return reduced

    def weights(self, position: float) -> tuple[IntArray, Array, float]:
        """Reduced DOFs, weights, and the design height (m) of the contact wire at ``position`` (m)."""
        xi, length, full, reduced, keep = self._locate(position)
        shape = self.model.element.shape(xi, length)[0]
        return reduced[keep], shape[keep], float(shape @ self._design[full])

    def point(self, position: float) -> WirePoint:
        """The interpolation of the contact wire at ``position`` (m), with its derivative along the line."""
        xi, length, full, reduced, keep = self._locate(position)
        shape = self.model.element.shape(xi, length)[0]
        slope = self.model.element.slope(xi, length)[0]
        return WirePoint(reduced[keep], shape[keep], slope[keep], float(shape @ self._design[full]),
                         float(slope @ self._design[full]))

    def _locate(self, position: float) -> tuple[Array, Array, IntArray, IntArray, Array]:
        """For the element holding ``position`` (m): the local coordinate and length (m) as 1-arrays, its
        full DOFs, their reduced ones and which of those are free."""
        x = self._x
        if not x[0] <= position <= x[-1]:
            raise ValueError(f'contact point: got x = {position:g} m; it must lie on the line, '
                             f'{x[0]:g} m ≤ x ≤ {x[-1]:g} m')
        element = min(bisect.bisect_right(self._nodes, position) - 1, len(x) - 2)
        length = x[element + 1] - x[element]
        full = self._local + self._k * element
        reduced = self.reduced_of_full[full]
        return np.array([(position - x[element]) / length]), np.array([length]), full, reduced, reduced >= 0


class CatenaryDynamics:
    """The catenary advanced one exchange step at a time under contact forces at moving points."""

    def __init__(self, model: CatenaryModel, scheme: str, exchange_step: float, speed: float,
                 time_step: float | None = None, modal_fmax: float = DEFAULT_MODAL_FMAX, linear: bool = False,
                 modes: Modes | None = None):
        """``modal_fmax`` (Hz): the modes the modal scheme keeps, unless ``modes`` are given (of this model's
        K and M); ``linear``: droppers never slacken."""
        self.model = model
        self.speed = speed
        self.exchange_step = exchange_step
        damping = model.scenario.damping
        # The modal scheme never applies the slack correction (it is linear); it only watches for it.
        watch_only = scheme == 'modal'
        self.system = SecondOrderSystem(model.mass, model.stiffness, damping.rayleigh_alpha, damping.rayleigh_beta,
                                        nonlinear=None if linear and not watch_only else slack_droppers(model))
        self.stable_step = stable_step(self.system, scheme) if scheme in EXPLICIT else math.inf
        if time_step is None:
            limit = min(exchange_step, STABILITY_MARGIN * self.stable_step)
            self.substeps = math.ceil(exchange_step / limit - 1e-9)
        elif not time_step > 0:
            raise StepError(f'catenary time step: got {time_step} s; expected a step > 0 s')
        else:
            self.substeps = round(exchange_step / time_step)
            if self.substeps < 1 or abs(self.substeps * time_step - exchange_step) > 1e-12 * exchange_step:
                raise StepError(f'catenary time step: got {time_step} s; it must divide the exchange step '
                                f'{exchange_step} s into whole sub-steps')
        self.time_step = exchange_step / self.substeps
        if scheme == 'modal' and modes is None:
            modes = compute_modes(model.stiffness, model.mass, fmax=modal_fmax)
        self.stepper = make_stepper(scheme, self.system, self.time_step,
                                    modes=None if modes is None else (modes.omega, modes.shapes))
        self.points = ContactPoints(model)
        self._force = np.zeros(model.n_dofs)

    def start(self, positions: Array, forces: Array) -> None:
        """Start at rest in the static deflection under ``forces`` (N) at ``positions`` (m)."""
        operator = self.model.contact_wire_operator(positions)
        load = operator.T @ np.asarray(forces, dtype=float)
        u, _ = StaticSolver(self.model).solve(load)
        self._set_force(positions, forces)
        self.stepper.start(u[:, 0], np.zeros(self.model.n_dofs), self._force)
        self._clear_force()

    @property
    def time(self) -> float:
        """Simulation time (s) of the current state."""
        return self.stepper.state.step * self.time_step

    def wire_state(self, positions: Array) -> WireState:
        """Height (m) of the contact wire at the contact points ``positions`` (m) now, and its rate (m/s) as
        the points move on at the train's speed V: the wire's vertical velocity there plus V times its slope
        (the total derivative d/dt w(x + V t, t), what a head on the wire, or an actuator standing in for
        it, moves at)."""
        heights, rates = [], []
        for position in positions:
            point = self.points.point(position)
            displacement = self.stepper.displacement(point.dofs)
            heights.append(point.design_height + point.shape @ displacement)
            slope = point.design_slope + point.slope @ displacement
            rates.append(point.shape @ self.stepper.velocity(point.dofs) + self.speed * slope)
        return WireState(np.array(heights), np.array(rates))

    def advance(self, positions: Array, forces: Array) -> None:
        """One exchange step: the contact forces (N) held while the points move on from ``positions`` (m).

        In each sub-step the force acts at the point's position at the middle of the sub-step (midpoint
        rule), which keeps the moving load second order in the time step.
        """
        for substep in range(self.substeps):
            self._set_force(positions + self.speed * (substep + 0.5) * self.time_step, forces)
            self.stepper.advance(self._force)
            self._clear_force()

    def contact_wire_displacement(self, nodes: IntArray) -> Array:
        """Current vertical displacement (m) of contact-wire nodes from the design geometry."""
        reduced = self.points.reduced_of_full[self.model.dofs(CONTACT, nodes)]
        displacement = self.stepper.displacement(np.maximum(reduced, 0))
        displacement[reduced < 0] = 0.0
        return displacement

    def _set_force(self, positions: Array, forces: Array) -> None:
        self._touched = []
        for position, force in zip(positions, forces):
            dofs, weights, _ = self.points.weights(float(position))
            np.add.at(self._force, dofs, weights * force)
            self._touched.append(dofs)

    def _clear_force(self) -> None:
        for dofs in self._touched:
            self._force[dofs] = 0.0


def moving_force_uplift(model: CatenaryModel, scheme: str, force: float, speed: float, start: float,
                        end: float, step: float, time_step: float | None = None, modes: Modes | None = None
                        ) -> tuple[Array, Array]:
    """Uplift (m) of the linear catenary under a constant upward force (N) moving at ``speed`` (m/s) from
    ``start`` to ``end`` (m), read under the force every ``step`` (s); returns positions (m) and uplift.

    Droppers do not slacken (a linear model, as modal superposition needs): the direct and modal
    integrations of paper Fig. 9 are compared on this."""
    dynamics = CatenaryDynamics(model, scheme, step, speed, time_step=time_step, linear=True, modes=modes)
    points = ContactPoints(model)
    dynamics.start(np.array([start]), np.array([force]))
    positions = start + speed * step * np.arange(math.ceil((end - start) / (speed * step)))
    uplift = np.empty(len(positions))
    for k, position in enumerate(positions):
        here = np.array([position])
        uplift[k] = dynamics.wire_state(here).height[0] - points.weights(position)[2]
        dynamics.advance(here, np.array([force]))
    return positions, uplift


@dataclass(frozen=True)
class ModalComparison:
    """Uplift under a moving force by direct integration and by modal superposition with several numbers of
    modes (paper Fig. 9)."""

    positions: Array
    """m"""
    direct: Array
    """m, central differences"""
    modal: dict[int, Array]
    """number of modes → uplift (m)"""
    highest_frequency: dict[int, float]
    """number of modes → frequency (Hz) of the highest mode kept"""

    def error(self, count: int) -> float:
        """max |modal − direct| / max |direct| with ``count`` modes."""
        return float(np.abs(self.modal[count] - self.direct).max() / np.abs(self.direct).max())


def compare_modal_with_direct(model: CatenaryModel, modes: Modes, counts: list[int], force: float, speed: float,
                              start: float, end: float, step: float = 2.5e-4, direct_substeps: int = 8
                              ) -> ModalComparison:
    """Run the moving-force response directly (central differences, ``direct_substeps`` sub-steps per
    ``step``, so that its own time error is negligible) and by modal superposition (exact per step)."""
    positions, direct = moving_force_uplift(model, 'central-difference', force, speed, start, end, step,
                                            time_step=step / direct_substeps)
    modal = {count: moving_force_uplift(model, 'modal', force, speed, start, end, step,
                                        modes=modes.truncated(count))[1] for count in counts}
    return ModalComparison(positions, direct, modal,
                           {count: float(modes.frequencies[count - 1]) for count in counts})
