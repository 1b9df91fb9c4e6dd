#!/usr/bin/env bash
# Keep DDS on this machine (network rule): loopback discovery only and a per-run domain id.
# Sourced by ./run-main, ./run-tests and .ci/run. An explicit ROS_DOMAIN_ID is kept.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
# A parent from another environment must not hand its ROS-wheels guard to our interpreter.
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
