"""The flow of ``fftsm bench`` (docs/benchmark.md "How it runs"): the nominal scenario with
the common torque limit, every law tuned under one budget, each tuned law's nominal run and
its sweeps over the perturbations and the initial error, then the scores and the outputs.

Everything is stored as it finishes (the tuner's study databases, the studies' run records,
the nominal runs), so the same command resumes an interrupted bench and computes nothing
twice; with the same ``--seed`` the results are the same, whatever the workers.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, ClassVar, Self

import yaml

from fftsm_tools.errors import ToolsError
from fftsm_tools.studies.bench.perturbations import fractions as level_fractions
from fftsm_tools.studies.bench.plan import (
    INITIAL_ERROR,
    Sweep,
    initial_error_sweep,
    perturbation_sweep,
)
from fftsm_tools.studies.bench.scores import Nominal, effort, nominal_from_metrics
from fftsm_tools.studies.sweep.executors import DaskCluster, Executor, InProcess, LocalPool
from fftsm_tools.studies.sweep.results import RUNS_DIR, read_record, write_json
from fftsm_tools.studies.sweep.runs import RunTask, run_id

SETTINGS_JSON = 'settings.json'
NOMINAL_YAML = 'nominal.yaml'
#: The common torque limit's key path in a scenario (docs/plant.md, the actuator section).
TORQUE_LIMIT_PATH = ('plant', 'actuator', 'torque_limit')


@dataclass(frozen=True)
class BenchSettings:
    """What a bench is (its options)."""

    laws: tuple[str, ...]
    scenario: str  #: a scenario name or YAML path
    perturbations: tuple[str, ...]
    trials: int  #: the tuner's budget for every law
    levels: int
    seeds: int
    seed: int
    torque_limit: str | None  #: ``--torque-limit`` text (None: the URDF's effort limits)
    workers: int
    dask: str | None
    round_size: int = 8

    def identity(self) -> dict[str, Any]:
        """What the results depend on (not where they are computed)."""
        return {'laws': list(self.laws), 'scenario': self.scenario,
                'perturbations': list(self.perturbations), 'trials': self.trials,
                'levels': self.levels, 'seeds': self.seeds, 'seed': self.seed,
                'torque_limit': self.torque_limit, 'round': self.round_size}


@dataclass
class LawResult:
    """One law's part of the bench."""

    law: str
    base: Path  #: the scenario its sweeps start from
    tuned: bool  #: a feasible trial was found (else the law's default gains)
    tune_summary: dict[str, Any]
    nominal: Nominal
    sweeps: dict[str, Sweep] = field(default_factory=dict)


@dataclass
class BenchResult:
    settings: BenchSettings
    scenario_name: str
    torque_limit: tuple[float, ...]
    duration: float
    laws: dict[str, LawResult]
    records: dict[str, dict[str, Any]]  #: run id -> stored record (every sweep's)
    computed: int  #: runs and trials computed by this invocation
    wall_s: float


