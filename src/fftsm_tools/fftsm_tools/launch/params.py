"""The parameter files of a run: ``--set`` overrides, the real-time defaults, every value
checked against the nodes' own rules before anything starts, and the run's domain id."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from fftsm_msgs_py.domain_lease import lease_domain_id
from fftsm_tools.errors import ToolsError

#: Wall seconds the simulator waits, once its start checks pass, before its first state.
START_DELAY_S = 0.1


def parse_sets(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``['controller_node.k_a=1.2', ...]`` -> ``{'controller_node': {'k_a': 1.2}}``."""
    import yaml

    from fftsm_msgs_py.contract import CONTROLLER_NODE, SIM_NODE

    out: dict[str, dict[str, Any]] = {CONTROLLER_NODE: {}, SIM_NODE: {}}
    for item in items:
        key, sep, text = item.partition('=')
        node, dot, name = key.partition('.')
        if not sep or not dot or not name:
            raise ToolsError(f'--set {item!r}: expected NODE.PARAM=VALUE')
        if node not in out:
            raise ToolsError(f'--set {item!r}: unknown node {node!r}; expected one of '
                             f'{sorted(out)}')
        try:
            out[node][name] = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ToolsError(f'--set {item!r}: VALUE is not YAML: {err}') from err
    return out


def rt_tuning(cpus: Sequence[int], mode: str, record: bool
              ) -> tuple[dict[str, Any], dict[str, Any]]:
    """The (sim, controller) ``cpu_affinity`` and ``thread_priority`` the launcher sets on
    the CPUs ``cpus`` it may use (docs/performance.md):

    - SCHED_FIFO 50 in real time or when nothing is recorded: the priority keeps the wake-ups
      of the 1 kHz loop prompt. A recorded lockstep run goes as fast as the recorder keeps
      up, and FIFO nodes would starve it (half the states were lost from a bag that way).
    - In lockstep, one CPU each (the first two): pinned apart, the two nodes stop preempting
      each other's threads (4.7-5.8x real time against 4.0-4.4x unpinned).
    - In real time, no pinning: a node woken on a CPU that the host has taken away for a few
      milliseconds can then run on the other one. Pinned, the controller waited for its CPU,
      and every such wait missed several steps in a row (0.19-0.24 % missed against
      0.02-0.14 % unpinned, in interleaved runs)."""
    ordered = sorted(cpus)
    priority = {'thread_priority': 50} if mode == 'realtime' or not record else {}
    sim: dict[str, Any] = dict(priority)
    controller: dict[str, Any] = dict(priority)
    if len(ordered) >= 2 and mode == 'lockstep':
        sim['cpu_affinity'] = str(ordered[0])
        controller['cpu_affinity'] = str(ordered[1])
    return sim, controller


def node_parameters(scenario_name: str, scenario: Any, mode: str, duration: float,
                    sets: Mapping[str, Mapping[str, Any]], record: bool,
                    tuning: tuple[Mapping[str, Any], Mapping[str, Any]] = ({}, {})
                    ) -> dict[str, dict[str, Any]]:
    """The parameter files' contents, validated before anything starts. ``tuning`` holds the
    (sim, controller) defaults of :func:`rt_tuning`; ``--set`` values win over them."""
    from fftsm_controller.params import NODE_PARAMS, check_node_value, propose_gains
    from fftsm_msgs_py.contract import CONTROLLER_NODE, SIM_NODE
    from fftsm_sim.params import SIM_PARAMS, check_sim_value

    for node in (CONTROLLER_NODE, SIM_NODE):  # one scenario for both nodes: --scenario's
        if 'scenario' in sets[node]:
            raise ToolsError(f'--set {node}.scenario={sets[node]["scenario"]!r}: both nodes run '
                             f'the scenario of --scenario ({scenario_name!r}); give --scenario '
                             'instead')
    controller_sets = dict(sets[CONTROLLER_NODE])
    known = {p.name for p in NODE_PARAMS} | set(scenario.controller.gains.as_dict())
    unknown = sorted(set(controller_sets) - known - {'use_sim_time'})
    if unknown:
        raise ToolsError(f'--set: unknown controller_node parameter(s) {unknown}')
    gains, reason = propose_gains(scenario.controller.gains, controller_sets)
    if gains is None:
        raise ToolsError(f'--set: {reason}')
    controller: dict[str, Any] = {
        k: (list(v) if isinstance(v, tuple) else v) for k, v in gains.as_dict().items()}
    controller.update({'scenario': scenario_name, 'use_sim_time': mode == 'lockstep'})
    if mode == 'realtime' and record and 'introspection_every' not in controller_sets:
        # Recording twelve 1 kHz topics starves 2 cores in real time (docs/faults.md, soak):
        # the introspection topics come every 10th command unless --set says otherwise.
        controller['introspection_every'] = 10
    controller.update(tuning[1])
    controller.update({k: v for k, v in controller_sets.items() if k not in controller
                       or k in tuning[1]})
    sim_sets = dict(sets[SIM_NODE])
    unknown = sorted(set(sim_sets) - set(SIM_PARAMS))
    if unknown:
        raise ToolsError(f'--set: unknown sim_node parameter(s) {unknown}')
    # start_delay: the simulator's start checks see its own side of each match; 0.1 s more lets
    # the other side (the controller's command writer, say) see it too (docs/performance.md).
    sim = {'mode': mode, 'scenario': scenario_name, 'duration': duration,
           'min_subscribers': 2 if record else 1, 'min_recorders': 1 if record else 0,
           'start_delay': START_DELAY_S, **tuning[0],
           **sim_sets}
    # Every value against the nodes' own rules, so that nothing starts with a value a node
    # would refuse (the gains' cross-field rules ran in propose_gains above).
    for node, params, check in ((CONTROLLER_NODE, controller, check_node_value),
                                (SIM_NODE, sim, check_sim_value)):
        for name, value in params.items():
            refusal = None if name == 'use_sim_time' else check(name, value)
            if refusal:
                given = '--set ' if name in sets[node] else ''
                raise ToolsError(f'{given}{node}.{name}: {refusal}')
    return {CONTROLLER_NODE: controller, SIM_NODE: sim}


def write_params(path: Path, node: str, params: Mapping[str, Any]) -> Path:
    import yaml

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({node: {'ros__parameters': dict(params)}}, sort_keys=False),
                    encoding='utf-8')
    return path


def pick_domain_id(explicit: int | None) -> int:
    """The run's domain id: ``--domain-id``, else ``ROS_DOMAIN_ID``, else one that no other
    fftsm process on this machine holds (:func:`~fftsm_msgs_py.domain_lease.lease_domain_id`,
    held while the launcher lives)."""
    if explicit is not None:
        return explicit
    env = os.environ.get('ROS_DOMAIN_ID', '')
    return int(env) if env.isdigit() else lease_domain_id()


#: Off a terminal: a progress line this often (wall s).
