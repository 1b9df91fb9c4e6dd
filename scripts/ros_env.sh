#!/usr/bin/env bash
# Keep DDS on this machine (network rule): loopback discovery only and a per-run domain id.
# Sourced by ./run-main, ./run-tests and .ci/run. An explicit ROS_DOMAIN_ID is kept; otherwise
# the id is one no other fftsm process here holds, as fftsm_msgs_py.domain_lease leases them:
# an exclusive flock on one file per id (1-101), held by this shell and whatever it runs or
# execs (the descriptor is inherited), released when the last of them ends.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    _fftsm_leases="${TMPDIR:-/tmp}/fftsm-domains-$(id -u)"
    mkdir -p -m 700 "$_fftsm_leases"
    for _fftsm_i in $(seq 0 100); do
        _fftsm_id=$(( ($$ + _fftsm_i) % 101 + 1 ))
        exec {_fftsm_fd}>>"$_fftsm_leases/$_fftsm_id.lock"
        if flock -n "$_fftsm_fd"; then
            export ROS_DOMAIN_ID="$_fftsm_id"
            break
        fi
        exec {_fftsm_fd}>&-
    done
    # (every id held: the old pid-derived one, which may be shared)
    export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
    unset _fftsm_leases _fftsm_i _fftsm_id
fi
# A parent from another environment must not hand its ROS-wheels guard to our interpreter.
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
