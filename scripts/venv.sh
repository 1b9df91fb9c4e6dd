#!/usr/bin/env bash
# Create (or reuse, when already current) the project-local virtual environment .venv and install
# the pinned dependencies of requirements.txt plus the four workspace packages (editable).
# Sourced by ./run-main and ./run-tests; safe to run on its own: `bash scripts/venv.sh`.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
python="${PYTHON:-python3}"

if ! command -v "$python" >/dev/null 2>&1; then
    echo "fftsm set-up: '$python' not found; install Python >= 3.11 (or set PYTHON=...)" >&2
    exit 1
fi
if ! "$python" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)'; then
    echo "fftsm set-up: Python >= 3.11 is required, '$python' is $("$python" -V 2>&1)" >&2
    exit 1
fi

# The environment is current when it was built from exactly these inputs.
want="$(cd "$root" && cat requirements.txt src/*/setup.py src/*/package.xml | sha256sum | cut -d' ' -f1)"
want="$want $("$python" -c 'import sys; print(sys.version.split()[0])')"
stamp="$venv/.fftsm-stamp"
if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return 0 2>/dev/null || exit 0
fi

echo "fftsm set-up: building $venv (first run, or requirements changed; a few minutes) ..." >&2
rm -rf "$venv"
if ! "$python" -m venv "$venv"; then
    echo "fftsm set-up: '$python -m venv' failed; on Debian/Ubuntu install python3-venv" >&2
    exit 1
fi
# Clear the ROS wheels' re-exec guard so that the new interpreter sets up its own library path.
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
# Quiet when it works, complete when it does not: pip's output goes to a log, printed whole
# on a failure.
log="$venv/setup.log"
step() {
    echo "fftsm set-up: $1" >&2
    shift
    if ! "$@" >>"$log" 2>&1; then
        echo "fftsm set-up: failed: $*" >&2
        cat "$log" >&2
        echo "fftsm set-up: the log above is also in $log" >&2
        exit 1
    fi
}
pip_install() { "$venv/bin/python" -m pip install --disable-pip-version-check "$@"; }
step 'pip, setuptools, wheel' pip_install 'pip==26.3' 'setuptools==79.0.1' 'wheel==0.45.1'
step 'requirements.txt (ROS 2 Jazzy wheels, Pinocchio, rosbags, ...)' \
    pip_install -r "$root/requirements.txt"
step 'the four workspace packages (editable)' pip_install --no-deps --no-build-isolation \
    -e "$root/src/fftsm_msgs_py" -e "$root/src/fftsm_controller" \
    -e "$root/src/fftsm_sim" -e "$root/src/fftsm_tools"
echo "$want" > "$stamp"
echo "fftsm set-up: done; the CLI is $venv/bin/fftsm (pip's log: $log)" >&2
