"""The controller's one update path, shared by the ROS node and the headless runner.

``ControllerCore.update(t, q, qdot)`` samples the reference, evaluates the nominal model terms
and steps the law with the time since the previous update, so a lockstep ROS run and a headless
run of the same scenario compute the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Generic, Protocol, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains, GainsError, make_gains
from fftsm_controller.params import parse_c_hat0
from fftsm_controller.trajectory import Reference, Trajectory, parse_trajectory

if TYPE_CHECKING:  # (for type checking only; a scenario's validation builds the law anyway)
    from fftsm_controller.law.control import LawOutput

Vector = NDArray[np.float64]


class Law(Protocol):
    """What the core needs of a control law (the NFSMS law, the comparison laws and plug-ins:
    :class:`fftsm_controller.law.plugins.ControlLaw`)."""

    @property
    def gains(self) -> object:
        """The law's gains record, of its own type (the setter refuses, with LawError, an
        object that is not a record the law takes)."""
        ...

    @gains.setter
    def gains(self, gains: object) -> None: ...

    def step(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
             H0: NDArray[np.float64], C0qdot: Vector, dt: float) -> LawOutput:
        """One control step: the torques (N*m) for the state ``q`` (rad), ``qdot`` (rad/s),
        the reference and its derivatives, the nominal terms ``H0`` (kg*m^2) and ``C0qdot``
        (N*m) of eq. (21), after ``dt`` (s) since the last step (eqs. (20)-(24) for the
        proposed law)."""
        ...

    def reset(self) -> None:
        """Back to the law's initial internal state (the adaptive estimates of eq. (24) for
        the proposed law)."""
        ...


class NominalTerms(Protocol):
    """The nominal model the core evaluates at each state (:mod:`fftsm_controller.nominal`)."""

    def terms(self, q: Vector, qdot: Vector) -> tuple[NDArray[np.float64], Vector]:
        """``(H0, C0 qdot)`` at ``q`` (rad), ``qdot`` (rad/s): the reduced inertia (kg*m^2)
        and the Coriolis and centrifugal torques (N*m) of eq. (21)."""
        ...


#: The core's nominal model type (:class:`~fftsm_controller.nominal.NominalModel` in the node
#: and the headless runners, whose callers read its joints and Pinocchio model too).
_Nominal = TypeVar('_Nominal', bound=NominalTerms)


class ControllerCore(Generic[_Nominal]):
    """Nominal model + law + reference trajectory, stepped by state time stamps (s)."""

    def __init__(self, nominal: _Nominal, law: Law, trajectory: Trajectory,
                 max_dt: float = math.inf) -> None:
        self.nominal = nominal
        self.law = law
        self.trajectory = trajectory
        #: Longest interval (s) the law integrates over in one update (see :meth:`update`).
        self.max_dt = max_dt
        #: Updates whose interval was longer than ``max_dt``.
        self.long_steps = 0
        self._t_prev: float | None = None
        trajectory.sample(0.0)  # its kernel compiled now, not at the first state

    @property
    def last_time(self) -> float | None:
        """Time stamp (s) of the last state used, None before the first update."""
        return self._t_prev

    @property
    def gains(self) -> object:
        """The gains record the law uses now (of the law's own type: a
        :class:`~fftsm_controller.law.gains.Gains` for the proposed law)."""
        return self.law.gains

    def set_gains(self, gains: object) -> None:
        """Use ``gains`` (a record of the law's gains type) from the next update on (a runtime
        change: the adaptive state and the step clock stay as they are).

        Raises:
            LawError: not a record the law takes.
        """
        self.law.gains = gains

    def reference(self, t: float) -> Reference:
        """The reference the core tracks, at ``t`` (s)."""
        return self.trajectory.sample(t)

    def follow(self, trajectory: Trajectory) -> None:
        """Track ``trajectory`` from the next update on (the adaptive state stays)."""
        self.trajectory = trajectory

    def reset(self) -> None:
        """Forget the last time stamp and return the law's state to its initial value."""
        self._t_prev = None
        self.law.reset()

    def update(self, t: float, q: Vector, qdot: Vector) -> tuple[Reference, LawOutput]:
        """The command for the state ``(q, qdot)`` measured at ``t`` (s).

        The law integrates its adaptive state over ``t - t_prev`` (0 at the first update), and
        over ``max_dt`` when the interval is longer (counted in ``long_steps``). A gap between
        two states in real time (a stall, a run of missed steps) is not a control period: the
        adaptive law of eq. (24) integrated in one Euler step over it, with the error measured
        at its start, took c_hat from 0 to 9.7 over 162 ms at the paper's first state, and
        the next command was 116 kN*m (docs/faults.md, "A gap between two states").

        Raises:
            FftsmControllerError: ``t`` not finite or earlier than the previous update; the
                law's and model's errors (LawError, ModelError) pass through. Nothing changes.
        """
        if not math.isfinite(t):
            raise FftsmControllerError(f'state time must be finite, got {t!r}')
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        if dt < 0.0:
            raise FftsmControllerError(
                f'state time {t!r} s is earlier than the previous one {self._t_prev!r} s')
        if dt > self.max_dt:
            dt = self.max_dt
            self.long_steps += 1
        ref = self.trajectory.sample(t)
        H0, C0qdot = self.nominal.terms(q, qdot)
        out = self.law.step(q, qdot, ref.q_d, ref.qdot_d, ref.qddot_d, H0, C0qdot, dt)
        self._t_prev = t
        return ref, out


