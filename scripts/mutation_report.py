"""Write a cosmic-ray session's report into a folder (scripts/mutation.sh calls it).

    python scripts/mutation_report.py SESSION.sqlite OUT_DIR --config NAME --commit HASH
        --wall-time SECONDS [--since HASH]

OUT_DIR gets ``summary.json`` (the counts), ``report.txt`` (every mutant and its outcome) and
``survivors.txt`` (the survivors, each with its diff). The mutants are listed in a fixed
order (module, line, column, operator, occurrence) and without cosmic-ray's random job ids,
so two runs of one commit give the same files but for the date and the wall time.
"""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path
from typing import Any

from cosmic_ray.work_db import WorkDB, use_db
from cosmic_ray.work_item import TestOutcome, WorkerOutcome, WorkItem, WorkResult


def _key(item: WorkItem) -> tuple[Any, ...]:
    m = item.mutations[0]
    return (str(m.module_path), m.start_pos, m.operator_name, m.occurrence)


def _where(item: WorkItem) -> str:
    m = item.mutations[0]
    return f'{m.module_path}:{m.start_pos[0]}:{m.start_pos[1]} {m.operator_name} {m.occurrence}'


def _outcome(result: WorkResult | None) -> str:
    if result is None:
        return 'pending'
    if result.worker_outcome == WorkerOutcome.SKIPPED:
        return f'left out ({result.output})'
    if result.test_outcome == TestOutcome.KILLED and result.output == 'timeout':
        return 'timeout'
    return str(result.test_outcome.value if result.test_outcome else result.worker_outcome.value)


def summarize(session: Path) -> tuple[dict[str, Any], list[tuple[WorkItem, WorkResult | None]]]:
    """The counts of a session, and its mutants with their results in a fixed order."""
    with use_db(str(session), WorkDB.Mode.open) as db:
        results = dict(db.results)
        items = sorted(db.work_items, key=_key)
    rows = [(item, results.get(item.job_id)) for item in items]
    outcomes = [_outcome(result) for _, result in rows]
    left_out: dict[str, int] = {}
    for outcome in outcomes:
        if outcome.startswith('left out'):
            reason = outcome[len('left out (') : -1]
            left_out[reason] = left_out.get(reason, 0) + 1
    counts = {
        'mutants': len(rows),
        'left_out': sum(left_out.values()),
        'left_out_by': dict(sorted(left_out.items())),
        'run': sum(o in ('killed', 'survived', 'incompetent', 'timeout') for o in outcomes),
        'killed': outcomes.count('killed'),
        'timeouts': outcomes.count('timeout'),
        'incompetent': outcomes.count('incompetent'),
        'survived': outcomes.count('survived'),
        'pending': outcomes.count('pending'),
        'other': sum(o in ('exception', 'abnormal', 'no-test', 'normal') for o in outcomes),
    }
    return counts, rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('session', type=Path)
    parser.add_argument('out', type=Path)
    parser.add_argument('--config', required=True, help="the config's path, as given")
    parser.add_argument('--commit', required=True, help='the full hash of the commit mutated')
    parser.add_argument('--since', default=None, help='the full hash of --since REV, if given')
    parser.add_argument('--wall-time', type=float, required=True, help='seconds of the run')
    args = parser.parse_args()
    counts, rows = summarize(args.session)
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {
        'config': args.config,
        'commit': args.commit,
        'since': args.since,
        'date': datetime.date.today().isoformat(),
        **counts,
        'wall_time_s': round(args.wall_time),
    }
    (args.out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    with open(args.out / 'report.txt', 'w') as report:
        for item, result in rows:
            report.write(f'{_where(item)}: {_outcome(result)}\n')
    with open(args.out / 'survivors.txt', 'w') as survivors:
        for item, result in rows:
            if _outcome(result) == 'survived':
                assert result is not None
                survivors.write(f'{_where(item)}\n{result.diff}\n\n')
    run, killed = counts['run'], counts['killed'] + counts['timeouts']
    score = f'{100 * killed / run:.1f} %' if run else '-'
    print(
        f"{counts['mutants']} mutants, {counts['left_out']} left out, {run} run: {killed} killed "
        f"({score}, {counts['timeouts']} by timeout), {counts['survived']} survived, "
        f"{counts['incompetent']} incompetent; {round(args.wall_time)} s"
    )


if __name__ == '__main__':
    main()
