"""The controller node's parameter schema: the gains of :data:`GAIN_SPECS` plus the node's own.

This is the one place where ROS parameters meet the gains record: declarations (with
descriptors), validation of a proposed change as a whole set, the YAML defaults of
``config/controller.yaml`` and the table of ``docs/parameters.md`` all come from here
(``python -m fftsm_controller.params --write`` regenerates both files; a test keeps them equal).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.law.gains import GAIN_SPECS, SPECS_BY_NAME, Gains, GainsError, GainSpec
from fftsm_msgs_py.contract import CONTROLLER_NODE, JOINT_NAMES
from fftsm_msgs_py.param_spec import (
    ParamSpec,
    by_name,
    check_value,
    integer_param,
    real_names,
    seconds_param,
)
from fftsm_msgs_py.params_yaml import cpu_list_rule, generator_main, yaml_text

#: q_c of docs/design.md: [0, pi/3, 0, pi/4, pi/4, 0, pi/6] + 0.1 (rad).
PAPER_CENTER = tuple(x + 0.1 for x in (0.0, math.pi / 3, 0.0, math.pi / 4, math.pi / 4, 0.0,
                                       math.pi / 6))


def _law_rule(value: Any) -> str | None:
    from fftsm_controller.law.plugins import check_law_name

    return check_law_name(value)


#: The node's own parameters (the trajectory ones exist only when ``scenario`` is empty).
NODE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('joints', [], 'string_array',
              'Joint names: the order of every vector the controller reads and writes; empty: '
              "the scenario's robot.joints, else every movable joint of the robot "
              'description in its tree order.', other_types=True),
    ParamSpec('urdf_path', '', 'string',
              'Nominal model URDF file; empty: take it from the /robot_description topic.'),
    ParamSpec('scenario', '', 'string',
              'Scenario name (config/scenarios) or YAML path whose controller section gives '
              'the trajectory, c_hat0 and the gain defaults; empty: the trajectory_* '
              'parameters below.'),
    ParamSpec('law', 'nfsms', 'string',
              'Control law: nfsms (the paper), a comparison law of fftsm compare, or a '
              'plug-in: module:Class or the name of an fftsm.laws entry point '
              '(docs/benchmark.md).',
              rule=_law_rule, rule_text='nfsms, a comparison law or a plug-in'),
    ParamSpec('c_hat0', [0.0, 0.0, 0.0], 'double_array',
              'Initial adaptive estimates c_hat_m(0) of eq. (24) (-).', length=3),
    ParamSpec('cpu_affinity', '', 'string',
              'CPUs for every thread of the node, taskset syntax ("1", "0,2", "2-3"); empty: '
              'not pinned. fftsm run pins the controller to CPU 1 and the simulator to CPU 0 '
              'in lockstep on machines with 2 or more (in real time it pins neither).',
              rule=cpu_list_rule, rule_text='a CPU list',
              other_types=True, rule_types=True),
    integer_param('thread_priority', 0,
             "SCHED_FIFO priority (1-99) of the node's executor thread and its DDS "
             "reception threads, as ros2_control's thread_priority; 0: normal scheduling. "
             'Where it is not allowed, a warning and normal scheduling. fftsm run sets 50 in '
             'real time and with --no-record.', 0, 99),
    seconds_param('max_dt', 0.01,
                  'Longest interval (s, > 0) the law integrates its adaptive state over in one '
                  'step: a longer gap between two states (a stall, missed steps in real time) '
                  'counts as this much, and as a long_steps in /diagnostics; never below the '
                  "scenario's dt. Read at configure. In lockstep every interval is the "
                  "scenario's dt."),
    seconds_param('state_timeout', 0.5,
                  'State watchdog: wall time (s, > 0) without a joint state, once states have '
                  'arrived, after which the controller warns and counts a state_timeouts.',
                  dynamic=True),
    integer_param('introspection_every', 1,
             'Publish the introspection topics for every this many commands (1: all; a '
             'recorded real-time run on few cores may want 10); ~/reference goes with every '
             'command, so that reports know e1 and e2 at every state.', 1, dynamic=True),
    ParamSpec('publish_introspection', True, 'bool',
              'Publish the ~/reference, ~/e1, ~/e2, ~/s, ~/c_hat, ~/u_* and ~/timing topics.',
              dynamic=True),
    integer_param('recorder_window', 8,
             'With use_sim_time (lockstep) and a recorder (fftsm record): answer no new state '
             'while the recorder is this many messages behind on a topic of the controller; '
             '0: do not wait for a recorder. At most 9 (the writers keep 10).', 0, 9),
    ParamSpec('autostart', True, 'bool',
              'Configure and activate the managed lifecycle node at start (as soon as the '
              'robot description is there); false: it waits unconfigured for the lifecycle '
              'services (fftsm lifecycle controller_node set configure, then activate).'),
)

#: The sinusoid reference q_d = center + amplitude sin(omega t + phase), per joint.
TRAJECTORY_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('trajectory_center', list(PAPER_CENTER), 'double_array',
              'Sinusoid reference centre q_c per joint (rad).', length=len(JOINT_NAMES)),
    ParamSpec('trajectory_amplitude', [0.2] * 7, 'double_array',
              'Sinusoid reference amplitude per joint (rad).', length=len(JOINT_NAMES)),
    ParamSpec('trajectory_omega', [0.5] * 7, 'double_array',
              'Sinusoid reference angular frequency per joint (rad/s).',
              length=len(JOINT_NAMES)),
    ParamSpec('trajectory_phase', [0.0] * 7, 'double_array',
              'Sinusoid reference phase per joint (rad).', length=len(JOINT_NAMES)),
)


def _gain_param(spec: GainSpec) -> ParamSpec:
    """A gain as a node parameter: always dynamic; its rules (and their messages) are the
    gains record's (:func:`check_gain_value`); the cross-field rules run on the whole set."""
    default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
    return ParamSpec(spec.name, default, 'double' if not spec.is_vector else 'double_array',
                     spec.description, dynamic=True,
                     rule=lambda value: check_gain_value(spec.name, value),
                     rule_text=spec.rule + (f' ({spec.why})' if spec.why else ''),
                     length=spec.length, other_types=True, rule_types=True)


