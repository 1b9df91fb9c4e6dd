"""How a parameter value is written in the generated ROS parameter YAMLs and docs tables
(``config/controller.yaml``, ``config/sim.yaml``, ``docs/*parameters.md``), and the command
that prints or regenerates them."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from pathlib import Path

from fftsm_msgs_py.param_spec import ParamValue


def yaml_text(value: ParamValue) -> str:
    """``value`` as YAML text: booleans ``true``/``false``, strings quoted, integers as
    integers, every other number as a float (so ``1.0`` stays a double parameter), lists
    element-wise."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, list | tuple):
        return '[' + ', '.join(yaml_text(v) for v in value) + ']'
    if isinstance(value, int):
        return repr(value)
    return repr(float(value))


def generator_main(prog: str, files: Sequence[tuple[str, Callable[[], str]]],
                   argv: Sequence[str] | None = None) -> int:
    """``python -m PKG.params [--write REPO]``: print the first file's text (the YAML), or
    write every ``(path under the workspace, text)`` of ``files``."""
    names = ' and '.join(path for path, _ in files)
    parser = argparse.ArgumentParser(
        prog=prog, description=f'Print or regenerate {names} from the parameter schema.')
    parser.add_argument('--write', type=Path, metavar='REPO',
                        help='write the files under this workspace root')
    args = parser.parse_args(argv)
    if args.write is None:
        print(files[0][1](), end='')
        return 0
    for path, text in files:
        (args.write / path).write_text(text(), encoding='utf-8')
    return 0


# --- value rules shared by both nodes' schemas (fftsm_sim.params, fftsm_controller.params) ---


def cpu_list_rule(value: object) -> str | None:
    """Why ``value`` is not a CPU list in taskset syntax (``cpu_affinity``), or None."""
    from fftsm_msgs_py.errors import InterfaceError
    from fftsm_msgs_py.runtime import parse_cpu_list

    try:
        parse_cpu_list(value)
    except InterfaceError as err:
        return str(err)
    return None
