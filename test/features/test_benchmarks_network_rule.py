"""Every benchmark that starts DDS keeps it on this machine, in a domain of its own: on
import it sets loopback discovery and leases a domain id (benchmarks/ros_domain.py), as the
tests and the launcher do. Before, the benchmarks derived the id from their process id (or
fixed it), which can be a test's leased id or another benchmark's."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from repo_paths import ROOT

BENCHMARKS = ROOT / 'benchmarks'
#: The benchmarks that start DDS themselves (rclpy in their own process, or the nodes), and
#: those that say they do; `fftsm run` leases its own domain (docs/testing.md).
STARTS_DDS = sorted(p.stem for p in BENCHMARKS.glob('bench_*.py')
                    if any(word in p.read_text(encoding='utf-8')
                           for word in ('rclpy', 'node_argv', 'diagnostics_watch',
                                        'keep_dds_local')))

_IMPORT = """
import importlib.util, json, os, sys
sys.path.insert(0, sys.argv[1])
spec = importlib.util.spec_from_file_location('bench', sys.argv[2])
module = importlib.util.module_from_spec(spec)
spec.loader.exec_module(module)
from fftsm_msgs_py import domain_lease
print(json.dumps({'domain': os.environ.get('ROS_DOMAIN_ID'),
                  'range': os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE'),
                  'held': domain_lease.held()}))
"""


def test_the_benchmarks_that_start_dds_are_found() -> None:
    assert {'bench_dds_roundtrip', 'bench_ros', 'bench_time_to_result', 'bench_recording',
            'bench_soak', 'bench_live_view'} <= set(STARTS_DDS)


@pytest.mark.parametrize('name', STARTS_DDS)
def test_a_benchmark_leases_its_domain_and_keeps_discovery_on_loopback(name: str) -> None:
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    out = subprocess.run([sys.executable, '-c', _IMPORT, str(BENCHMARKS),
                          str(BENCHMARKS / f'{name}.py')], env=env, cwd=ROOT,
                         capture_output=True, text=True, check=True, timeout=120).stdout
    seen = json.loads(out.splitlines()[-1])
    assert seen['range'] == 'LOCALHOST'
    assert seen['domain'] is not None and seen['held'] == [int(seen['domain'])], seen
    # (a domain given by the shell, as scripts/ros_env.sh holds one, is kept)
    env['ROS_DOMAIN_ID'] = '77'
    out = subprocess.run([sys.executable, '-c', _IMPORT, str(BENCHMARKS),
                          str(BENCHMARKS / f'{name}.py')], env=env, cwd=ROOT,
                         capture_output=True, text=True, check=True, timeout=120).stdout
    assert json.loads(out.splitlines()[-1])['domain'] == '77'
