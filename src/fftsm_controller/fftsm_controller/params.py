"""The controller node's parameter schema: the gains of :data:`GAIN_SPECS` plus the node's own.

This is the one place where ROS parameters meet the gains record: declarations (with
descriptors), validation of a proposed change as a whole set, the YAML defaults of
``config/controller.yaml`` and the table of ``docs/parameters.md`` all come from here
(``python -m fftsm_controller.params --write`` regenerates both files; a test keeps them equal).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from fftsm_controller.law.gains import GAIN_SPECS, SPECS_BY_NAME, Gains, GainsError
from fftsm_msgs_py.contract import CONTROLLER_NODE, JOINT_NAMES
from fftsm_msgs_py.params_yaml import cpu_list_rule, generator_main, integer_rule, yaml_value

#: q_c of docs/design.md: [0, pi/3, 0, pi/4, pi/4, 0, pi/6] + 0.1 (rad).
PAPER_CENTER = tuple(x + 0.1 for x in (0.0, math.pi / 3, 0.0, math.pi / 4, math.pi / 4, 0.0,
                                       math.pi / 6))


@dataclass(frozen=True)
class NodeParam:
    """A controller-node parameter that is not a gain. ``kind`` is the ROS type name."""

    name: str
    default: Any
    kind: str  # 'string' | 'string_array' | 'double' | 'double_array' | 'bool' | 'integer'
    description: str
    read_only: bool = True


#: The node's own parameters (the trajectory ones exist only when ``scenario`` is empty).
NODE_PARAMS: tuple[NodeParam, ...] = (
    NodeParam('joints', [], 'string_array',
              'Joint names: the order of every vector the controller reads and writes; empty: '
              "the scenario's robot.joints, else every movable joint of the robot "
              'description in its tree order.'),
    NodeParam('urdf_path', '', 'string',
              'Nominal model URDF file; empty: take it from the /robot_description topic.'),
    NodeParam('scenario', '', 'string',
              'Scenario name (config/scenarios) or YAML path whose controller section gives '
              'the trajectory, c_hat0 and the gain defaults; empty: the trajectory_* '
              'parameters below.'),
    NodeParam('law', 'nfsms', 'string',
              'Control law: nfsms (the paper) or a comparison law of fftsm compare.'),
    NodeParam('c_hat0', [0.0, 0.0, 0.0], 'double_array',
              'Initial adaptive estimates c_hat_m(0) of eq. (24) (-).'),
    NodeParam('cpu_affinity', '', 'string',
              'CPUs for every thread of the node, taskset syntax ("1", "0,2", "2-3"); empty: '
              'not pinned. fftsm run pins the controller to CPU 1 and the simulator to CPU 0 '
              'on machines with 2 or more.'),
    NodeParam('thread_priority', 0, 'integer',
              "SCHED_FIFO priority (1-99) of every thread of the node, as ros2_control's "
              'thread_priority; 0: normal scheduling. Where it is not allowed, a warning and '
              'normal scheduling. fftsm run sets 50 in real time and with --no-record.'),
    NodeParam('state_timeout', 0.5, 'double',
              'State watchdog: wall time (s, > 0) without a joint state, once states have '
              'arrived, after which the controller warns and counts a state_timeouts.',
              read_only=False),
    NodeParam('introspection_every', 1, 'integer',
              'Publish the introspection topics for every this many commands (1: all; a '
              'recorded real-time run on few cores may want 10); ~/reference goes with every '
              'command, so that reports know e1 and e2 at every state.', read_only=False),
    NodeParam('publish_introspection', True, 'bool',
              'Publish the ~/reference, ~/e1, ~/e2, ~/s, ~/c_hat, ~/u_* and ~/timing topics.',
              read_only=False),
    NodeParam('recorder_window', 8, 'integer',
              'With use_sim_time (lockstep) and a recorder (fftsm record): answer no new state '
              'while the recorder is this many messages behind on a topic of the controller; '
              '0: do not wait for a recorder. At most 9 (the writers keep 10).'),
)

#: The sinusoid reference q_d = center + amplitude sin(omega t + phase), per joint.
TRAJECTORY_PARAMS: tuple[NodeParam, ...] = (
    NodeParam('trajectory_center', list(PAPER_CENTER), 'double_array',
              'Sinusoid reference centre q_c per joint (rad).'),
    NodeParam('trajectory_amplitude', [0.2] * 7, 'double_array',
              'Sinusoid reference amplitude per joint (rad).'),
    NodeParam('trajectory_omega', [0.5] * 7, 'double_array',
              'Sinusoid reference angular frequency per joint (rad/s).'),
    NodeParam('trajectory_phase', [0.0] * 7, 'double_array',
              'Sinusoid reference phase per joint (rad).'),
)


def trajectory_spec(values: Mapping[str, Any]) -> dict[str, Any]:
    """The trajectory mapping (``parse_trajectory`` form) of the trajectory_* values."""
    return {'type': 'sinusoid', 'center': list(values['trajectory_center']),
            'amplitude': list(values['trajectory_amplitude']),
            'omega': list(values['trajectory_omega']),
            'phase': list(values['trajectory_phase'])}


def check_gain_value(name: str, value: Any) -> str | None:
    """The reason ``value`` is not admissible for gain ``name`` on its own, or None."""
    try:
        Gains.paper().replace({name: value})
    except GainsError as err:
        return '; '.join(p for p in err.problems if p.startswith(f'{name}=')) or str(err)
    return None


def real_parameters() -> tuple[frozenset[str], frozenset[str]]:
    """The names of the real scalar and the real array parameters (gains and node), whose
    integer values the node stores as doubles (``runtime.keep_reals_real``)."""
    params = NODE_PARAMS + TRAJECTORY_PARAMS
    scalars = {s.name for s in GAIN_SPECS if s.length is None} | {
        p.name for p in params if p.kind == 'double'}
    arrays = {s.name for s in GAIN_SPECS if s.length is not None} | {
        p.name for p in params if p.kind == 'double_array'}
    return frozenset(scalars), frozenset(arrays)


#: The node's integer parameters: (lowest, highest or None).
_INTEGER_RANGES: dict[str, tuple[int, int | None]] = {
    'thread_priority': (0, 99), 'introspection_every': (1, None), 'recorder_window': (0, 9)}


def check_node_value(name: str, value: Any) -> str | None:
    """Why ``value`` is not admissible for the controller's parameter ``name`` (a gain or a
    node parameter) on its own, or None; unknown names are refused. The one rule set of the
    node's declarations and changes and of ``fftsm run --set``."""
    if name in SPECS_BY_NAME:
        return check_gain_value(name, value)
    known = {p.name: p for p in NODE_PARAMS + TRAJECTORY_PARAMS}
    param = known.get(name)
    if param is None:
        return (f'unknown controller_node parameter {name!r}; known: '
                f'{", ".join([*SPECS_BY_NAME, *known])}')
    kind = param.kind
    if kind == 'bool':
        return None if isinstance(value, bool) else f'{name}={value!r}: expected true or false'
    if kind == 'integer':
        return integer_rule(name, value, *_INTEGER_RANGES[name])
    if kind == 'double':
        if isinstance(value, bool) or not isinstance(value, int | float) or \
                not math.isfinite(value) or not value > 0:
            return f'{name}={value!r}: expected a finite number > 0 (s)'
        return None
    if kind == 'double_array':
        size = 3 if name == 'c_hat0' else len(JOINT_NAMES)
        if isinstance(value, str) or not isinstance(value, list | tuple) or len(value) != size \
                or not all(isinstance(x, int | float) and not isinstance(x, bool)
                           and math.isfinite(x) for x in value):
            return f'{name}={value!r}: expected {size} finite numbers'
        return None
    if kind == 'string_array':
        if value is None:  # an empty list in a params file: ROS cannot type it, and says None
            return None
        if not isinstance(value, list | tuple) or not all(isinstance(x, str) for x in value):
            return f'{name}={value!r}: expected a list of names'
        return None
    if name == 'law':
        from fftsm_controller.law.comparison import COMPARISON_LAWS

        laws = ['nfsms', *COMPARISON_LAWS]
        return None if value in laws else \
            f'law={value!r}: unknown control law; known: {", ".join(laws)}'
    if name == 'cpu_affinity':
        return cpu_list_rule(value)
    return None if isinstance(value, str) else f'{name}={value!r}: expected a string'