#: Every parameter the controller node may declare: the gains, its own, the trajectory's.
GAIN_PARAMS: tuple[ParamSpec, ...] = tuple(_gain_param(spec) for spec in GAIN_SPECS)
CONTROLLER_PARAMS: dict[str, ParamSpec] = by_name(GAIN_PARAMS + NODE_PARAMS + TRAJECTORY_PARAMS)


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


def parse_c_hat0(value: Any, path: str = 'c_hat0') -> tuple[float, float, float]:
    """``value`` as the initial adaptive estimates c_hat_m(0) of eq. (24): the one check of
    c_hat0, the rule of its parameter (3 finite numbers), for a scenario's
    ``controller.c_hat0`` too (whose entries are read as numbers first). ``path`` names the
    value in the error.

    Raises:
        FftsmControllerError: not 3 numbers, or not finite.
    """
    try:
        c = [float(x) for x in value]
    except (TypeError, ValueError) as err:
        raise FftsmControllerError(f'{path}: expected 3 numbers, got {value!r}') from err
    if CONTROLLER_PARAMS['c_hat0'].check(c) is not None:
        raise FftsmControllerError(f'{path}: expected 3 finite numbers, got {value!r}')
    return c[0], c[1], c[2]


def real_parameters() -> tuple[frozenset[str], frozenset[str]]:
    """The names of the real scalar and the real array parameters (gains and node), whose
    integer values the node stores as doubles (``runtime.keep_reals_real``)."""
    return real_names(CONTROLLER_PARAMS.values())


def check_node_value(name: str, value: Any) -> str | None:
    """Why ``value`` is not admissible for the controller's parameter ``name`` (a gain or a
    node parameter) on its own, or None; unknown names are refused. The one rule set of the
    node's declarations and changes and of ``fftsm run --set``."""
    return check_value(CONTROLLER_PARAMS, CONTROLLER_NODE, name, value)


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
        lines.append(f'    {spec.name}: {yaml_text(spec.default)}')
    for param in NODE_PARAMS:
        lines.append(f'    {param.name}: {yaml_text(param.default)}')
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
    for param in CONTROLLER_PARAMS.values():
        out.append(f'| `{param.name}` | {param.ros_type} | `{yaml_text(param.default)}` | '
                   f'{"yes" if param.dynamic else "no"} | {param.rule_text} | '
                   f'{param.description} |')
    out += ['', 'The trajectory_* parameters exist only when `scenario` is empty; with a '
            'scenario, its `controller.trajectory` is the reference.', '']
    return '\n'.join(out)


def main(argv: Sequence[str] | None = None) -> int:
    return generator_main('python -m fftsm_controller.params',
                          [('config/controller.yaml', controller_yaml),
                           ('docs/parameters.md', parameters_markdown)], argv)


if __name__ == '__main__':
    raise SystemExit(main())
