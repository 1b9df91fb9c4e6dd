"""``fftsm bag``: operations on recorded bags. ``fftsm bag repair DIR`` rebuilds a bag whose
recorder was killed (:mod:`fftsm_tools.recording.repair`); ``fftsm bag add-tf DIR`` adds /tf and
/tf_static for 3D views (:mod:`fftsm_tools.recording.tf`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        'bag', help='operations on recorded bags (repair, add-tf)',
        description='Operations on rosbag2 MCAP bags written by fftsm record.')
    actions = parser.add_subparsers(title='actions', metavar='ACTION', required=True)
    repair = actions.add_parser(
        'repair', help='rebuild a bag whose recorder was killed',
        description='Rebuild a bag whose recorder died (kill -9, power loss): keep every whole '
        'record of its MCAP file (the recorder flushes once a second, so only the last second '
        'or so is lost), write a complete MCAP file (summary, footer) and metadata.yaml '
        '(message counts, start time, duration, offered QoS), and keep the original as '
        '<name>.mcap.orig. A complete bag is left as it is. See docs/recording.md.')
    repair.add_argument('dir', type=Path, metavar='DIR', help='the bag directory')
    repair.set_defaults(func=_repair)
    add_tf = actions.add_parser(
        'add-tf', help='add /tf and /tf_static, so that a 3D view shows the arm',
        description='Add the transforms a 3D view (Foxglove, RViz) needs to place the links of '
        'the robot: for every /joint_states message one /tf message (each link moved by a '
        "joint from its parent link, by forward kinematics of the bag's /robot_description, "
        'and world to the root link wherever /base/odom has the pose at that stamp), and the '
        'fixed joints once on /tf_static. The bag is rewritten in place; the original MCAP '
        'file and metadata are kept as <name>.mcap.orig and metadata.yaml.orig. See '
        'docs/recording.md.')
    add_tf.add_argument('dir', type=Path, metavar='DIR', help='the bag directory')
    add_tf.add_argument('--quiet', action='store_true',
                        help='accepted for scripts of older versions; add-tf shows no progress '
                        'bar (it takes a fraction of a second)')
    add_tf.set_defaults(func=_add_tf)


def _repair(args: argparse.Namespace) -> int:
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.recording.repair import repair_bag

    try:
        result = repair_bag(args.dir)
    except ToolsError as err:
        print(f'fftsm bag repair: {err}', file=sys.stderr)
        return 2
    total = sum(result.counts.values())
    if not result.repaired:
        print(f'fftsm bag repair: {args.dir} is complete ({total} messages); nothing to repair')
        return 0
    lost = result.total_bytes - result.kept_bytes
    print(f'fftsm bag repair: {args.dir}: {total} messages recovered from '
          f'{result.kept_bytes} of {result.total_bytes} bytes ({lost} bytes lost: '
          f'{result.stop}); original kept as {result.original}')
    for topic, count in result.counts.items():
        print(f'  {topic}: {count}')
    for note in result.skipped:
        print(f'  skipped {note}', file=sys.stderr)
    return 0


def _add_tf(args: argparse.Namespace) -> int:
    from fftsm_tools.errors import ToolsError
    from fftsm_tools.recording.tf import add_tf

    try:
        result = add_tf(args.dir)
    except ToolsError as err:
        print(f'fftsm bag add-tf: {err}', file=sys.stderr)
        return 2
    print(f'fftsm bag add-tf: {result.path}: {result.tf_messages} /tf messages '
          f'({result.base_poses} with the base pose), {result.static_transforms} static '
          f'transform(s); original kept as {result.original}')
    return 0