def propose_gains(current: Gains, changes: Mapping[str, Any]) -> tuple[Gains | None, str]:
    """Validate ``changes`` (gain name -> value) against ``current`` as one whole set.

    Returns the new set and '' when accepted, else None and the reason (every violated rule,
    naming parameter, value and rule; cross-field rules name both values).
    """
    gains = {k: v for k, v in changes.items() if k in SPECS_BY_NAME}
    if not gains:
        return current, ''
    try:
        return current.replace(gains), ''
    except GainsError as err:
        return None, '; '.join(err.problems)


def controller_yaml() -> str:
    """The text of ``config/controller.yaml``: every parameter at its default."""
    lines = ["# Parameters of the NFSMS controller node: the paper's section 4 gains and the",
             "# node's own parameters. Generated from the one schema (params.py, law/gains.py",
             '# of fftsm_controller): python -m fftsm_controller.params --write .',
             f'{CONTROLLER_NODE}:', '  ros__parameters:']
    for spec in GAIN_SPECS:
        lines.append(f'    {spec.name}: {yaml_value(spec.default)}')
    for param in NODE_PARAMS:
        lines.append(f'    {param.name}: {yaml_value(param.default)}')
    lines.append('    # Without a scenario the reference is the sinusoid of the trajectory_* '
                 'parameters')
    lines.append('    # (docs/parameters.md); their defaults are the docs/design.md reference.')
    return '\n'.join(lines) + '\n'


