"""``docs/interfaces.md``, rendered from the interface contract (:mod:`fftsm_msgs_py.contract`):
its topics, QoS profiles, fields, services and lifecycle, with the prose that explains them.

    python -m fftsm_msgs_py.interfaces_doc > docs/interfaces.md
"""

from __future__ import annotations

from fftsm_msgs_py.contract import (
    E1,
    FIELDS,
    JOINT_NAMES,
    QOS,
    SERVICES,
    expand_private,
)

#: Why the topics carry the message types they do (docs/interfaces.md).
WHY_THESE_TYPES = (
    'PlotJuggler has a built-in parser for `sensor_msgs/JointState` that names every series by '
    'joint (`<topic>/joint_3/position`), and Foxglove plots `<topic>.position[2]` with the '
    'joint names carried in every message. So every per-joint vector is a JointState whose '
    'value sits in the field matching its units (rad: `position`, rad/s: `velocity`, N*m: '
    '`effort`), the other two fields left empty (both tools skip them), and the header stamp '
    'says which state it belongs to. Vectors that are not per joint (`c_hat`, `timing`) are '
    '`std_msgs/Float64MultiArray` with one labelled dimension and a fixed, documented order.'
)


#: The controller's managed lifecycle (rclpy.lifecycle: rcl's standard state machine, its
#: services and its event topic), as docs/interfaces.md says it.
LIFECYCLE = (
    'controller_node is a managed lifecycle node (`rclpy.lifecycle`), driven by the standard '
    '`lifecycle_msgs` services `~/change_state`, `~/get_state`, `~/get_available_states`, '
    '`~/get_available_transitions` and `~/get_transition_graph`; every transition is '
    'published on `~/transition_event` (`lifecycle_msgs/msg/TransitionEvent`). `ros2 '
    'lifecycle`, a plain rclpy client and `fftsm lifecycle NODE get|set TRANSITION` all work. '
    "The decisions are `fftsm_controller.lifecycle.ControllerLifecycle`'s (ROS-free).\n\n"
    '| state or transition | what the controller does |\n'
    '|---|---|\n'
    '| unconfigured | No model. It listens to /joint_states (counted `not_ready`) and keeps '
    'the latest /robot_description; no command, no command publisher. |\n'
    '| configure | Reads and validates the parameters (the gains as one set), builds the '
    'nominal model from `urdf_path` or the latest /robot_description, the law, the '
    'reference, the command publisher and the `~/joint_trajectory` subscription. A refusal '
    '(no description yet, one that does not fit, an invalid gain set) is logged with its '
    'reason, said on /diagnostics, and leaves it unconfigured. |\n'
    '| inactive | Model and law built; states are counted (`inactive_states`), none is '
    'answered. Accepted gain changes wait for the next control step. |\n'
    '| activate | Bumpless: the first state measured after it restarts the law '
    '(`ControllerCore.reset`: dt = 0, c_hat from `c_hat0`) and is answered; then every '
    'state is. A lockstep re-send of the state last seen while inactive is not answered. |\n'
    '| deactivate | One zero-torque command on /effort_controller/commands, then none (the '
    'simulator holds zero torque by its command timeout). Activate again resumes. |\n'
    '| cleanup | Releases the model, the law, the command publisher and the trajectory '
    'subscription: unconfigured. |\n'
    '| shutdown | From any state: one zero-torque command if it was active, everything '
    'released, the state and description subscriptions too: finalized. |\n'
    '| error processing | An unexpected error in any callback (a transition, a message, a '
    'timer) is logged with its reason and takes it, through the transition out of its state, '
    'to error processing: one zero-torque command if it was active, everything released, '
    'unconfigured. |\n\n'
    'With `autostart` (the default) the node configures and activates itself as soon as it '
    'has a robot description (at once with `urdf_path`), so `ros2 run` and `fftsm run` start '
    'commanding as a node without a lifecycle would; a description it refuses leaves it '
    'waiting for a usable one. `fftsm run` deactivates the controller on Ctrl-C before it '
    'stops the stack.'
)


def _cell(text: str) -> str:
    return text.replace('|', '\\|')


