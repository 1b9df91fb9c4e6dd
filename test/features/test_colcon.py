"""The workspace is a correct ament_python workspace: colcon builds it, and the installed
executables (what ``ros2 run`` starts on a ROS 2 install) run and talk to each other."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from repo_paths import ROOT

from fftsm_tools.launch.processes import ChildProcess

REPO = ROOT
PACKAGES = ('fftsm_msgs_py', 'fftsm_controller', 'fftsm_sim', 'fftsm_tools')

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_colcon_build_yields_ros2_run_executables_that_start_and_talk(tmp_path: Path) -> None:
    colcon = Path(sys.executable).with_name('colcon')
    build = subprocess.run(
        [str(colcon), 'build', '--base-paths', str(REPO / 'src'), '--build-base',
         str(tmp_path / 'build'), '--install-base', str(tmp_path / 'install')],
        cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    install = tmp_path / 'install'
    for package, executable in (('fftsm_sim', 'sim_node'),
                                ('fftsm_controller', 'controller_node'),
                                ('fftsm_tools', 'fftsm')):
        assert (install / package / 'lib' / package / executable).is_file()
    share = install / 'fftsm_sim' / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'fftsm_sim').is_file()
    assert (share / 'fftsm_sim' / 'urdf' / 'fftsm_arm.urdf').is_file()
    assert (share / 'fftsm_sim' / 'config' / 'sim.yaml').is_file()
    assert (install / 'fftsm_tools' / 'share' / 'fftsm_tools' / 'config' / 'scenarios'
            / 'paper_case1.yaml').is_file()

    # What local_setup.sh would export: the installed packages come first on the path.
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(
        str(install / p / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}'
            / 'site-packages') for p in PACKAGES)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(str(install / p) for p in PACKAGES)
    where = subprocess.run([sys.executable, '-c', 'import fftsm_sim; print(fftsm_sim.__file__)'],
                           env=env, capture_output=True, text=True, check=True)
    assert where.stdout.startswith(str(install)), where.stdout

    def run(package: str, executable: str, *ros_args: str) -> ChildProcess:
        return ChildProcess(executable, [str(install / package / 'lib' / package / executable),
                                         '--ros-args', *ros_args],
                            tmp_path / f'{executable}.log', env=env)

    ctl = run('fftsm_controller', 'controller_node', '--params-file',
              str(install / 'fftsm_controller' / 'share' / 'fftsm_controller' / 'config'
                  / 'controller.yaml'), '-p', 'use_sim_time:=true')
    sim = run('fftsm_sim', 'sim_node', '--params-file',
              str(share / 'fftsm_sim' / 'config' / 'sim.yaml'), '-p', 'duration:=0.2')
    try:
        assert sim.wait(120.0) == 0, sim.tail()
    finally:
        sim.stop()
        assert ctl.stop() == 0, ctl.tail()
    assert 'steps 200, missed_commands 0' in sim.tail(5)
