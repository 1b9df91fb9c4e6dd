"""Domain ids held one process at a time (fftsm_msgs_py.domain_lease): two processes never
hold the same id, a released or dead holder's id is free again."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fftsm_msgs_py import domain_lease
from fftsm_msgs_py.domain_lease import DOMAINS, lease_domain_id, release

HOLD = """
import sys, time
from pathlib import Path
from fftsm_msgs_py.domain_lease import lease_domain_id
print(lease_domain_id(Path(sys.argv[1]), int(sys.argv[2])), flush=True)
time.sleep(float(sys.argv[3]))
"""


def _holder(folder: Path, start: int, hold_s: float = 30.0) -> tuple[subprocess.Popen[str], int]:
    proc = subprocess.Popen([sys.executable, '-c', HOLD, str(folder), str(start), str(hold_s)],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    return proc, int(proc.stdout.readline())


def test_a_domain_another_process_holds_is_not_given_until_it_is_gone(tmp_path: Path) -> None:
    proc, theirs = _holder(tmp_path, start=4)
    try:
        assert theirs == DOMAINS[4]
        mine = lease_domain_id(tmp_path, start=4)  # the same start: the next id
        assert mine == DOMAINS[5]
        release(mine, tmp_path)
    finally:
        proc.kill()
        proc.wait()
    # Killed, the holder's lock went with it.
    again = lease_domain_id(tmp_path, start=4)
    assert again == theirs
    release(again, tmp_path)


def test_one_process_never_takes_an_id_twice_and_a_released_one_is_free(tmp_path: Path) -> None:
    first = lease_domain_id(tmp_path, start=0)
    second = lease_domain_id(tmp_path, start=0)
    assert (first, second) == (DOMAINS[0], DOMAINS[1])
    release(first, tmp_path)
    assert lease_domain_id(tmp_path, start=0) == first
    release(first, tmp_path)
    release(second, tmp_path)


def test_an_id_held_in_one_folder_does_not_hide_it_in_another(tmp_path: Path) -> None:
    # The test process holds an id in the user's folder (test/conftest.py) while these tests
    # lease from their own: that id must still be free there (when it was not, these tests
    # failed whenever the process's own id was one they expected).
    mine = lease_domain_id(tmp_path / 'user', start=0)
    assert lease_domain_id(tmp_path / 'test', start=0) == mine == DOMAINS[0]
    assert domain_lease.held(tmp_path / 'user') == domain_lease.held(tmp_path / 'test') == [mine]
    release(mine, tmp_path / 'test')
    assert domain_lease.held(tmp_path / 'test') == []
    assert domain_lease.held(tmp_path / 'user') == [mine]
    release(mine, tmp_path / 'user')
    assert domain_lease.held(tmp_path / 'user') == []


def test_the_search_wraps_around_and_says_when_every_id_is_held(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(domain_lease, 'DOMAINS', range(7, 10))
    proc, theirs = _holder(tmp_path, start=2)  # (the holder has the real range: id 3)
    try:
        held = [lease_domain_id(tmp_path, start=2) for _ in range(3)]
        assert held == [9, 7, 8]
        with pytest.raises(RuntimeError, match='every ROS domain id 7-9 is held'):
            lease_domain_id(tmp_path, start=2)
    finally:
        for domain in held:
            release(domain, tmp_path)
        proc.kill()
        proc.wait()
    assert theirs == 3


def test_the_shell_set_up_leases_like_the_python_side(tmp_path: Path) -> None:
    # scripts/ros_env.sh (./run-main, ./run-tests, .ci/run) takes its id from the same lock
    # files: with every id but one held here, it must take that one, and hold it while the
    # shell (or what it runs) lives.
    import os

    from repo_paths import ROOT

    folder = tmp_path / f'fftsm-domains-{os.getuid()}'
    held = [lease_domain_id(folder, start=0) for _ in range(len(DOMAINS) - 1)]
    free = (set(DOMAINS) - set(held)).pop()
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    env['TMPDIR'] = str(tmp_path)
    shell = subprocess.Popen(['bash', '-c', f'source {ROOT / "scripts" / "ros_env.sh"}; '
                              'echo "$ROS_DOMAIN_ID"; exec sleep 30'], env=env,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert shell.stdout is not None
        assert int(shell.stdout.readline()) == free
        for domain in held:
            release(domain, folder)
        mine = lease_domain_id(folder, start=DOMAINS.index(free))  # its turn: taken, skipped
        assert mine != free
        release(mine, folder)
    finally:
        shell.kill()
        shell.wait()
    # An explicit id is kept as it is.
    out = subprocess.run(['bash', '-c', f'source {ROOT / "scripts" / "ros_env.sh"}; '
                          'echo "$ROS_DOMAIN_ID"'], env={**env, 'ROS_DOMAIN_ID': '7'},
                         capture_output=True, text=True, check=True).stdout
    assert out == '7\n'
