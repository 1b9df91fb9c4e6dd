#!/usr/bin/env bash
# Debian packages the test suite needs beyond Python, installed once where the set-up may
# (root, apt-get): chromium, whose headless mode renders a report's replay as a browser would
# (test_report.py). Sourced by ./run-tests; a no-op once installed. Elsewhere it says why, and
# that one check skips with the reason.
if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "fftsm set-up: chromium (Debian package, for the report replay check) ..." >&2
        apt_log="${TMPDIR:-/tmp}/fftsm-apt.log"
        install_chromium() {
            DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends chromium
        }
        if ! { install_chromium || { apt-get update -q && install_chromium; }; } \
                >"$apt_log" 2>&1; then
            echo "fftsm set-up: chromium could not be installed (log: $apt_log); the replay" \
                 "rendering check will skip" >&2
        fi
    else
        echo "fftsm set-up: chromium is not installed, and this user cannot install it" \
             "(apt-get install chromium); the replay rendering check will skip" >&2
    fi
fi