#: How the tools call the nodes' services (``fftsm_tools.live.local_node.await_answer``).
SERVICE_CALLS = (
    '`fftsm param`, `fftsm lifecycle`, the parameter relay of `fftsm run` and the live\n'
    "view's Parameters panel call the nodes' services\n"
    '(`fftsm_tools.live.local_node.await_answer`). A request that stays unanswered for 1 s is\n'
    'sent again, then after 2 s, 4 s and so on until `--timeout`; the first answer to any\n'
    "copy counts. The recorder asks each node for its parameters (the bag's\n"
    '`fftsm.parameters.*` entries) on the same schedule, without a deadline, until one\n'
    'answer has come. Through Fast DDS a call can go unanswered for good although the client\n'
    'saw the service as ready:\n'
    '\n'
    '- the server sends its reply only to a client whose reply reader it has matched, and\n'
    '  waits at most 100 ms for that (the node then logs `failed to send response\n'
    '  (timeout)`); a client that has just started, on a loaded machine, can take longer\n'
    '  to be matched;\n'
    '- a request goes only to the servers matched when it is sent; one that has just died\n'
    '  still counts as matched until its lease runs out, and a server matched a moment\n'
    '  later never gets it.\n'
    '\n'
    'Only calls that may be repeated are sent again: the queries, and setting a parameter\n'
    '(setting a value twice leaves it set). A lifecycle transition is not: when it goes\n'
    "unanswered, the client asks the node's state first. If the node is in the\n"
    "transition's goal state, the transition was taken (its reply was lost) and the call\n"
    'succeeded; otherwise the transition is sent again. A copy that the node refuses\n'
    'because it has already taken the first counts as a success too.\n'
    '`test/unit/fftsm_tools/live/test_local_node.py` plays each case against fake services.'
)


def fields_markdown() -> str:
    """Render the contract as the Markdown of ``docs/interfaces.md``."""
    lines = [
        '# fftsm interfaces',
        '',
        'Generated from `fftsm_msgs_py/contract.py` by '
        '`python -m fftsm_msgs_py.interfaces_doc`; a test keeps this file equal to it. '
        '`~/` names are private to the publishing node (for '
        f'the controller: `~/e1` is `{expand_private(E1)}`). `[i]` indexes the joint, in the '
        "order of the message's `name` (JOINT_NAMES: "
        + ', '.join(f'`{n}`' for n in JOINT_NAMES) + ').',
        '',
        '## Topics',
        '',
        '| topic | type | publisher | QoS |',
        '|---|---|---|---|',
    ]
    for t in FIELDS.values():
        q = QOS[t.qos]
        lines.append(
            f'| `{t.name}` | `{t.msgtype}` | {t.publisher} | {q.reliability}, {q.durability}, '
            f'keep_last {q.depth} ({t.qos}) |'
        )
    lines += ['', '## QoS profiles', '']
    for key, q in QOS.items():
        lines.append(
            f'- **{key}**: {q.reliability}, {q.durability}, keep_last {q.depth}. {q.why}'
        )
    lines += [
        '',
        '## Why these message types',
        '',
        WHY_THESE_TYPES,
    ]
    for t in FIELDS.values():
        lines += [
            '',
            f'### `{t.name}`',
            '',
            f'`{t.msgtype}`, published by {t.publisher}. {t.summary}',
            '',
            '| field | meaning | unit |',
            '|---|---|---|',
        ]
        lines += [f'| `{f.path}` | {_cell(f.meaning)} | {_cell(f.unit)} |' for f in t.fields]
    lines += ['', '## Services', '', '| service | type | server | meaning |', '|---|---|---|---|']
    lines += [
        f'| `{s.name}` | `{s.srvtype}` | {s.server} | {_cell(s.meaning)} |'
        for s in SERVICES.values()
    ]
    lines += ['', '## Lifecycle', '', LIFECYCLE]
    lines += ['', '## Calls into a running stack', '', SERVICE_CALLS]
    return '\n'.join(lines) + '\n'


if __name__ == '__main__':
    print(fields_markdown(), end='')
