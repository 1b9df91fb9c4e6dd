"""``fftsm run``: the launcher (what ``ros2 launch`` would do for the stack), the main job;
its command line, around :mod:`fftsm_tools.launch`.

Starts the recorder, the controller and the simulator as separate processes with parameter
files generated from the scenario (plus ``--set`` overrides), shows the simulation progress,
stops everything cleanly at the end or on Ctrl-C (the controller first deactivated through its
lifecycle: one zero-torque command, then none), and writes the report of the recorded bag.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import sys
from pathlib import Path

from fftsm_tools.argtypes import int_at_least, positive_float
from fftsm_tools.errors import ToolsError
from fftsm_tools.launch.params import node_parameters, parse_sets, pick_domain_id, rt_tuning
from fftsm_tools.launch.stack import START_TIMEOUT_S, Prestarted, abandon, launch, prestart
from fftsm_tools.live.view import DEFAULT_PORT


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser(
        'run', help='launch simulator, controller and recorder on a scenario; report the bag',
        description='Launch the stack on a scenario: the recorder, the controller and the '
        'simulator as separate processes (loopback DDS, a domain id of their own), with '
        'parameter files generated from the scenario. Writes DIR/bag (rosbag2, MCAP), '
        'DIR/params/*.yaml, DIR/logs/*.log and DIR/report/, and ends with one line of the '
        "run's settling times, peak torque and missed steps (read from the bag with "
        "--no-report; with --no-record, the simulator's count of missed steps and the reason "
        'the rest cannot be given). Ctrl-C stops the run cleanly. '
        'When the controller finds that the run diverged (docs/faults.md), the run stops and '
        'ends with that line. On Ctrl-C the controller is deactivated first (its managed '
        'lifecycle: one zero-torque command). Exit status: 0, 1 when a node failed, 2 on '
        'bad input, 3 when the run diverged, 130 when interrupted.')
    parser.add_argument('--scenario', default='paper_case1',
                        help='scenario name or YAML path (default: %(default)s)')
    parser.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep',
                        help='lockstep: sim time, results independent of load (default); '
                        'realtime: 1 kHz wall clock')
    parser.add_argument('--duration', type=float, help='override the scenario duration (s)')
    parser.add_argument('--out', type=Path,
                        help='run directory (default: runs/<date>_<time>_<scenario>)')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                        help='override a node parameter, e.g. controller_node.k_a=1.2 or '
                        'sim_node.command_timeout=0.02 (VALUE is YAML); repeatable')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID if set, '
                        'else one derived from the process id)')
    parser.add_argument('--no-rt-tuning', action='store_true',
                        help='leave CPU affinity, scheduling and idle states alone (by '
                        'default, in lockstep on 2 or more CPUs, the simulator runs on the '
                        'first and the controller on the second; both run SCHED_FIFO 50 '
                        'where allowed, in realtime mode or with --no-record; and, where '
                        'allowed, idle CPUs poll instead of halting while the run lasts: '
                        '/dev/cpu_dma_latency = 0)')
    parser.add_argument('--no-record', action='store_true', help='do not record a bag')
    parser.add_argument('--no-report', action='store_true', help='do not write the report')
    parser.add_argument('--no-tf', action='store_true',
                        help='do not add /tf and /tf_static to the bag after the run (fftsm '
                        'bag add-tf; they let a 3D view place the links)')
    parser.add_argument('--foxglove', type=int_at_least(0), nargs='?', const=DEFAULT_PORT,
                        metavar='PORT', help='serve the running stack to the Foxglove app over '
                        f'ws://127.0.0.1:PORT (default {DEFAULT_PORT}): every topic, /tf for its '
                        "3D panel, and both nodes' parameters for its Parameters panel; a topic "
                        'is read only while a client watches it')
    parser.add_argument('--start-timeout', type=positive_float, default=START_TIMEOUT_S,
                        metavar='S', help="give up (exit 1, with the nodes' last log lines) "
                        'if the simulator has not started stepping within S wall seconds '
                        f'(default {START_TIMEOUT_S:g}; a start takes a few seconds)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """The run: its processes start behind a gate first (:func:`~fftsm_tools.launch.stack.
    prestart`), so that they import while the scenario is validated; the gate opens once the
    parameter files are written, and sends them home if the input is refused."""
    started = None
    try:
        out = _out_dir(args)
        if out is not None:
            domain = _domain(args)
            started = prestart(args.mode, out, domain, not args.no_record)
        code = _validated_run(args, out, started)
    finally:
        if started is not None and started.gate.state == 'closed':  # (refused, or Ctrl-C)
            abandon(started)
    return code


def _out_dir(args: argparse.Namespace) -> Path | None:
    """The run directory, from the scenario's name as its file gives it; None where the file
    does not give one (the validation then says why) or the bag exists (said later)."""
    from fftsm_msgs_py.errors import InterfaceError
    from fftsm_msgs_py.scenario_files import read_scenario

    try:
        _, doc = read_scenario(args.scenario)
    except InterfaceError:
        return None
    name = doc.get('name') if isinstance(doc, dict) else None
    if not isinstance(name, str) or not name:
        return None
    stamp = _dt.datetime.now().strftime('%Y%m%d_%H%M%S')
    out: Path = args.out or Path('runs') / f'{stamp}_{name}'
    return None if (out / 'bag').exists() else out


def _domain(args: argparse.Namespace) -> int:
    domain = pick_domain_id(args.domain_id)
    # The launcher's own progress subscriber obeys the network rule too.
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    return domain


def _validated_run(args: argparse.Namespace, out: Path | None,
                   started: Prestarted | None) -> int:
    from fftsm_tools.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario, args.duration)
        sets = parse_sets(args.set)
        record = not args.no_record
        cpus = sorted(os.sched_getaffinity(0))
        tuning = ({}, {}) if args.no_rt_tuning else rt_tuning(cpus, args.mode, record)
        params = node_parameters(args.scenario, scenario, args.mode, scenario.duration, sets,
                                 record, tuning)
    except (ScenarioError, ToolsError) as err:
        print(f'fftsm run: {err}', file=sys.stderr)
        return 2
    if out is None:
        stamp = _dt.datetime.now().strftime('%Y%m%d_%H%M%S')
        out = args.out or Path('runs') / f'{stamp}_{scenario.name}'
    if started is None and (out / 'bag').exists():
        print(f'fftsm run: {out / "bag"} exists; choose another --out', file=sys.stderr)
        return 2
    domain = _domain(args) if started is None else int(os.environ['ROS_DOMAIN_ID'])
    if args.no_rt_tuning:
        if args.mode == 'realtime':
            from fftsm_tools.launch.rt_means import means_line

            print(f'fftsm run: {means_line(False, "", "")}', file=sys.stderr)
        return launch(scenario.duration, args.mode, params, out, domain, record,
                      not args.no_report, not args.quiet, not args.no_tf, args.start_timeout,
                      args.foxglove, started)
    from fftsm_tools.launch.cpu_latency import CpuLatencyRequest

    with CpuLatencyRequest(0) as why_not:
        if why_not:
            print(f'fftsm run: {why_not}; idle CPUs may halt, and wake up slower',
                  file=sys.stderr)
        if args.mode == 'realtime':
            from fftsm_tools.launch.rt_means import fifo_refusal, means_line

            print(f'fftsm run: {means_line(True, fifo_refusal(), why_not)}', file=sys.stderr)
        return launch(scenario.duration, args.mode, params, out, domain, record,
                      not args.no_report, not args.quiet, not args.no_tf, args.start_timeout,
                      args.foxglove, started)
