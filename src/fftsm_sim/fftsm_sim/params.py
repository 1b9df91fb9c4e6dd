"""The simulator node's parameter schema: declarations, ``config/sim.yaml`` and the docs table
come from :data:`SIM_PARAMS` (``python -m fftsm_sim.params --write .`` regenerates the files)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from fftsm_msgs_py.contract import SIM_NODE
from fftsm_msgs_py.params_yaml import cpu_list_rule, generator_main, integer_rule, yaml_value

#: The simulator's parameter schema: name -> (default, description with units, read_only).
SIM_PARAMS: dict[str, tuple[Any, str, bool]] = {
    'mode': ('lockstep', 'lockstep (sim time, waits for each command) or realtime (1/dt wall '
             'timer).', True),
    'scenario': ('paper_case1', 'Scenario name (config/scenarios) or YAML path: its plant '
                 'section gives the initial state, uncertainty and disturbance; its dt and '
                 'duration are the defaults of those parameters.', True),
    'urdf_path': ('', "Robot URDF, every movable joint controlled; empty: the scenario's "
                  'robot section, else the shipped reference robot.', True),
    'dt': (0.0, 'Fixed step (s); 0: the scenario dt.', True),
    'duration': (-1.0, 'Run length (s) of simulation time; < 0: the scenario duration; 0: '
                 'until stopped.', True),
    'exit_at_end': (True, 'Exit (code 0) once the duration is reached.', True),
    'command_timeout': (0.01, 'Watchdog: zero torque after this long without a valid command '
                        '(s of the node clock: sim time in lockstep).', False),
    'lockstep_timeout': (0.05, 'Lockstep: wall time (s) to wait for a command before '
                         're-sending the state.', False),
    'lockstep_retries': (3, 'Lockstep: re-sends of one state before the step is a miss.', False),
    'min_subscribers': (1, 'Start stepping once /joint_states has this many subscribers and a '
                        'command publisher exists.', True),
    'start_delay': (0.5, 'Wall time (s) to wait after the subscribers are matched.', True),
    'recorder_window': (8, 'Lockstep with a recorder (fftsm record): publish no new state while '
                        'the recorder is this many messages behind on a topic of the simulator, '
                        'and start only once it has matched every publisher it records; 0: do '
                        'not wait for a recorder. At most 9 (the writers keep 10).', True),
    'odom_every': (10, 'Publish /base/odom every this many steps.', True),
    'cpu_affinity': ('', 'CPUs for every thread of the node, taskset syntax ("0", "0,2", '
                     '"2-3"); empty: not pinned. fftsm run pins the simulator to CPU 0 and the '
                     'controller to CPU 1 on machines with 2 or more.', True),
    'thread_priority': (0, 'SCHED_FIFO priority (1-99) of every thread of the node, as '
                        "ros2_control's thread_priority; 0: normal scheduling. Where it is "
                        'not allowed, a warning and normal scheduling. fftsm run sets 50 in '
                        'real time and with --no-record.', True),
}


#: Real parameters (s) that must be > 0.
_POSITIVE = ('command_timeout', 'lockstep_timeout', 'start_delay')
#: Integer parameters: (lowest, highest or None).
_INTEGER_RANGES: dict[str, tuple[int, int | None]] = {
    'lockstep_retries': (0, None), 'min_subscribers': (0, None), 'odom_every': (1, None),
    'thread_priority': (0, 99), 'recorder_window': (0, 9)}


def check_sim_value(name: str, value: Any) -> str | None:
    """Why ``value`` is not admissible for the simulator parameter ``name``, or None. The one
    rule set: the node's declarations and changes, and ``fftsm run --set``."""
    if name not in SIM_PARAMS:
        return f'unknown sim_node parameter {name!r}; known: {", ".join(SIM_PARAMS)}'
    default = SIM_PARAMS[name][0]
    if isinstance(default, bool):
        return None if isinstance(value, bool) else f'{name}={value!r}: expected true or false'
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float) or \
                not math.isfinite(value):
            return f'{name}={value!r}: expected a finite number (s)'
        if name in _POSITIVE and not value > 0:
            return f'{name}={value!r}: expected a number > 0 (s)'
        if name == 'dt' and value < 0:
            return f'dt={value!r}: expected a number >= 0 (s; 0: the scenario dt)'
        return None
    if isinstance(default, int):
        return integer_rule(name, value, *_INTEGER_RANGES[name])
    if name == 'mode':
        return None if value in ('lockstep', 'realtime') else \
            f"mode={value!r}: expected 'lockstep' or 'realtime'"
    if name == 'cpu_affinity':
        return cpu_list_rule(value)
    return None if isinstance(value, str) else f'{name}={value!r}: expected a string'


def sim_yaml() -> str:
    """The text of ``config/sim.yaml``: every parameter at its default."""
    lines = ['# Parameters of the simulator node. Generated from the schema in',
             '# fftsm_sim/params.py: python -m fftsm_sim.params --write .',
             f'{SIM_NODE}:', '  ros__parameters:']
    for name, (default, *_) in SIM_PARAMS.items():
        lines.append(f'    {name}: {yaml_value(default)}')
    return '\n'.join(lines) + '\n'


def sim_parameters_markdown() -> str:
    out = ['# Simulator node parameters', '',
           'Generated from `fftsm_sim/params.py` by `python -m fftsm_sim.params --write .`. '
           'Real-valued parameters accept integers.', '',
           '| name | default | dynamic | description |', '|---|---|---|---|']
    for name, (default, description, read_only) in SIM_PARAMS.items():
        out.append(f'| `{name}` | `{yaml_value(default)}` | {"no" if read_only else "yes"} | '
                   f'{description} |')
    return '\n'.join(out) + '\n'


def main(argv: Sequence[str] | None = None) -> int:
    return generator_main('python -m fftsm_sim.params',
                          [('config/sim.yaml', sim_yaml),
                           ('docs/sim_parameters.md', sim_parameters_markdown)], argv)


if __name__ == '__main__':
    raise SystemExit(main())
