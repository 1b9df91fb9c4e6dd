"""The controller node's parameters at work, ROS-free: the scenario's defaults, the configuration
read at configure, and the review of a proposed change (docs/parameters.md).

:mod:`fftsm_controller.params` is the schema; this module is what the node does with it, fed
the parameters' values (``get``: name -> value, the node's ``get_parameter(name).value``):

- :class:`NodeScenario`: what the ``scenario`` parameter gives: the controller section (the
  defaults of the gains, the law and c_hat0), the controlled joints if it names them, its
  ``dt`` (``max_dt`` is never below it) and divergence bounds; the parameters to declare and
  their defaults (:meth:`~NodeScenario.declarations`); the configuration of the values at
  configure (:meth:`~NodeScenario.read_config`).
- :func:`review`: a proposed change, each value on its own (the schema's rules, those of
  ``fftsm run --set`` too), then the gains as one whole set: over the law's gains once there
  is a law, else over the declared values (the set configure would read).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from fftsm_controller.core import ControllerConfig, parse_controller_config
from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.law.gains import GAIN_SPECS, SPECS_BY_NAME, Gains, GainsError, make_gains
from fftsm_controller.params import (
    CONTROLLER_PARAMS,
    GAIN_PARAMS,
    NODE_PARAMS,
    TRAJECTORY_PARAMS,
    check_node_value,
    parse_c_hat0,
    propose_gains,
    trajectory_spec,
)
from fftsm_msgs_py import contract
from fftsm_msgs_py.divergence import DivergenceBounds, parse_bounds
from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.param_spec import ParamSpec
from fftsm_msgs_py.scenario_files import read_scenario
from fftsm_msgs_py.values import ValueChecks

#: A parameter's current value by name (the node's ``get_parameter(name).value``).
Values = Callable[[str], Any]


def robot_joints(doc: Any) -> tuple[str, ...] | None:
    """A scenario's controlled joints as far as it names them: ``robot.joints``, the shipped
    arm's without a robot section, None when the robot section leaves them to the URDF."""
    robot = doc.get('robot') if isinstance(doc, dict) else None
    if robot is None:
        return contract.JOINT_NAMES
    joints = robot.get('joints') if isinstance(robot, dict) else None
    if joints is None:
        return None
    return ValueChecks(FftsmControllerError).as_names(joints, 'robot.joints')