@dataclass(frozen=True)
class ControllerConfig:
    """The controller section of a scenario."""

    gains: Gains
    trajectory_spec: Mapping[str, object]
    c_hat0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    law: str = 'nfsms'
    law_options: Mapping[str, object] = field(default_factory=dict)

    def trajectory(self, n: int) -> Trajectory:
        """The reference trajectory of ``controller.trajectory`` for ``n`` joints (positions
        in rad, times in s)."""
        return parse_trajectory(self.trajectory_spec, n, 'controller.trajectory')

    def make_law(self, n: int) -> Law:
        """The law ``self.law`` for ``n`` joints: built-in, ``module:Class`` or an
        ``fftsm.laws`` entry point (:func:`fftsm_controller.law.plugins.make_law`)."""
        from fftsm_controller.law.plugins import make_law

        return make_law(self.law, self.gains, n, self.law_options, np.array(self.c_hat0))


def parse_controller_config(mapping: Mapping[str, object], base_gains: Gains,
                            path: str = 'controller', n: int | None = 7) -> ControllerConfig:
    """Parse ``{gains: {...}, trajectory: {...}, c_hat0: [..], law: nfsms}`` (gains override
    ``base_gains``) for ``n`` joints (None: not known yet, the per-joint vectors are checked
    when the law is built). Errors name the key path."""
    if not isinstance(mapping, Mapping):
        raise FftsmControllerError(f'{path}: expected a mapping, got {mapping!r}')
    allowed = {'gains', 'trajectory', 'c_hat0', 'law', 'law_options'}
    unknown = sorted(set(mapping) - allowed)
    if unknown:
        raise FftsmControllerError(f'{path}: unknown key(s) {unknown}; expected {sorted(allowed)}')
    overrides = mapping.get('gains') or {}
    if not isinstance(overrides, Mapping):
        raise FftsmControllerError(f'{path}.gains: expected a mapping, got {overrides!r}')
    try:
        gains = base_gains.replace(overrides)
    except GainsError as err:
        raise FftsmControllerError(f'{path}.gains: {err}') from err
    if 'trajectory' not in mapping:
        raise FftsmControllerError(f'{path}.trajectory: missing')
    c_hat0 = parse_c_hat0(mapping.get('c_hat0', [0.0, 0.0, 0.0]), f'{path}.c_hat0')
    options = mapping.get('law_options') or {}
    # (each a mapping or refused later: parse_trajectory and the law's builder check them)
    config = ControllerConfig(gains, cast(Mapping[str, object], mapping['trajectory']), c_hat0,
                              str(mapping.get('law', 'nfsms')),
                              cast(Mapping[str, object], options))
    if n is not None:
        config.trajectory(n)  # validate now, with the key path
    try:
        # (the name and the options; without n, as many joints as a per-joint gain has)
        config.make_law(n if n is not None else
                        max(len(gains.k_joint), len(gains.gamma_joint)))
    except LawError as err:
        raise FftsmControllerError(f'{path}.law: {err}') from err
    return config


__all__ = ['ControllerConfig', 'ControllerCore', 'Law', 'make_gains', 'parse_controller_config']
