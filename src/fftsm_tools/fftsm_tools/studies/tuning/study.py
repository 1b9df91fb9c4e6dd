"""A budgeted search over a law's gains (``fftsm tune``, docs/tuning.md), on Optuna.

The study lives in an SQLite file in the output directory (Optuna's RDB storage): an
interrupted study resumes where it stopped, and a finished trial is never run again. The
driver asks the sampler for a round of trials, has an evaluator run them (stepped together,
on this process, local workers or Dask), and tells the sampler their objectives and
constraints in trial order; with a seed the whole study is repeatable, whatever the workers.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from fftsm_tools.errors import ToolsError
from fftsm_tools.studies.tuning.evaluators import Evaluator
from fftsm_tools.studies.tuning.space import SearchSpace
from fftsm_tools.studies.tuning.trials import TrialOutcome, TrialTask

#: The SQLite file of the study in the output directory.
STUDY_DB = 'study.db'
STUDY_NAME = 'fftsm-tune'
#: The objectives (all minimised): single-objective searches the first alone.
OBJECTIVES: tuple[str, ...] = ('settling_time', 'peak_torque', 'torque_total_variation')
SAMPLERS: tuple[str, ...] = ('tpe', 'random')


@dataclass(frozen=True)
class TuneSettings:
    """What a study is: changing any of it makes another study (refused in the same DIR)."""

    scenario_name: str
    scenario_digest: str  #: of the base scenario document
    space: SearchSpace
    torque_limit: tuple[float, ...]  #: per joint (N*m)
    objectives: tuple[str, ...]
    sampler: str
    seed: int
    startup_trials: int  #: random trials before the sampler models the results

    def identity(self) -> dict[str, Any]:
        """The stored identity of the study (JSON)."""
        return {
            'scenario': self.scenario_name, 'scenario_digest': self.scenario_digest,
            'law': self.space.law,
            'space': [[d.name, d.low, d.high, d.log] for d in self.space.dimensions],
            'fixed': {k: list(v) if isinstance(v, list | tuple) else v
                      for k, v in self.space.fixed.items()},
            'torque_limit': list(self.torque_limit), 'objectives': list(self.objectives),
            'sampler': self.sampler, 'seed': self.seed, 'startup_trials': self.startup_trials,
        }


def document_digest(document: Mapping[str, Any]) -> str:
    """A short stable hash of a scenario document."""
    text = json.dumps(document, sort_keys=True, default=str, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:16]


@dataclass
class TrialRecord:
    """A finished trial: its number, sampled point, gains and outcome."""

    number: int
    params: dict[str, float]
    gains: dict[str, Any]
    outcome: TrialOutcome


@dataclass
class TuneResult:
    settings: TuneSettings
    trials: list[TrialRecord]
    run_now: int  #: trials computed by this invocation
    wall_s: float
    interrupted: bool = False
    best: TrialRecord | None = field(default=None)


def _sampler(settings: TuneSettings) -> Any:
    import optuna

    if settings.sampler == 'random':
        return optuna.samplers.RandomSampler(seed=settings.seed)

    def constraints(trial: Any) -> Sequence[float]:
        return list(trial.user_attrs.get('constraints', (0.0, 0.0, 0.0)))

    with warnings.catch_warnings():
        warnings.simplefilter('ignore')  # (multivariate and constant_liar are "experimental")
        return optuna.samplers.TPESampler(
            seed=settings.seed, n_startup_trials=settings.startup_trials, multivariate=True,
            constant_liar=True, constraints_func=constraints)


def open_study(out: Path, settings: TuneSettings) -> Any:
    """The study in ``out/study.db``: created, or loaded when it is this same study.

    Raises:
        ToolsError: ``out`` holds a study of another scenario, law, space or settings.
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out.mkdir(parents=True, exist_ok=True)
    existed = (out / STUDY_DB).exists()
    storage = _storage(out / STUDY_DB)
    directions: list[Literal['minimize', 'maximize']] = ['minimize'] * len(settings.objectives)
    identity = settings.identity()
    if existed:
        try:
            study = optuna.load_study(study_name=STUDY_NAME, storage=storage,
                                      sampler=_sampler(settings))
        except Exception as err:  # not a study of ours, or not a database at all
            raise ToolsError(f'--out {str(out)!r}: {STUDY_DB} is not an fftsm tune study '
                             f'({type(err).__name__}: {err}); choose another directory') from err
        stored = study.user_attrs.get('identity')
        if stored != identity:
            differs = sorted(k for k in identity if (stored or {}).get(k) != identity[k])
            raise ToolsError(f'--out {str(out)!r} holds a study with other settings (they '
                             f'differ in {", ".join(differs)}); choose another directory to '
                             'start a new study, or give the same options to resume it')
        return study
    study = optuna.create_study(study_name=STUDY_NAME, storage=storage, directions=directions,
                                sampler=_sampler(settings))
    study.set_user_attr('identity', identity)
    start = starting_point(settings.space)
    if start is not None:  # trial 0: the law's own gains (the paper's), where they are inside
        study.enqueue_trial(start)
    return study


def starting_point(space: SearchSpace) -> dict[str, float] | None:
    """The law's default gains as a point of ``space`` (trial 0 of a new study: a search
    then never does worse than the defaults), None when a default lies outside a range the
    user narrowed."""
    point = space.defaults()
    if all(d.low <= point[d.name] <= d.high for d in space.dimensions):
        return point
    return None


