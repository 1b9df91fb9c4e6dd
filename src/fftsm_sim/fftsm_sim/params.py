"""The simulator node's parameter schema: declarations, validation, ``config/sim.yaml`` and the
docs table come from :data:`SIM_SPECS` (``python -m fftsm_sim.params --write .`` regenerates
the files)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from fftsm_msgs_py.contract import SIM_NODE
from fftsm_msgs_py.param_spec import (
    ParamSpec,
    by_name,
    check_value,
    integer_param,
    seconds_param,
)
from fftsm_msgs_py.params_yaml import cpu_list_rule, generator_main, yaml_text


def _mode_rule(value: Any) -> str | None:
    return None if value in ('lockstep', 'realtime') else \
        f"mode={value!r}: expected 'lockstep' or 'realtime'"


def _dt_rule(value: Any) -> str | None:
    return None if value >= 0 else f'dt={value!r}: expected a number >= 0 (s; 0: the scenario dt)'


#: The simulator's parameter schema (fftsm_msgs_py.param_spec), in declaration order.
SIM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec('mode', 'lockstep', 'string', 'lockstep (sim time, waits for each command) or '
              'realtime (1/dt wall timer).', rule=_mode_rule, rule_text='lockstep or realtime'),
    ParamSpec('scenario', 'paper_case1', 'string', 'Scenario name (config/scenarios) or YAML '
              'path: its plant section gives the initial state, uncertainty and disturbance; '
              'its dt and duration are the defaults of those parameters.'),
    ParamSpec('urdf_path', '', 'string', "Robot URDF, every movable joint controlled; empty: "
              "the scenario's robot section, else the shipped reference robot."),
    ParamSpec('dt', 0.0, 'double', 'Fixed step (s); 0: the scenario dt.', rule=_dt_rule,
              rule_text='>= 0', unit=' (s)'),
    ParamSpec('duration', -1.0, 'double', 'Run length (s) of simulation time; < 0: the '
              'scenario duration; 0: until stopped.', unit=' (s)'),
    ParamSpec('exit_at_end', True, 'bool', 'Exit (code 0) once the duration is reached.'),
    seconds_param('command_timeout', 0.01, 'Watchdog: zero torque after this long without a valid '
             'command (s of the node clock: sim time in lockstep).', dynamic=True),
    seconds_param('lockstep_timeout', 0.05, 'Lockstep: wall time (s) to wait for a command before '
             're-sending the state.', dynamic=True),
    integer_param('lockstep_retries', 3, 'Lockstep: re-sends of one state before the step is a '
                  'miss (once lockstep_patience is over).', 0, dynamic=True),
    seconds_param('lockstep_patience', 2.0, 'Lockstep: wall time (s) a controller that has been '
                  'answering is waited for (the state re-sent every lockstep_timeout) before a '
                  'step is given up: a stall under load leaves the run exact. After a step given '
                  'up, only the re-sends count until a command comes again.', dynamic=True),
    integer_param('min_subscribers', 1, 'Start stepping once /joint_states has this many '
             'subscribers and a command publisher exists.', 0),
    seconds_param('start_delay', 0.5, 'Wall time (s) to wait after the subscribers are matched.'),
    integer_param('recorder_window', 8, 'Lockstep with a recorder (fftsm record): publish no new '
             'state while the recorder is this many messages behind on a topic of the '
             'simulator, and start only once it has matched every publisher it records; 0: '
             'do not wait for a recorder. At most 9 (the writers keep 10).', 0, 9),
    integer_param('min_recorders', 0, 'Lockstep with a recorder window: start only once this '
                  'many fftsm recorders are in sight (their status, or their reader node among '
                  'the /joint_states subscribers). fftsm run sets 1 when it records: counting '
                  'subscribers alone, one left by a killed process or one not yet named could '
                  'stand in for the recorder.', 0),
    integer_param('odom_every', 10, 'Publish /base/odom every this many steps.', 1),
    ParamSpec('cpu_affinity', '', 'string', 'CPUs for every thread of the node, taskset syntax '
              '("0", "0,2", "2-3"); empty: not pinned. fftsm run pins the simulator to CPU 0 '
              'and the controller to CPU 1 in lockstep on machines with 2 or more (in real '
              'time it pins neither).', rule=cpu_list_rule,
              rule_text='a CPU list', other_types=True, rule_types=True),
    integer_param('thread_priority', 0, "SCHED_FIFO priority (1-99) of the node's executor "
             "thread and its DDS reception threads, as ros2_control's thread_priority; 0: "
             'normal scheduling. Where it is not allowed, a warning and normal scheduling. '
             'fftsm run sets 50 in real time and with --no-record.', 0, 99),
)
#: The same, by name.
SIM_PARAMS: dict[str, ParamSpec] = by_name(SIM_SPECS)


def check_sim_value(name: str, value: Any) -> str | None:
    """Why ``value`` is not admissible for the simulator parameter ``name``, or None. The one
    rule set: the node's declarations and changes, and ``fftsm run --set``."""
    return check_value(SIM_PARAMS, SIM_NODE, name, value)


def sim_yaml() -> str:
    """The text of ``config/sim.yaml``: every parameter at its default."""
    lines = ['# Parameters of the simulator node. Generated from the schema in',
             '# fftsm_sim/params.py: python -m fftsm_sim.params --write .',
             f'{SIM_NODE}:', '  ros__parameters:']
    for spec in SIM_SPECS:
        lines.append(f'    {spec.name}: {yaml_text(spec.default)}')
    return '\n'.join(lines) + '\n'


def sim_parameters_markdown() -> str:
    out = ['# Simulator node parameters', '',
           'Generated from `fftsm_sim/params.py` by `python -m fftsm_sim.params --write .`. '
           'Real-valued parameters accept integers.', '',
           '| name | type | default | dynamic | rule | description |',
           '|---|---|---|---|---|---|']
    for spec in SIM_SPECS:
        out.append(f'| `{spec.name}` | {spec.ros_type} | `{yaml_text(spec.default)}` | '
                   f'{"yes" if spec.dynamic else "no"} | {spec.rule_text} | '
                   f'{spec.description} |')
    return '\n'.join(out) + '\n'


def main(argv: Sequence[str] | None = None) -> int:
    return generator_main('python -m fftsm_sim.params',
                          [('config/sim.yaml', sim_yaml),
                           ('docs/sim_parameters.md', sim_parameters_markdown)], argv)


if __name__ == '__main__':
    raise SystemExit(main())