def parameters_markdown() -> str:
    """The text of ``docs/parameters.md``."""
    out = ['# Controller node parameters', '',
           'Generated from the one schema (`fftsm_controller/law/gains.py` `GAIN_SPECS` and '
           '`fftsm_controller/params.py`) by `python -m fftsm_controller.params --write`. '
           'Gains are dynamic: a change is validated as a whole set (cross-field rules '
           'included); a rejected change names parameter, value and rule and changes nothing; '
           'an accepted one takes effect at the next control step. Integers are accepted for '
           'real-valued gains. Read-only parameters are set at start-up only.', '',
           '| name | type | default | dynamic | rule | description |',
           '|---|---|---|---|---|---|']
    for spec in GAIN_SPECS:
        kind = 'double' if spec.length is None else f'double[{spec.length}]'
        rule = spec.rule + (f' ({spec.why})' if spec.why else '')
        out.append(f'| `{spec.name}` | {kind} | `{yaml_value(spec.default)}` | yes | {rule} | '
                   f'{spec.description} |')
    for param in NODE_PARAMS + TRAJECTORY_PARAMS:
        out.append(f'| `{param.name}` | {param.kind} | `{yaml_value(param.default)}` | '
                   f'{"no" if param.read_only else "yes"} | | {param.description} |')
    out += ['', 'The trajectory_* parameters exist only when `scenario` is empty; with a '
            'scenario, its `controller.trajectory` is the reference.', '']
    return '\n'.join(out)


def main(argv: Sequence[str] | None = None) -> int:
    return generator_main('python -m fftsm_controller.params',
                          [('config/controller.yaml', controller_yaml),
                           ('docs/parameters.md', parameters_markdown)], argv)


if __name__ == '__main__':
    raise SystemExit(main())