class Progress:
    """One bar over every trial and run on a terminal; a line per stage off it."""

    def __init__(self, total: int, done: int, tty: bool, quiet: bool) -> None:
        self.quiet = quiet
        self.total = total
        self.done = done
        self.bar: Any = None
        if tty and not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, desc='bench', unit='run',
                            file=sys.stderr, mininterval=0.5)

    def advance(self, count: int = 1) -> None:
        self.done += count
        if self.bar is not None:
            self.bar.update(count)

    def stage(self, text: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(text)
        elif not self.quiet:
            print(f'bench: {self.done}/{self.total} runs and trials; {text}', file=sys.stderr,
                  flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class Counting:
    """An executor that tells :class:`Progress` of every record another one yields."""

    name: ClassVar[str] = 'counting'

    def __init__(self, inner: Executor, progress: Progress) -> None:
        self.inner = inner
        self.batch = inner.batch
        self.progress = progress

    def run(self, tasks: Sequence[RunTask]) -> Any:
        for record in self.inner.run(tasks):
            self.progress.advance(1)
            yield record

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        return None


def check_out(out: Path, settings: BenchSettings) -> None:
    """``out`` is new, empty, or a bench's own directory with the same settings.

    Raises:
        ToolsError: a file, a non-empty directory of something else, or another bench.
    """
    if out.exists() and not out.is_dir():
        raise ToolsError(f'--out {str(out)!r} is a file, not a directory')
    marker = out / SETTINGS_JSON
    if out.is_dir() and any(out.iterdir()):
        if not marker.exists():
            raise ToolsError(f'--out {str(out)!r} is not empty and holds no fftsm bench: '
                             'choose a new or empty directory')
        stored = json.loads(marker.read_text(encoding='utf-8'))
        if stored != settings.identity():
            differs = sorted(k for k in settings.identity()
                             if stored.get(k) != settings.identity()[k])
            raise ToolsError(f'--out {str(out)!r} holds a bench with other settings (they '
                             f'differ in {", ".join(differs)}); give the same options to '
                             'resume it, or choose another directory')
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ToolsError(f'cannot use --out {str(out)!r}: {err.strerror or err}') from err
    marker.write_text(json.dumps(settings.identity(), indent=2) + '\n', encoding='utf-8')


def nominal_document(scenario: Any, limit: Sequence[float]) -> dict[str, Any]:
    """The bench's nominal scenario: the user's, its URDF path made absolute, a disturbance
    section always present (``{type: none}`` when it had none) and the common torque limit
    as the actuator's saturation (``plant.actuator.torque_limit``, N*m a joint)."""
    doc: dict[str, Any] = json.loads(json.dumps(scenario.document))
    robot = doc.get('robot')
    if isinstance(robot, dict) and isinstance(robot.get('urdf'), str) and \
            scenario.source is not None:
        urdf = str(robot['urdf'])
        if not urdf.startswith('package://') and not Path(urdf).is_absolute():
            robot['urdf'] = str((scenario.source.parent / urdf).resolve())
    plant = doc.setdefault('plant', {})
    if not plant.get('disturbance'):
        plant['disturbance'] = {'type': 'none'}
    actuator = dict(plant.get('actuator') or {})
    actuator['torque_limit'] = [float(x) for x in limit]
    plant['actuator'] = actuator
    return doc


def _write_yaml(path: Path, doc: Any) -> None:
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')


def _parse(doc: dict[str, Any], path: Path, what: str) -> Any:
    from fftsm_tools.scenario import ScenarioError, parse_scenario

    try:
        return parse_scenario(doc, path)
    except ScenarioError as err:
        raise ToolsError(f'{what}: {err}') from err


def _nominal_run(doc: dict[str, Any], path: Path, store: Path) -> Nominal:
    """The law's nominal run, headless, from the store when it holds this document's."""
    from fftsm_controller.law.gains import load_gains_yaml
    from fftsm_msgs_py.scenario_files import config_dir
    from fftsm_tools.headless.loop import run_headless

    key = run_id(doc, load_gains_yaml(config_dir() / 'controller.yaml'))
    try:
        stored = json.loads(store.read_text(encoding='utf-8'))
        if stored.get('id') == key:
            return Nominal(**stored['nominal'])
    except (OSError, ValueError, TypeError, KeyError):
        pass
    scenario = _parse(doc, path, str(path))
    try:
        result = run_headless(scenario)
    except Exception as err:  # the law refuses its tuned gains: a result, recorded
        nominal = Nominal('error', None, None, None, None, None, None)
        write_json(store, {'id': key, 'nominal': nominal.as_dict(),
                           'error': f'{type(err).__name__}: {err}'})
        return nominal
    series = result.series
    status = 'ok' if result.divergence is None else 'diverged'
    nominal = nominal_from_metrics(status, result.metrics, effort(series['t'], series['tau'])
                                   if status == 'ok' else None)
    write_json(store, {'id': key, 'nominal': nominal.as_dict()})
    return nominal


def _stored(sweep: Sweep) -> dict[str, dict[str, Any]]:
    records = {}
    for run in sweep.study.runs:
        record = read_record(sweep.out / RUNS_DIR / f'{run.run_id}.json', run.run_id)
        if record is not None:
            records[run.run_id] = record
    return records


def _executor(settings: BenchSettings) -> Executor:
    if settings.dask is not None:
        return DaskCluster(settings.dask)
    if settings.workers > 1:
        return LocalPool(settings.workers)
    return InProcess()


def run_bench(settings: BenchSettings, out: Path, quiet: bool = False,
              tty: bool | None = None, log: Callable[[str], None] | None = None) -> BenchResult:
    """Run (or resume) the bench into ``out``; the outputs are written by
    :func:`fftsm_tools.studies.bench.report.write_outputs`.

    Raises:
        ToolsError: bad input (a law, a scenario, a torque limit, a key this fftsm_sim does
            not read), found before anything long runs.
        KeyboardInterrupt: what finished is stored; the same call resumes.
    """
    from fftsm_tools.scenario import ScenarioError, load_scenario
    from fftsm_tools.studies.tuning.evaluators import evaluator_for
    from fftsm_tools.studies.tuning.outputs import tuned_document, write_outputs
    from fftsm_tools.studies.tuning.space import joint_inertias, search_space, torque_limit
    from fftsm_tools.studies.tuning.study import (
        OBJECTIVES,
        TuneSettings,
        document_digest,
        finished_trials,
        open_study,
        run_tune,
        trial_document,
    )

    start = time.perf_counter()
    say = log or (lambda text: None)
    try:
        scenario = load_scenario(settings.scenario)
    except ScenarioError as err:
        raise ToolsError(f'--scenario: {err}') from err
    n = scenario.robot.n
    limit = torque_limit(settings.torque_limit, scenario.robot.effort_limits(), n)
    spaces = {law: search_space(law, None, n, 'inertia', joint_inertias(scenario))
              for law in settings.laws}
    fractions = level_fractions(settings.levels)
    check_out(out, settings)
    nominal_doc = nominal_document(scenario, limit)
    nominal_path = out / NOMINAL_YAML
    _write_yaml(nominal_path, nominal_doc)
    _parse(nominal_doc, nominal_path, 'the nominal scenario with plant.actuator.torque_limit')
    tune_settings = {
        law: TuneSettings(scenario.name, document_digest(nominal_doc), space, limit,
                          OBJECTIVES[:1], 'tpe', settings.seed, max(10, settings.trials // 10))
        for law, space in spaces.items()}
    done_trials = 0
    for law, ts in tune_settings.items():
        if (out / 'tune' / law / 'study.db').exists():
            done_trials += min(settings.trials,
                               len(finished_trials(open_study(out / 'tune' / law, ts),
                                                   ts.space)))
    # (the sweeps' size is known once the tuned bases are: counted after the tuning)
    progress = Progress(settings.trials * len(spaces), done_trials,
                        sys.stderr.isatty() if tty is None else tty, quiet)
    computed = 0
    laws: dict[str, LawResult] = {}
    try:
        evaluator = evaluator_for(settings.workers, settings.dask)
        try:
            for law, ts in tune_settings.items():
                progress.stage(f'tuning {law}')
                seen = [0]

                def told(done: int, _total: int, _best: Any, seen: list[int] = seen) -> None:
                    progress.advance(max(0, min(done, settings.trials) - seen[0]))
                    seen[0] = max(seen[0], done)

                law_out = out / 'tune' / law
                before = len(finished_trials(open_study(law_out, ts), ts.space))
                seen[0] = min(before, settings.trials)
                result = run_tune(ts, nominal_doc, nominal_path, law_out, settings.trials,
                                  evaluator, settings.round_size, told)
                computed += result.run_now
                summary = write_outputs(result, nominal_doc, nominal_path, law_out, plots=False)
                if result.interrupted:
                    raise KeyboardInterrupt
                best = result.best
                tuned = best is not None and best.outcome.feasible
                if tuned and best is not None:
                    doc = tuned_document(nominal_doc, nominal_path, ts.space, best)
                else:
                    doc = trial_document(nominal_doc, ts.space, ts.space.defaults())
                    doc['description'] = (f'{doc.get("description", "")} [law {law}, default '
                                          'gains: fftsm tune found no feasible trial]').strip()
                    say(f'fftsm bench: {law}: no feasible trial in {settings.trials}; the law '
                        'keeps its default gains')
                base = out / 'bases' / f'{law}.yaml'
                base.parent.mkdir(exist_ok=True)
                _write_yaml(base, doc)
                (out / 'nominal').mkdir(exist_ok=True)
                laws[law] = LawResult(law, base, tuned, summary,
                                      _nominal_run(doc, base, out / 'nominal' / f'{law}.json'))
        finally:
            evaluator.close()
        progress.stage('planning the sweeps')
        for law, lr in laws.items():
            doc = yaml.safe_load(lr.base.read_text(encoding='utf-8'))
            for kind in settings.perturbations:
                lr.sweeps[kind] = perturbation_sweep(
                    law, kind, lr.base, doc, fractions, settings.seeds, settings.seed,
                    out / 'runs' / law / kind)
            lr.sweeps[INITIAL_ERROR] = initial_error_sweep(
                law, lr.base, settings.seed, out / 'runs' / law / INITIAL_ERROR)
        sweeps = [s for lr in laws.values() for s in lr.sweeps.values()]
        stored = [len(_stored(s)) for s in sweeps]
        progress.total += sum(s.runs for s in sweeps)
        progress.advance(sum(stored))
        from fftsm_tools.studies.sweep.runner import run_study

        with _executor(settings) as executor:
            counting = Counting(executor, progress)
            for sweep, had in zip(sweeps, stored, strict=True):
                progress.stage(f'{sweep.law} / {sweep.kind}')
                outcome = run_study(sweep.study, sweep.out, executor=counting, progress=False,
                                    plots=False)
                computed += outcome.executed
                if had + outcome.executed < sweep.runs:
                    say(f'fftsm bench: {sweep.law}/{sweep.kind}: '
                        f'{sweep.runs - had - outcome.executed} runs not computed (a worker '
                        'failed); the same command computes them')
    finally:
        progress.close()
    records: dict[str, dict[str, Any]] = {}
    for sweep in sweeps:
        records.update(_stored(sweep))
    return BenchResult(settings, scenario.name, tuple(limit), float(scenario.duration), laws,
                       records, computed, time.perf_counter() - start)