def _storage(path: Path) -> Any:
    """Optuna's SQLite storage at ``path``, in write-ahead-log mode without a sync at every
    commit: Optuna commits each sampled value, and a synchronous commit took 15 ms here (a
    study of 200 trials spent most of a minute in them). A commit still survives the process
    being killed (Ctrl-C, a crash); only a power cut may lose the last trials."""
    import optuna
    import sqlalchemy

    storage = optuna.storages.RDBStorage(f'sqlite:///{path}')

    def pragmas(connection: Any, _record: Any) -> None:
        cursor = connection.cursor()
        cursor.execute('PRAGMA journal_mode=WAL')
        cursor.execute('PRAGMA synchronous=NORMAL')
        cursor.close()

    sqlalchemy.event.listen(storage.engine, 'connect', pragmas)
    storage.engine.dispose()  # (connections made before the listener: none are kept)
    return storage


def _distributions(space: SearchSpace) -> dict[str, Any]:
    from optuna.distributions import FloatDistribution

    return {d.name: FloatDistribution(d.low, d.high, log=d.log) for d in space.dimensions}


def finished_trials(study: Any, space: SearchSpace) -> list[TrialRecord]:
    """The study's finished trials, in trial order."""
    from optuna.trial import TrialState

    records = []
    for trial in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        outcome = trial.user_attrs.get('outcome')
        if outcome is None:
            continue
        records.append(TrialRecord(trial.number, dict(trial.params),
                                   space.controller_values(trial.params),
                                   TrialOutcome(outcome)))
    return records


def _requeue_interrupted(study: Any) -> int:
    """Trials an interrupted invocation asked for but did not finish: failed, and their
    points queued again (so the resumed study runs them, and repeats no finished trial)."""
    from optuna.trial import TrialState

    stale = study.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING))
    for trial in stale:
        if trial.state == TrialState.RUNNING:
            study.tell(trial.number, state=TrialState.FAIL)
            study.enqueue_trial(dict(trial.params), skip_if_exists=False)
    return len(stale)


def best_trial(trials: Sequence[TrialRecord], objectives: Sequence[str]
               ) -> TrialRecord | None:
    """The feasible trial with the shortest settling time (then the lowest peak torque, then
    the earliest); when none is feasible, the one closest to feasible: the smallest sum of
    constraint violations (docs/tuning.md), then the earliest."""
    if not trials:
        return None
    feasible = [t for t in trials if t.outcome.feasible]
    if feasible:
        return min(feasible, key=lambda t: (*t.outcome.objectives(OBJECTIVES[:2]), t.number))
    return min(trials, key=lambda t: (t.outcome.violation, t.number))


def run_tune(settings: TuneSettings, base: Mapping[str, Any], source: Path | None, out: Path,
             trials: int, evaluator: Evaluator, round_size: int,
             progress: Callable[[int, int, TrialRecord | None], None] | None = None,
             ) -> TuneResult:
    """Run the study in ``out`` until it has ``trials`` finished trials.

    ``base`` is the scenario document; each trial is it with the sampled gains under
    ``controller.<space.target>`` (and ``controller.law``). ``round_size`` trials are asked for
    and run together at a time. ``progress(done, total, best)`` is told after each round.
    A KeyboardInterrupt ends the loop: the finished trials are kept (``interrupted``).
    """
    start = time.perf_counter()
    study = open_study(out, settings)
    _requeue_interrupted(study)
    space = settings.space
    distributions = _distributions(space)
    done = finished_trials(study, space)
    run_now = 0
    interrupted = False
    try:
        while len(done) < trials:
            size = min(round_size, trials - len(done))
            asked = [study.ask(distributions) for _ in range(size)]
            tasks = [TrialTask(t.number, trial_document(base, space, t.params), None
                               if source is None else str(source), settings.torque_limit)
                     for t in asked]
            outcomes = evaluator.evaluate(tasks)
            for trial, values in zip(asked, outcomes, strict=True):
                outcome = TrialOutcome(values)
                trial.set_user_attr('outcome', _plain(values))
                trial.set_user_attr('constraints', list(outcome.constraints()))
                study.tell(trial, outcome.objectives(settings.objectives))
                done.append(TrialRecord(trial.number, dict(trial.params),
                                        space.controller_values(trial.params), outcome))
                run_now += 1
            if progress is not None:
                progress(len(done), trials, best_trial(done, settings.objectives))
    except KeyboardInterrupt:
        interrupted = True
    done.sort(key=lambda t: t.number)
    result = TuneResult(settings, done, run_now, time.perf_counter() - start, interrupted)
    result.best = best_trial(done, settings.objectives)
    return result


def trial_document(base: Mapping[str, Any], space: SearchSpace, params: Mapping[str, float]
                   ) -> dict[str, Any]:
    """The scenario document of a trial: ``base`` with the law and the point's gains."""
    controller = dict(base['controller'])
    values = space.controller_values(params)
    controller['law'] = space.law
    if space.target == 'gains':
        controller['gains'] = {**dict(controller.get('gains') or {}), **values}
        controller['law_options'] = {}
    else:  # (a baseline's per-joint scales are shared gains: under controller.gains)
        from fftsm_tools.studies.tuning.space import shared_gain_names

        shared = {k: v for k, v in values.items() if k in shared_gain_names(space.law)}
        if shared:
            controller['gains'] = {**dict(controller.get('gains') or {}), **shared}
        controller['law_options'] = {k: v for k, v in values.items() if k not in shared}
    return {**base, 'controller': controller}


def _plain(values: Mapping[str, Any]) -> dict[str, Any]:
    """An outcome as JSON values (non-finite floats as None)."""
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v
            for k, v in values.items()}


def print_line(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
