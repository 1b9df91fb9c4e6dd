"""The stack's processes for one run: the recorder, the controller and the simulator
started behind a start gate (they import while the launcher validates), let through once
their parameter files are written, supervised until the end, a refusal, a divergence or
Ctrl-C, stopped in dependency order; then /tf added to the bag and the report written."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

from fftsm_tools.analysis.summary import summary_line, unrecorded_summary
from fftsm_tools.errors import ToolsError
from fftsm_tools.launch.params import write_params
from fftsm_tools.launch.processes import ChildProcess, StartGate
from fftsm_tools.launch.progress import Progress

#: The recorder's nice value (raising it needs no privilege).
RECORDER_NICE = 10
#: How often (wall s) the launcher looks at its children: the run's end is noticed this late
#: at most (it was 0.2 s, a sixth of the time from the simulator's end to the summary).
SUPERVISE_PERIOD_S = 0.05
#: Wall seconds the launcher waits for the simulator to start stepping (--start-timeout).
START_TIMEOUT_S = 60.0


class Prestarted(NamedTuple):
    """The stack's processes, started behind their start gate (:func:`prestart`)."""

    children: list[ChildProcess]
    sim: ChildProcess
    gate: StartGate
    out: Path
    #: The directories prestart made (``out/logs``, and ``out`` itself when it was new).
    made: tuple[Path, ...] = ()


def params_file(out: Path, node: str) -> Path:
    """Where a run in ``out`` keeps ``node``'s parameter file."""
    return out / 'params' / f'{node}.yaml'


def prestart(mode: str, out: Path, domain: int, record: bool) -> Prestarted:
    """Start the recorder (``record``), the controller and the simulator of a run in ``out``
    behind a start gate: they import their modules while the launcher validates the scenario
    and writes their parameter files, and start nothing of ROS until :func:`launch` opens the
    gate (or :func:`abandon` sends them home). Their command lines name the files to come."""
    from fftsm_msgs_py.contract import CONTROLLER_NODE, SIM_NODE
    from fftsm_tools.launch.procenv import fftsm_argv
    from fftsm_tools.launch.processes import RECORDER_GRACE_S, ChildProcess, StartGate, node_argv

    gate = StartGate()
    logs = out / 'logs'
    made = tuple(d for d in (logs, out) if not d.exists())
    children: list[ChildProcess] = []
    try:
        if record:
            argv = fftsm_argv('record', '--out', str(out / 'bag'))
            if mode == 'lockstep':
                argv.append('--use-sim-time')
            children.append(ChildProcess('recorder', argv, logs / 'recorder.log', domain,
                                         grace=RECORDER_GRACE_S, gate=gate))
            # Below the nodes in both modes (docs/performance.md): in real time it catches up
            # later; in lockstep it takes what has queued when the nodes wait for each other,
            # and preempts them less (recorded stepping 0.87x).
            # (never below the launcher's own: a nice launcher may not lower its child's)
            os.setpriority(os.PRIO_PROCESS, children[-1].proc.pid,
                           max(RECORDER_NICE, os.getpriority(os.PRIO_PROCESS, 0)))
        children.append(ChildProcess('controller', node_argv(
            'fftsm_controller', 'controller_node', '--params-file',
            str(params_file(out, CONTROLLER_NODE))), logs / 'controller.log', domain, gate=gate))
        sim = ChildProcess('sim', node_argv('fftsm_sim', 'sim_node', '--params-file',
                                            str(params_file(out, SIM_NODE))), logs / 'sim.log',
                           domain, gate=gate)
        children.append(sim)
    except BaseException:
        abandon(Prestarted(children, children[-1], gate, out, made) if children else None,
                gate)
        raise
    return Prestarted(children, sim, gate, out, made)


def abandon(started: Prestarted | None, gate: StartGate | None = None) -> None:
    """End the processes behind a gate that never opened (bad input, or Ctrl-C before the
    start), with their log files: nothing is left that looks like a run. They are killed,
    not signalled to stop: still importing, or waiting at the gate, none of them has started
    anything (and a SIGINT in an import would only print "interrupted" to its log)."""
    gate = started.gate if started is not None else gate
    if gate is not None:
        gate.give_up()
    for child in started.children if started is not None else ():
        child.kill()
        child.close_log()
        try:
            child.log_path.unlink()
        except OSError:
            pass
    for made in started.made if started is not None else ():
        try:
            made.rmdir()  # (only if nothing else is in it)
        except OSError:
            break


def launch(duration: float, mode: str, params: Mapping[str, Mapping[str, Any]], out: Path,
           domain: int, record: bool, report: bool, progress: bool, transforms: bool = True,
           start_timeout: float = START_TIMEOUT_S, live_port: int | None = None,
           stack: Prestarted | None = None) -> int:
    """Start (or, ``stack`` started by :func:`prestart`, let through the gate), supervise and stop
    the three processes; add /tf to the bag (``transforms``); write the report. The exit
    code."""
    from fftsm_msgs_py.contract import CONTROLLER_NODE, SIM_NODE
    from fftsm_msgs_py.runtime import REFUSED_EXIT

    for node, p in params.items():
        write_params(params_file(out, node), node, p)
    print(f'fftsm run: {mode} run of {params[SIM_NODE]["scenario"]} for {duration} s in {out} '
          f'(ROS_DOMAIN_ID={domain}; retune with: ROS_DOMAIN_ID={domain} fftsm param set '
          f'{CONTROLLER_NODE} k_a 1.0)', file=sys.stderr)
    interrupted = False

    def on_signal(signum: int, _frame: Any) -> None:
        nonlocal interrupted
        interrupted = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    if stack is None:
        stack = prestart(mode, out, domain, record)
    children, sim = stack.children, stack.sim
    stack.gate.open()
    bar = Progress(duration, progress, relay_domain=domain, live_port=live_port)
    failed: list[str] = []
    refused = False  # a node refused its configuration at start: its one line says why
    try:
        bar.start()
        started = time.monotonic()
        while not interrupted:
            bar.poll(SUPERVISE_PERIOD_S)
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
        codes = {child: child.stop() for child in reversed(children)}
        refusers = [c for c in reversed(children) if c in early and codes[c] == REFUSED_EXIT
                    and not stepped]
        for child, code in codes.items():
            if child in refusers:
                failed.append('start')
                refused = True
                last = [line for line in child.tail(5).splitlines() if line.strip()]
                print(f'fftsm run: the {child.name} refused its configuration: '
                      f'{last[-1] if last else "(its log is empty)"}', file=sys.stderr)
            elif refusers and child not in early and code in (-signal.SIGINT, 130):
                # Stopped while it was still starting (before its SIGINT handler: killed by
                # the signal, or the CLI's "interrupted", 130, for a KeyboardInterrupt in an
                # import on a loaded machine): the refusal is the news.
                pass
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
    from fftsm_tools.recording.tf import add_tf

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
        from fftsm_tools.figures.pool import default_workers

        report.write_report([out / 'bag'], out / 'report', scenario=scenario,
                            workers=default_workers())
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