class NodeScenario:
    """The node's scenario (``name``: config/scenarios name or YAML path; '': none, the
    trajectory_* parameters give the reference).

    Raises:
        FftsmControllerError: the scenario cannot be read, or its sections are invalid.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.path: Path | None = None  #: the file read (None: no scenario)
        self.joints: tuple[str, ...] | None = None  #: None: not named (the description's)
        self.dt = 0.0  #: the scenario's step (s; 0 without one)
        self.bounds = DivergenceBounds()
        base = Gains.paper()
        if not name:
            self.config = ControllerConfig(base, {})
            return
        try:
            self.path, document = read_scenario(name)
            doc: Any = document  # (unvalidated YAML: what is not a scenario is refused below)
            self.joints = robot_joints(doc)
            dt = doc.get('dt')
            if isinstance(dt, (int, float)) and not isinstance(dt, bool):
                self.dt = float(dt)
            # Without the joints (the description gives them), the vectors' length is
            # checked once the nominal model is built.
            self.config = parse_controller_config(
                doc['controller'], base, n=None if self.joints is None else len(self.joints))
            self.bounds = parse_bounds(doc.get('divergence'))
        except (InterfaceError, FftsmControllerError, KeyError, TypeError) as err:
            raise FftsmControllerError(f'scenario {name!r}: {err}') from err

    @classmethod
    def declare(cls, declare: Callable[[str, Any, Any], Any], get: Values,
                say: Callable[[str], Any]) -> NodeScenario:
        """Declare every parameter (``declare(name, default, descriptor)``: the node's
        ``declare_parameter``): ``scenario`` first, then (once the file read is said:
        ``say``) the others with the defaults of the scenario it names
        (:meth:`declarations`); the scenario."""
        spec = CONTROLLER_PARAMS['scenario']
        declare(spec.name, spec.default, spec.descriptor())
        scenario = cls(str(get('scenario')))
        if scenario.path is not None:
            say(f'scenario {scenario.path}')
        for param, default in scenario.declarations():
            declare(param.name, default, param.descriptor())
        return scenario

    def declarations(self) -> list[tuple[ParamSpec, Any]]:
        """Every parameter but ``scenario`` (declared first, to read it) with its default:
        the scenario's values are the defaults of the gains, the law and c_hat0; the
        trajectory_* parameters exist only without a scenario."""
        config = self.config
        defaults: dict[str, Any] = {
            name: list(value) if isinstance(value, tuple) else value
            for name, value in config.gains.as_dict().items()}
        defaults.update({'law': config.law, 'c_hat0': list(config.c_hat0)})
        params = GAIN_PARAMS + tuple(p for p in NODE_PARAMS if p.name != 'scenario')
        if not self.name:
            params += TRAJECTORY_PARAMS
        return [(p, defaults.get(p.name, p.default)) for p in params]

    def read_config(self, get: Values) -> ControllerConfig:
        """The controller configuration of the parameters' values now (configure).

        Raises:
            FftsmControllerError: the gains break a cross-field rule.
        """
        values = {spec.name: get(spec.name) for spec in GAIN_SPECS}
        try:
            gains = make_gains(values)  # the cross-field rules, on the whole declared set
        except GainsError as err:
            raise FftsmControllerError(f'invalid start-up gains: {err}') from err
        config = self.config
        traj = config.trajectory_spec if self.name else \
            trajectory_spec({p.name: get(p.name) for p in TRAJECTORY_PARAMS})
        return ControllerConfig(gains, traj, parse_c_hat0(get('c_hat0')), str(get('law')),
                                config.law_options)


#: The node's own dynamic parameters (besides the gains): the node applies them at once.
SETTINGS = ('publish_introspection', 'introspection_every', 'state_timeout')


class Review(NamedTuple):
    """A proposed parameter change, reviewed."""

    reason: str  #: why it is refused ('' when accepted)
    gains: Any  #: the gains set it makes (None: refused, or no gain in the change unconfigured)
    changes: Mapping[str, Any]  #: the gains it changes, by name
    settings: Mapping[str, Any]  #: the :data:`SETTINGS` it changes, by name

    def line(self) -> str:
        """The node's log line of accepted gains."""
        return 'accepted gains ' + ', '.join(
            f'{k}={v!r}' for k, v in self.changes.items()) + ' (from the next control step)'


def review(params: Sequence[tuple[str, Any]], current: Any, get: Values,
           declaring: bool = False, n_joints: int | None = None) -> Review:
    """The change ``params`` ((name, value) pairs) to the controller's parameters.

    Each value is checked on its own first (the first refused one gives the reason; rcl's
    own parameters, ``use_sim_time`` ..., are rclpy's business). While ``declaring``, that is
    all (the cross-field rules run once every parameter is declared). Then a per-joint gain
    has one entry or ``n_joints`` (the joints the law controls, given once there is a law:
    before, configure checks it). Then the gains of the change over ``current`` (the set the
    next step uses) as one whole set, or, with ``current`` None (no law yet), over the
    declared values ``get`` gives.
    """
    changes = {name: value for name, value in params if name in SPECS_BY_NAME}
    settings = {name: value for name, value in params if name in SETTINGS}
    for name, value in params:
        reason = check_node_value(name, value) if name in CONTROLLER_PARAMS else None
        if reason:
            return Review(reason, None, changes, settings)
    if declaring:
        return Review('', None, changes, settings)
    if n_joints is not None and (reason := _per_joint_length(changes, n_joints)):
        return Review(reason, None, changes, settings)
    if current is not None:
        gains, reason = propose_gains(current, changes)
    elif changes:
        values = {spec.name: get(spec.name) for spec in GAIN_SPECS}
        try:
            gains, reason = make_gains({**values, **changes}), ''
        except GainsError as err:
            gains, reason = None, '; '.join(err.problems)
    else:
        gains, reason = None, ''
    return Review(reason, gains, changes, settings)


def _per_joint_length(changes: Mapping[str, Any], n_joints: int) -> str:
    """Why a per-joint gain of ``changes`` does not fit ``n_joints`` joints ('' when all do):
    the law's own rule (eq. (7'), ``law.surface.per_joint``), checked before the change is
    accepted. (Left to the law, the step that applied it failed and the node went to error
    processing: a ROS test loop found it, docs/testing.md.)"""
    for name, value in changes.items():
        if SPECS_BY_NAME[name].per_joint and len(value) not in (1, n_joints):
            return (f'{name}={list(value)!r}: expected one entry (every joint) or n = '
                    f'{n_joints} (one per joint)')
    return ''
