"""Joint states whose names come in another order are put in the controller's order by name,
by every reader: the message codec, the 1 kHz CDR reader and the bags' batch reader.

The message order is a cycle, which is not its own inverse (a reversal is: a reader that
applied the inverse permutation would pass a reversal test), and the expected arrays are
written out by hand from the joints' names, not computed with the readers' shared helper."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from fftsm_msgs_py import codecs
from fftsm_msgs_py.cdr import JointStateReader
from fftsm_msgs_py.cdr_batch import joint_states
from fftsm_msgs_py.checks import index_map
from fftsm_msgs_py.errors import InterfaceError

CONTROLLER = ('j1', 'j2', 'j3', 'j4', 'j5')
#: The message's order: each joint one place on (j2 first), a 5-cycle.
MESSAGE = ('j2', 'j3', 'j4', 'j5', 'j1')
#: In the message, joint jK has position K + 0.5, velocity -K and effort 10 K.
MSG_POSITION = [2.5, 3.5, 4.5, 5.5, 1.5]
MSG_VELOCITY = [-2.0, -3.0, -4.0, -5.0, -1.0]
MSG_EFFORT = [20.0, 30.0, 40.0, 50.0, 10.0]
#: What the controller must get, in its order j1..j5 (written out, not computed).
POSITION = [1.5, 2.5, 3.5, 4.5, 5.5]
VELOCITY = [-1.0, -2.0, -3.0, -4.0, -5.0]
EFFORT = [10.0, 20.0, 30.0, 40.0, 50.0]


def _message(stamp_ns: int = 1_500_000_000) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.name = list(MESSAGE)
    msg.position, msg.velocity, msg.effort = MSG_POSITION, MSG_VELOCITY, MSG_EFFORT
    return msg


def test_the_order_is_a_cycle_not_its_own_inverse() -> None:
    forward = [MESSAGE.index(n) for n in CONTROLLER]
    inverse = [CONTROLLER.index(n) for n in MESSAGE]
    assert forward != inverse  # (a reversal would make them equal)
    assert index_map(MESSAGE, CONTROLLER).tolist() == [4, 0, 1, 2, 3]


def test_the_message_codec_puts_the_joints_in_the_controllers_order() -> None:
    arrays = codecs.joint_state_to_arrays(_message(), CONTROLLER)
    assert arrays.stamp_s == 1.5
    assert arrays.q.tolist() == POSITION
    assert arrays.qdot.tolist() == VELOCITY
    assert arrays.effort is not None and arrays.effort.tolist() == EFFORT


def test_the_cdr_reader_puts_the_joints_in_the_controllers_order() -> None:
    reader = JointStateReader(CONTROLLER)
    data = serialize_message(_message())
    for _ in range(2):  # parsed, then read at the kept layout
        t_ns, arrays = reader.decode(data)
        assert t_ns == 1_500_000_000
        assert arrays.q.tolist() == POSITION
        assert arrays.qdot.tolist() == VELOCITY
        assert arrays.effort is not None and arrays.effort.tolist() == EFFORT


def test_the_batch_reader_puts_the_joints_in_the_controllers_order() -> None:
    in_order = JointState()
    in_order.name = list(CONTROLLER)
    in_order.position, in_order.velocity = POSITION, VELOCITY  # (no efforts)
    messages = [serialize_message(_message(1_000_000)), serialize_message(in_order),
                serialize_message(_message(3_000_000))]
    states = joint_states(messages, CONTROLLER)
    assert states.stamp_ns.tolist() == [1_000_000, 0, 3_000_000]
    assert states.position.tolist() == [POSITION] * 3
    assert states.velocity.tolist() == [VELOCITY] * 3
    assert states.effort[0].tolist() == EFFORT and states.effort[2].tolist() == EFFORT
    assert np.isnan(states.effort[1]).all() and states.present['effort'].tolist() == \
        [True, False, True]


@pytest.mark.parametrize('names, match', [
    (('j2', 'j3', 'j4', 'j5', 'j2'), 'repeat'),
    (('j2', 'j3', 'j4', 'j5', 'x'), 'unknown joints'),
    (('j2', 'j3', 'j4', 'j5'), 'lacks joints'),
])
def test_names_that_are_not_the_controllers_joints_are_refused_by_each_reader(
        names: tuple[str, ...], match: str) -> None:
    msg = _message()
    msg.name = list(names)
    msg.position = msg.velocity = [0.0] * len(names)
    msg.effort = []
    data = serialize_message(msg)
    with pytest.raises(InterfaceError, match=match):
        codecs.joint_state_to_arrays(msg, CONTROLLER)
    with pytest.raises(InterfaceError, match=match):
        JointStateReader(CONTROLLER).decode(data)
    with pytest.raises(InterfaceError, match=match):
        joint_states([data], CONTROLLER)
