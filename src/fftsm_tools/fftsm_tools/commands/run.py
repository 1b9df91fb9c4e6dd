"""``fftsm run``: the launcher (what ``ros2 launch`` would do for the stack), the main job.

Starts the recorder, the controller and the simulator as separate processes with parameter
files generated from the scenario (plus ``--set`` overrides), shows the simulation progress,
stops everything cleanly at the end or on Ctrl-C (the controller first deactivated through its
lifecycle: one zero-torque command, then none), and writes the report of the recorded bag.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from fftsm_tools.argtypes import int_at_least, positive_float
from fftsm_tools.errors import ToolsError
from fftsm_tools.live_view import DEFAULT_PORT
from fftsm_tools.run_summary import summary_line, unrecorded_summary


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
           'min_subscribers': 2 if record else 1, 'start_delay': START_DELAY_S, **tuning[0],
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
    if explicit is not None:
        return explicit
    env = os.environ.get('ROS_DOMAIN_ID', '')
    return int(env) if env.isdigit() else 1 + os.getpid() % 100


#: Off a terminal: a progress line this often (wall s).
PROGRESS_LINE_PERIOD_S = 5.0
#: The recorder's nice value in real time (raising it needs no privilege).
RECORDER_NICE = 10
#: Wall seconds the simulator waits, once its start checks pass, before its first state.
START_DELAY_S = 0.1
#: Wall seconds the launcher waits for the simulator to start stepping (--start-timeout).
START_TIMEOUT_S = 60.0
#: Wall seconds the launcher gives the controller to deactivate on Ctrl-C.
DEACTIVATE_TIMEOUT_S = 3.0


class Progress:
    """Simulation progress from the simulator's /diagnostics (sim_time_s): a tqdm bar on a
    terminal, a plain line every PROGRESS_LINE_PERIOD_S elsewhere (a pipe, a CI log)."""

    def __init__(self, duration: float, enabled: bool, relay_domain: int | None = None,
                 live_port: int | None = None) -> None:
        self.duration = duration
        self._live_port = live_port  # serve a Foxglove live view on it (--foxglove)
        self._live: Any = None
        self.sim_time = 0.0
        self.sim_counters: dict[str, str] | None = None  # the simulator's latest diagnostics
        self.stepping = False  # the simulator's diagnostics say it has begun stepping
        self.refusal = ''  # the controller's diagnostics say why it refused its robot
        self.divergence: Any = None  # the controller's, once its diagnostics say it diverged
        self.enabled = enabled
        self._relay_domain = relay_domain  # serve fftsm param calls of this domain
        self._relay: Any = None
        self._lines = enabled and not sys.stderr.isatty()
        self._next_line = time.monotonic() + PROGRESS_LINE_PERIOD_S
        self._bar: Any = None
        self._node: Any = None
        self._executor: Any = None

    def start(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray

        from fftsm_msgs_py.contract import CONTROLLER_NODE, DESCRIPTION_REJECTED
        from fftsm_msgs_py.diagnostics import DIAGNOSTICS, counters_from_message

        rclpy.init(args=[], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        from rclpy.experimental import EventsExecutor

        self._node = rclpy.create_node('fftsm_run_progress')

        from fftsm_msgs_py.divergence import Divergence

        def on_diag(msg: DiagnosticArray) -> None:
            controller = counters_from_message(msg, '/controller_node')
            if controller and self.divergence is None:
                self.divergence = Divergence.from_fields(controller)
            counters = counters_from_message(msg, '/sim_node')
            if counters:
                self.sim_counters = counters
            if counters and 'sim_time_s' in counters:
                self.sim_time = float(counters['sim_time_s'])
                self.stepping = self.stepping or 'wall_time_s' in counters
            for status in msg.status:  # (a model it refused: the simulator never starts)
                if status.name == f'/{CONTROLLER_NODE}' and \
                        status.message.startswith(DESCRIPTION_REJECTED):
                    self.refusal = f'{CONTROLLER_NODE}: {status.message}'

        self._node.create_subscription(DiagnosticArray, DIAGNOSTICS, on_diag, 10)
        self._executor = EventsExecutor()
        self._executor.add_node(self._node)
        if self._relay_domain is not None:
            from fftsm_tools.param_client import relay_handler
            from fftsm_tools.param_relay import Relay, socket_path

            try:
                self._relay = Relay(socket_path(self._relay_domain),
                                    relay_handler(self._node, self._executor))
            except OSError as err:  # fftsm param then joins the graph itself
                print(f'fftsm run: no parameter relay ({err}); fftsm param will use DDS',
                      file=sys.stderr)
        if self._live_port is not None:
            from fftsm_tools.live_view import LiveView
            from fftsm_tools.param_client import NodeParameters

            try:
                self._live = LiveView(self._node, self._live_port, parameters=NodeParameters(
                    self._node, self._executor))
            except Exception as err:  # (foxglove's own error types) the run goes on without it
                print(f'fftsm run: no live view on port {self._live_port}: {err}',
                      file=sys.stderr)
            else:
                print(f'fftsm run: live view for the Foxglove app on '
                      f'ws://127.0.0.1:{self._live.port}', file=sys.stderr)
        if self.enabled and not self._lines:
            from tqdm import tqdm

            self._bar = tqdm(total=self.duration, unit='sim s', desc='fftsm run',
                             bar_format='{l_bar}{bar}| {n:.2f}/{total:.2f} sim s '
                             '[{elapsed}<{remaining}]')

    def poll(self, seconds: float) -> None:
        from rclpy.task import Future

        if self._executor is None:
            time.sleep(seconds)
            return
        if self._live is not None:
            self._live.poll()
        if self._relay is None:
            self._executor.spin_until_future_complete(Future(), timeout_sec=seconds)
        else:  # slices, so that a relayed fftsm param call waits 20 ms at most
            end = time.monotonic() + seconds
            while (left := end - time.monotonic()) > 0:
                self._executor.spin_until_future_complete(Future(), timeout_sec=min(left, 0.02))
                self._relay.serve()
        if self._bar is not None:
            self._bar.n = min(self.sim_time, self.duration)
            self._bar.refresh()
        elif self._lines and time.monotonic() >= self._next_line:
            self._next_line = time.monotonic() + PROGRESS_LINE_PERIOD_S
            print(f'fftsm run: t = {min(self.sim_time, self.duration):.2f} of '
                  f'{self.duration:g} sim s', file=sys.stderr, flush=True)

    def deactivate_controller(self, timeout: float = DEACTIVATE_TIMEOUT_S) -> str:
        """Deactivate the controller through its lifecycle services (it sends one zero-torque
        command and stops commanding): what came of it, in words ('' when it was not
        active)."""
        if self._node is None:
            return ''
        from fftsm_msgs_py.contract import CONTROLLER_NODE
        from fftsm_tools.lifecycle_client import LifecycleClient

        client = LifecycleClient(self._node, self._executor, f'/{CONTROLLER_NODE}')
        deadline = time.monotonic() + timeout
        try:
            label, _ = client.state(deadline)
            if label != 'active':
                return ''
            if client.change('deactivate', deadline):
                return 'the controller is deactivated (one zero-torque command)'
            return 'the controller refused to deactivate (its log says why)'
        except ToolsError as err:
            return f'the controller was not deactivated: {err}'

    def close(self) -> None:
        import rclpy

        if self._bar is not None:
            self._bar.close()
        if self._relay is not None:
            self._relay.close()
        if self._live is not None:
            self._live.close()
        if self._executor is not None:
            self._executor.shutdown()
            self._node.destroy_node()
            rclpy.try_shutdown()


def run(args: argparse.Namespace) -> int:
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
    stamp = _dt.datetime.now().strftime('%Y%m%d_%H%M%S')
    out: Path = args.out or Path('runs') / f'{stamp}_{scenario.name}'
    if (out / 'bag').exists():
        print(f'fftsm run: {out / "bag"} exists; choose another --out', file=sys.stderr)
        return 2
    domain = pick_domain_id(args.domain_id)
    # The launcher's own progress subscriber obeys the network rule too.
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    if args.no_rt_tuning:
        if args.mode == 'realtime':
            from fftsm_tools.rt_means import means_line

            print(f'fftsm run: {means_line(False, "", "")}', file=sys.stderr)
        return launch(scenario.duration, args.mode, params, out, domain, record,
                      not args.no_report, not args.quiet, not args.no_tf, args.start_timeout,
                      args.foxglove)
    from fftsm_tools.cpu_latency import CpuLatencyRequest

    with CpuLatencyRequest(0) as why_not:
        if why_not:
            print(f'fftsm run: {why_not}; idle CPUs may halt, and wake up slower',
                  file=sys.stderr)
        if args.mode == 'realtime':
            from fftsm_tools.rt_means import fifo_refusal, means_line

            print(f'fftsm run: {means_line(True, fifo_refusal(), why_not)}', file=sys.stderr)
        return launch(scenario.duration, args.mode, params, out, domain, record,
                      not args.no_report, not args.quiet, not args.no_tf, args.start_timeout,
                      args.foxglove)


def launch(duration: float, mode: str, params: Mapping[str, Mapping[str, Any]], out: Path,
           domain: int, record: bool, report: bool, progress: bool, transforms: bool = True,
           start_timeout: float = START_TIMEOUT_S, live_port: int | None = None) -> int:
    """Start, supervise and stop the three processes; add /tf to the bag (``transforms``);
    write the report. The exit code."""
    from fftsm_msgs_py.contract import CONTROLLER_NODE, SIM_NODE
    from fftsm_msgs_py.runtime import REFUSED_EXIT
    from fftsm_tools.procenv import fftsm_argv
    from fftsm_tools.processes import ChildProcess, node_argv

    files = {node: write_params(out / 'params' / f'{node}.yaml', node, p)
             for node, p in params.items()}
    logs = out / 'logs'
    print(f'fftsm run: {mode} run of {params[SIM_NODE]["scenario"]} for {duration} s in {out} '
          f'(ROS_DOMAIN_ID={domain}; retune with: ROS_DOMAIN_ID={domain} fftsm param set '
          f'{CONTROLLER_NODE} k_a 1.0)', file=sys.stderr)
    children: list[ChildProcess] = []
    sim: ChildProcess | None = None
    interrupted = False

    def on_signal(signum: int, _frame: Any) -> None:
        nonlocal interrupted
        interrupted = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    bar = Progress(duration, progress, relay_domain=domain, live_port=live_port)
    failed: list[str] = []
    refused = False  # a node refused its configuration at start: its one line says why
    try:
        if record:
            argv = fftsm_argv('record', '--out', str(out / 'bag'))
            if mode == 'lockstep':
                argv.append('--use-sim-time')
            children.append(ChildProcess('recorder', argv, logs / 'recorder.log', domain))
            if mode == 'realtime':  # below the nodes: it catches up later (docs/performance.md)
                os.setpriority(os.PRIO_PROCESS, children[-1].proc.pid, RECORDER_NICE)
        children.append(ChildProcess('controller', node_argv(
            'fftsm_controller', 'controller_node', '--params-file',
            str(files[CONTROLLER_NODE])), logs / 'controller.log', domain))
        sim = ChildProcess('sim', node_argv('fftsm_sim', 'sim_node', '--params-file',
                                            str(files[SIM_NODE])), logs / 'sim.log', domain)
        children.append(sim)
        bar.start()
        started = time.monotonic()
        while not interrupted:
            bar.poll(0.2)
            if sim.returncode is not None or bar.divergence is not None:
                break
            if bar.refusal and not bar.stepping:
                failed.append('start')
                refused = True
                print(f'fftsm run: the controller refused its configuration: {bar.refusal}',
                      file=sys.stderr)
                break
            dead = [c for c in children if c.returncode is not None]
            if dead:
                break
            if not bar.stepping and time.monotonic() - started > start_timeout and \
                    not logged_stepping(sim.log_path):
                failed.append('start')
                print(f'fftsm run: the simulator has not started stepping after '
                      f"{start_timeout:g} s (see --start-timeout); stopping. The nodes' last "
                      'log lines:', file=sys.stderr)
                for child in children:
                    print(f'--- {child.name} ({child.log_path}):\n{child.tail(4)}',
                          file=sys.stderr, end='')
                break
    finally:
        if interrupted:  # the controller stops commanding before the stack stops
            said = bar.deactivate_controller()
            if said:
                print(f'fftsm run: {said}', file=sys.stderr)
        bar.close()
        # A child that ended on its own, other than the simulator at the end of its duration,
        # died; every child is then stopped in dependency order: the simulator, the
        # controller, the recorder last so that it keeps all the others published.
        early = [c for c in children if c.returncode is not None
                 and not (c is sim and c.returncode == 0)]
        stepped = bar.stepping or (sim is not None and logged_stepping(sim.log_path))
        for child in reversed(children):
            code = child.stop()
            if child in early and code == REFUSED_EXIT and not stepped:
                failed.append('start')
                refused = True
                last = [line for line in child.tail(5).splitlines() if line.strip()]
                print(f'fftsm run: the {child.name} refused its configuration: '
                      f'{last[-1] if last else "(its log is empty)"}', file=sys.stderr)
            elif child in early or code != 0:
                failed.append(child.name)
                print(f'fftsm run: {child.name} exited with code {code}; last log lines '
                      f'({child.log_path}):\n{child.tail(15)}', file=sys.stderr)
        for s, handler in previous.items():
            signal.signal(s, handler)
    if interrupted:
        print('fftsm run: interrupted; the bag is finalised', file=sys.stderr)
    if record and transforms and 'start' not in failed:  # (nothing was stepped)
        add_transforms(out / 'bag')
    if record and report and 'start' not in failed:
        write_report(out, str(params[SIM_NODE]['scenario']))
    elif record and 'start' not in failed:
        print_bag_summary(out / 'bag')
    elif 'start' not in failed:
        print(f'fftsm run: {unrecorded_summary(bar.sim_counters, sim.log_path if sim else None)}',
              file=sys.stderr)
    if refused:
        return REFUSED_EXIT
    if bar.divergence is not None and not failed:
        from fftsm_msgs_py.divergence import EXIT_DIVERGED

        print(f'fftsm run: {bar.divergence.line()}', file=sys.stderr)
        return EXIT_DIVERGED
    return 1 if failed else (130 if interrupted else 0)


def add_transforms(bag: Path) -> None:
    """``fftsm bag add-tf`` on the bag just recorded (no original kept): a bag opened in a 3D
    view shows the arm. A bag it cannot extend is left as it is, with the reason."""
    from fftsm_tools.bag_tf import add_tf

    try:
        result = add_tf(bag, keep_original=False)
    except ToolsError as err:
        print(f'fftsm run: no /tf added: {err}', file=sys.stderr)
        return
    print(f'fftsm run: /tf added to the bag ({result.tf_messages} messages)', file=sys.stderr)


def logged_stepping(log: Path) -> bool:
    """Whether the simulator's log says it has begun stepping (the launcher's own evidence
    when its progress subscriber has not heard the simulator)."""
    from fftsm_msgs_py.contract import SIM_STEPPING_LOG

    try:
        with log.open('r', encoding='utf-8', errors='replace') as f:
            return SIM_STEPPING_LOG in f.read(1 << 16)  # (it is among the first lines)
    except OSError:
        return False


def write_report(out: Path, scenario: str | None = None) -> None:
    """``fftsm report out/bag --out out/report`` (in process); ``scenario``: the name its
    ``metrics.json`` gives (the bag does not record it)."""
    try:
        from fftsm_tools import report
    except ImportError:
        print('fftsm run: the report module is not available; bag left at '
              f'{out / "bag"}', file=sys.stderr)
        return
    try:
        print(f'fftsm run: writing the report of {out / "bag"} ...', file=sys.stderr)
        report.write_report([out / 'bag'], out / 'report', scenario=scenario)
        metrics = json.loads((out / 'report' / 'metrics.json').read_text(encoding='utf-8'))
        print(f'fftsm run: {summary_line(metrics)}; report in {out / "report"}/index.html',
              file=sys.stderr)
    except ToolsError as err:
        print(f'fftsm run: no report: {err}', file=sys.stderr)


def print_bag_summary(bag: Path) -> None:
    """The summary line of a run recorded without a report (``--no-report``): its metrics
    read from the bag (what ``fftsm report`` would put in ``metrics.json``)."""
    from fftsm_tools import report

    try:
        metrics = report.metrics_document(report.read_bag(bag))
    except ToolsError as err:
        print(f'fftsm run: no summary: {err}', file=sys.stderr)
        return
    print(f'fftsm run: {summary_line(metrics)}; no report (fftsm report {bag} writes it)',
          file=sys.stderr)
