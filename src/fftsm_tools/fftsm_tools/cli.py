"""The ``fftsm`` command: one entry point, one module per subcommand.

Each subcommand module exposes ``register(subparsers)``, which adds its parser and sets
``func`` (a callable taking the parsed namespace and returning an exit code). Modules import
their heavy dependencies (rclpy, pinocchio, matplotlib) inside ``func`` so that ``fftsm --help``
stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

# Subcommand -> its module, in the order ``fftsm --help`` lists them.
COMMANDS: dict[str, str] = {
    'fixed-time': 'fftsm_tools.studies.fixed_time',
    'simulate': 'fftsm_tools.commands.simulate',
    'reproduce': 'fftsm_tools.commands.reproduce',
    'compare': 'fftsm_tools.commands.compare',
    'run': 'fftsm_tools.commands.run',
    'record': 'fftsm_tools.commands.record',
    'sweep': 'fftsm_tools.commands.sweep',
    'tune': 'fftsm_tools.commands.tune',
    'bench': 'fftsm_tools.commands.bench',
    'bag': 'fftsm_tools.commands.bag',
    'report': 'fftsm_tools.commands.report',
    'param': 'fftsm_tools.commands.param',
    'lifecycle': 'fftsm_tools.commands.lifecycle',
}
SUBCOMMANDS: tuple[str, ...] = tuple(COMMANDS.values())


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The whole CLI, or with ``command`` only that subcommand's module (a retune with
    ``fftsm param`` then does not import numpy and the other commands: a third of a second
    on a loaded machine)."""
    parser = argparse.ArgumentParser(
        prog='fftsm',
        description='Adaptive fast fixed-time sliding-mode control of a free-floating space '
        'manipulator: simulations, the ROS 2 stack, recordings and reports.',
    )
    sub = parser.add_subparsers(title='commands', metavar='COMMAND', required=True, dest='command')
    for name in ([COMMANDS[command]] if command in COMMANDS else SUBCOMMANDS):
        importlib.import_module(name).register(sub)
    return parser


#: Commands that build the law and the plant only to check their input, never to step them:
#: their kernels run as plain Python, and numba is not loaded (fftsm_msgs_py.kernel_mode).
VALIDATES_ONLY = frozenset({'run'})
#: Commands whose --out directory holds exactly one invocation's output (fftsm_tools.outputs).
CLAIMS_OUT = frozenset({'simulate', 'reproduce', 'compare', 'fixed-time', 'report'})
#: Every command that writes into its --out: a place it cannot write is refused before it
#: computes anything (outputs.check_writable; claim checks it for CLAIMS_OUT).
WRITES_OUT = CLAIMS_OUT | {'run', 'record', 'sweep', 'tune', 'bench'}


def main(argv: Sequence[str] | None = None) -> int:
    # Network rule: unless the user chose a discovery range, every fftsm command (and every
    # child it starts) keeps DDS on this machine.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    # OpenMP threads (Pinocchio's abaInParallel in batched runs) sleep at a barrier instead of
    # spinning: on a machine other work shares, spinning threads made batched studies 10-15
    # times slower (docs/sweeps.md). Read when the OpenMP runtime loads, so set it first.
    os.environ.setdefault('OMP_WAIT_POLICY', 'PASSIVE')
    # Unless the user has a Fast DDS profile: participants announce every 0.2 s, not 3 s.
    from fftsm_msgs_py.dds_profile import use_default_profile
    from fftsm_msgs_py.runtime import enable_fault_tracebacks

    use_default_profile()
    # A command killed by a signal (the recorder under `fftsm run` among them: its stderr is
    # its log) leaves every thread's Python traceback, as the nodes do.
    enable_fault_tracebacks()
    words = list(sys.argv[1:] if argv is None else argv)
    if words and words[0] in VALIDATES_ONLY:
        from fftsm_msgs_py import kernel_mode

        kernel_mode.interpret()  # (before the command's modules define any kernel)
    parser = build_parser(words[0] if words else None)
    args = parser.parse_args(words)
    command = getattr(args, 'command', None)
    try:
        if command in WRITES_OUT - CLAIMS_OUT and getattr(args, 'out', None) is not None:
            from fftsm_tools import outputs
            from fftsm_tools.errors import ToolsError

            try:
                outputs.check_writable(args.out)
            except ToolsError as err:
                print(f'fftsm {command}: {err}', file=sys.stderr)
                return 2
        if command in CLAIMS_OUT and getattr(args, 'out', None) is not None:
            from fftsm_tools import outputs
            from fftsm_tools.errors import ToolsError

            existed = args.out.exists()
            try:
                outputs.claim(args.out, command)
            except (ToolsError, OSError) as err:
                text = err if isinstance(err, ToolsError) else \
                    f'cannot use --out {str(args.out)!r}: {err.strerror or err}'
                print(f'fftsm {command}: {text}', file=sys.stderr)
                return 2
            from fftsm_msgs_py.divergence import EXIT_DIVERGED

            code = 1
            try:
                code = int(args.func(args))
            finally:
                if code in (0, EXIT_DIVERGED):  # (a run that diverged is a result)
                    outputs.seal(args.out, command)
                else:
                    outputs.abandon(args.out, command, existed)
            return code
        return int(args.func(args))
    except KeyboardInterrupt:
        print('fftsm: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
