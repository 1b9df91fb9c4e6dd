"""Run a committed report's survivors again, against the tests of today's HEAD.

    python scripts/mutation_recheck.py SURVIVORS.txt CONFIG.toml OUT.json --commit HASH

scripts/mutation.sh CONFIG --recheck calls it in its throw-away worktree of HEAD (the current
directory): each survivor's diff of ``docs/mutation/<config>/survivors.txt`` is applied in
turn, the config's test command run, and the diff taken back. OUT.json gets the commit, the
survivors read, those the tests now kill and those that still live (with where they are):
the tests written after a full run are checked against its survivors in minutes, where a
second full run takes as long as the first. A module moved since the report's commit (git's
rename detection) has its survivors applied where it now is.
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import subprocess
import time
import tomllib
from pathlib import Path

WHERE = re.compile(r'^(\S+):(\d+):(\d+) (\S+) (\d+)$', re.M)


def survivors(text: str) -> list[tuple[str, str]]:
    """(where, unified diff) of each survivor of a survivors.txt."""
    marks = list(WHERE.finditer(text))
    out = []
    ends = [m.start() for m in marks[1:]] + ([len(text)] if marks else [])
    for mark, end in zip(marks, ends, strict=True):
        body = text[mark.end() : end]
        diff = body.split('--- mutation diff ---\n', 1)[1].strip('\n') + '\n'
        out.append((mark.group(0), diff))
    return out


def renames(commit: str, repo: Path = Path()) -> dict[str, str]:
    """Old path -> new path of every file git finds renamed between ``commit`` and HEAD."""
    listing = subprocess.run(['git', 'diff', '-M', '--name-status', '--diff-filter=R', commit,
                              'HEAD'], cwd=repo, capture_output=True, text=True,
                             check=True).stdout
    return dict(line.split('\t')[1:3] for line in listing.splitlines() if line.strip())


def moved(diff: str, paths: dict[str, str]) -> str:
    """``diff`` with its file headers following ``paths`` (old -> new): a report names the files
    of its commit, and a survivor of a module moved since is applied where it now is."""
    def follow(header: re.Match[str]) -> str:
        return header.group(1) + paths.get(header.group(2), header.group(2))
    head, hunks = diff.split('\n@@', 1) if '\n@@' in diff else (diff, None)
    head = re.sub(r'^((?:---|\+\+\+) [ab]/)(\S+)', follow, head, flags=re.M)
    return head if hunks is None else f'{head}\n@@{hunks}'


def by_content(diff: str) -> tuple[str, str, str] | None:
    """``(path, old text, new text)`` of a one-hunk diff, for a diff that ``patch`` refuses.

    cosmic-ray makes its diffs from ``source.split('\\n')``, which gives a file that ends with
    a newline one more, empty, line: a mutant of the last line has that phantom line removed
    and added again, and ``patch`` finds no such line. As text, the phantom line is only the
    file's last newline, so the hunk's old text is found as it is (None for a diff of several
    hunks)."""
    lines = diff.splitlines()
    hunks = [i for i, line in enumerate(lines) if line.startswith('@@')]
    heads = [line[len('+++ b/'):] for line in lines if line.startswith('+++ b/')]
    if len(hunks) != 1 or len(heads) != 1:
        return None
    body = lines[hunks[0] + 1:]
    old = [line[1:] for line in body if line[:1] in (' ', '-')]
    new = [line[1:] for line in body if line[:1] in (' ', '+')]
    return heads[0], '\n'.join(old), '\n'.join(new)


def replace_once(path: Path, old: str, new: str) -> bool:
    """Replace ``old`` by ``new`` in ``path`` if it occurs exactly once."""
    text = path.read_text()
    if text.count(old) != 1:
        return False
    path.write_text(text.replace(old, new))
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('survivors', type=Path)
    parser.add_argument('config', type=Path)
    parser.add_argument('out', type=Path)
    parser.add_argument('--commit', required=True)
    args = parser.parse_args()
    config = tomllib.loads(args.config.read_text())['cosmic-ray']
    command, timeout = shlex.split(config['test-command']), float(config['timeout'])
    started = time.monotonic()
    killed, living, unapplied = [], [], []
    paths = renames(args.commit)
    for where, original in survivors(args.survivors.read_text()):
        diff = moved(original, paths)
        patch = ['patch', '-p1', '-s', '--no-backup-if-mismatch']
        content = None
        if subprocess.run(patch, input=diff, text=True, capture_output=True).returncode:
            content = by_content(diff)
            if content is None or not replace_once(Path(content[0]), content[1], content[2]):
                unapplied.append(where)
                continue
        try:
            run = subprocess.run(command, capture_output=True, timeout=timeout)
            dead = run.returncode != 0
        except subprocess.TimeoutExpired:
            dead = True
        if content is None:
            subprocess.run([*patch, '-R'], input=diff, text=True, check=True,
                           capture_output=True)
        elif not replace_once(Path(content[0]), content[2], content[1]):
            raise SystemExit(f'mutation_recheck: cannot take back {where} from {content[0]}')
        (killed if dead else living).append(where)
        print(f"{'killed' if dead else 'survives'}: {where}", flush=True)
    result = {'commit': args.commit, 'survivors': len(killed) + len(living) + len(unapplied),
              'killed': len(killed), 'surviving': len(living), 'not_applied': unapplied,
              'still_surviving': living, 'wall_time_s': round(time.monotonic() - started)}
    args.out.write_text(json.dumps(result, indent=2) + '\n')
    print(f"{result['survivors']} survivors: {len(killed)} now killed, {len(living)} survive, "
          f'{len(unapplied)} not applied; {result["wall_time_s"]} s')


if __name__ == '__main__':
    main()
