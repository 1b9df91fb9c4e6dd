#!/usr/bin/env bash
# Mutation testing with cosmic-ray (docs/testing.md): every mutant of a config's modules
# against that config's tests. It mutates a throw-away copy of HEAD (a git worktree), never
# this checkout: commit first. The report goes to docs/mutation/<config>/ (summary.json: the
# counts, the commit, the wall time; report.txt: every mutant; survivors.txt: the survivors
# with their diffs), to be committed: docs/testing.md's figures are read from it (a test).
# A full run takes from 8 min (contract) to hours (law_rest, codecs) on 2 cores: docs/testing.md
# gives each config's.
# Usage: bash scripts/mutation.sh [CONFIG.toml] [--since REV]
# (config/mutation/law.toml by default; the others are in config/mutation/).
# --since REV mutates only the lines changed since REV (cosmic-ray's git filter): the run
# that follows a full one, after a change to the modules it covers; its report goes to
# docs/mutation/<config>-since-<rev>/.
# --recheck runs the survivors of the committed docs/mutation/<config>/survivors.txt again,
# against HEAD's tests (minutes), and writes docs/mutation/<config>/recheck.json.
# --resume goes on with the run of that config (and --since) that was cut short, of the commit
# it began with, whatever HEAD is now: a run keeps its session in .mutation/<name>/ (not
# committed) until its report is written. Its wall time sums its parts, each from its start to
# the session's last write (so a part ended by a reboot counts up to its last mutant).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$root/scripts/venv.sh"
source "$root/scripts/ros_env.sh"
since=''
recheck=''
resume=''
args=()
while [ $# -gt 0 ]; do
    case "$1" in
        --since) since="$(git -C "$root" rev-parse "$2")"; shift 2 ;;
        --recheck) recheck=1; shift ;;
        --resume) resume=1; shift ;;
        *) args+=("$1"); shift ;;
    esac
done
given="$(realpath "${args[0]:-$root/config/mutation/law.toml}")"  # (the config as given)
config="$given"
config_shown="$(realpath --relative-base="$root" "$config")"
name="$(basename "$config" .toml)${since:+-since-${since:0:7}}"  # the reports' names
state="$root/.mutation/$name"  # the run's session, its config, its commit and its parts
if [ -n "$resume" ]; then
    if [ ! -f "$state/session.sqlite" ]; then
        echo "mutation.sh: no run of $name to resume ($state/session.sqlite)" >&2
        exit 2
    fi
    commit="$(cat "$state/commit")"
    # The part before ends at the session's last write; this one begins now.
    printf ' %s\n%s' "$(stat -c %Y "$state/session.sqlite")" "$(date +%s)" >> "$state/parts"
    echo "resuming the run of $name at ${commit:0:7}"
else
    commit="$(git -C "$root" rev-parse HEAD)"
    if [ -n "$(git -C "$root" status --porcelain --untracked-files=no)" ]; then
        echo "note: uncommitted changes are not mutated: the run is of HEAD ${commit:0:7}" >&2
    fi
fi
work="$(mktemp -d)"
trap 'git -C "$root" worktree remove --force "$work/tree" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git -C "$root" worktree add --detach "$work/tree" "$commit" >/dev/null
if [ -z "$resume" ] && [ -z "$recheck" ]; then
    rm -rf "$state"
    mkdir -p "$state"
    echo "$commit" > "$state/commit"
    cp "$config" "$state/config.toml"  # the config as given, even when HEAD's differs
    printf %s "$(date +%s)" > "$state/parts"  # "start end" a line; the last one open
fi
config="$state/config.toml"
cd "$work/tree"
# The copy's packages before the editable installs of this checkout.
export PYTHONPATH="$PWD/src/fftsm_msgs_py:$PWD/src/fftsm_controller:$PWD/src/fftsm_sim:$PWD/src/fftsm_tools"
export PATH="$root/.venv/bin:$PATH"
# The law's kernels run as the plain Python they are written in: numba would compile every
# mutant afresh (its cache keys on the file), a few seconds each; the source, and so what a
# mutant changes, is the same (docs/testing.md).
export NUMBA_DISABLE_JIT=1
if [ -n "$recheck" ]; then
    python "$root/scripts/mutation_recheck.py" "$root/docs/mutation/$name/survivors.txt" \
        "$given" "$root/docs/mutation/$name/recheck.json" --commit "$commit"
    exit 0
fi
session="$state/session.sqlite"
if [ -z "$resume" ]; then
    cosmic-ray init "$config" "$session"
    cr-filter-operators "$session" "$config"
    if [ -n "$since" ]; then
        printf '\n[cosmic-ray.filters.git-filter]\nbranch = "%s"\n' "$since" >> "$config"
        cr-filter-git --config "$config" "$session"
    fi
    cosmic-ray baseline "$config" 2>&1 | tail -3
fi
cosmic-ray exec "$config" "$session"
out="$root/docs/mutation/$name"
python "$root/scripts/mutation_report.py" "$session" "$out" --config "$config_shown" \
    --commit "$commit" ${since:+--since "$since"} \
    --wall-time "$(awk -v now="$(date +%s)" '{ t += (NF == 2 ? $2 : now) - $1 } END { print t }' \
                   "$state/parts")"
rm -rf "$state"
echo "report: $out/ (summary.json, report.txt: every mutant, survivors.txt: with their diffs)"
