"""A process that interprets its kernels (fftsm_msgs_py.kernel_mode: the launcher of
``fftsm run``) validates as the compiled kernels do, and never loads numba.

Each mode runs in a fresh process (the choice is made once per process): both validate the same
scenarios and ``--set`` values, and the test compares the parameter files and the refusals
they give, whole.
"""

from __future__ import annotations

import json
import subprocess
import sys

from repo_paths import ROOT

ROBOTS = ROOT / 'test' / 'data' / 'robots'
#: (scenario, --set values): the paper's four cases, three other arms, and refusals of the
#: law's gains and of unknown parameters of either node.
CASES = [
    ('paper_case1', []), ('paper_case2', []), ('paper_case3', []), ('paper_case4', []),
    (str(ROBOTS / 'arm6.yaml'), []), (str(ROBOTS / 'arm7_mimic_gripper.yaml'), []),
    (str(ROBOTS / 'arm7_gripper_disturbed.yaml'), ['controller_node.k_a=2.5']),
    ('paper_case1', ['controller_node.k_a=-1']),
    ('paper_case1', ['controller_node.s1=1.5', 'controller_node.s2=0.2']),
    ('paper_case2', ['controller_node.no_such_gain=1']),
    ('paper_case3', ['fftsm_sim.no_such_parameter=1']),
]

_VALIDATE = """
import json, sys
if sys.argv[1] == 'interpret':
    from fftsm_msgs_py import kernel_mode
    assert kernel_mode.interpret()
from fftsm_tools.errors import ToolsError
from fftsm_tools.launch.params import node_parameters, parse_sets
from fftsm_tools.scenario import ScenarioError, load_scenario
out = []
for name, sets in json.loads(sys.argv[2]):
    try:
        scenario = load_scenario(name, 1.0)
        out.append(node_parameters(name, scenario, 'lockstep', 1.0, parse_sets(sets), True))
    except (ScenarioError, ToolsError) as err:
        out.append(f'{type(err).__name__}: {err}')
from fftsm_msgs_py import jit
print(json.dumps({'results': out, 'numba': 'numba' in sys.modules,
                  'interpreted': jit.INTERPRETED}, sort_keys=True, default=repr))
"""


def _validate(mode: str) -> dict[str, object]:
    proc = subprocess.run([sys.executable, '-c', _VALIDATE, mode, json.dumps(CASES)],
                          capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(proc.stdout)  # type: ignore[no-any-return]


def test_interpreted_kernels_validate_as_the_compiled_ones_without_numba() -> None:
    compiled, interpreted = _validate('compile'), _validate('interpret')
    assert compiled['interpreted'] is False and compiled['numba'] is True
    assert interpreted['interpreted'] is True and interpreted['numba'] is False
    assert interpreted['results'] == compiled['results']
    results = compiled['results']
    assert isinstance(results, list)
    # (the cases do what they are there for: seven accepted, four refused)
    assert [isinstance(r, str) for r in results] == [False] * 7 + [True] * 4, results


def _printed(code: str) -> list[str]:
    """The words ``code`` prints, run in a fresh process."""
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          check=True).stdout.split()


def test_the_choice_is_made_once_when_the_first_kernel_module_is_imported() -> None:
    code = ('from fftsm_msgs_py import jit, kernel_mode\n'
            'from fftsm_msgs_py.finite import all_finite\n'
            'import numpy as np\n'
            'print(kernel_mode.interpret(), jit.INTERPRETED, type(jit.power).__name__,'
            ' all_finite(np.array([1.0, np.inf])))')
    # too late: compiled it stays
    assert _printed(code) == ['False', 'False', 'CPUDispatcher', 'False']
    code = ('from fftsm_msgs_py import kernel_mode\n'
            'print(kernel_mode.interpret())\n'
            'from fftsm_msgs_py import jit\n'
            'from fftsm_msgs_py.finite import all_finite\n'
            'import numpy as np, sys\n'
            'print(jit.INTERPRETED, type(jit.power).__name__, all_finite(np.ones(3)),'
            ' all_finite(np.array([1.0, np.nan])), "numba" in sys.modules)')
    assert _printed(code) == ['True', 'True', 'function', 'True', 'False', 'False']
