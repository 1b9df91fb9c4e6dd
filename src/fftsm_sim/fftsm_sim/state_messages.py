"""The messages that carry one state of the simulator, ROS-free: which topics a published state
goes out on, in which order, with what (docs/interfaces.md), as CDR bytes (fftsm_msgs_py.cdr).

:class:`StateMessages` gives them for the core's current state; the node publishes each on its
topic as it comes and counts it for its recorder gate:

1. ``/clock`` in lockstep, before the state, so that a recorder on sim time logs state k at
   ``k * dt`` (its stamp);
2. ``/joint_states``: what the sensors give of the state (the state itself without them) with
   the effort the joints got over the last step (the command held, without an actuator
   section);
3. ``/sim/true_joint_states`` for a plant that is not ideal between the law and the joints: the
   true state, with the same effort;
4. ``/base/odom`` at every ``odom_every``-th step index, not with a re-sent state.

A state that is no longer finite is refused by the codecs (InterfaceError) at the first message
that carries it: the messages are made one at a time, each once the previous one is taken, so
what went out before it (``/clock``) has gone out.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py import contract
from fftsm_msgs_py.cdr import JointStateWriter, OdometryWriter, clock_bytes
from fftsm_sim.core import SimCore


class StateMessages:
    """The messages of the states of one simulator's core.

    Args:
        core: the simulator's core (its current state is the one sent).
        lockstep: ``/clock`` goes out before each state (simulation time).
        truth: ``/sim/true_joint_states`` goes out beside ``/joint_states``.
        odom_every: ``/base/odom`` goes out at the step indices that are multiples of it.
    """

    def __init__(self, core: SimCore, lockstep: bool, truth: bool, odom_every: int) -> None:
        self.core = core
        self.lockstep = lockstep
        self.truth = truth
        self.odom_every = odom_every
        self._state_writer = JointStateWriter(core.plant.joint_names)
        self._odom_writer = OdometryWriter()

    def messages(self, applied: NDArray[np.float64], resend: bool = False
                 ) -> Iterator[tuple[str, bytes]]:
        """``(topic, CDR bytes)`` of the current state, in publication order, made one at a
        time; ``applied``: the torque (N*m) the protocol applied over the last step (the
        effort without an actuator section); ``resend``: the state was sent before."""
        core = self.core
        t_ns = core.time_ns
        plant = core.plant
        if self.lockstep:
            yield contract.CLOCK, clock_bytes(t_ns)
        q, qdot = core.measured()
        effort = applied if core.actuator is None else core.last_applied
        yield contract.JOINT_STATES, self._state_writer.encode(t_ns, q, qdot, effort)
        if self.truth:
            yield contract.TRUE_JOINT_STATES, self._state_writer.encode(t_ns, plant.q,
                                                                         plant.qdot, effort)
        if not resend and core.step_index % self.odom_every == 0:
            x = plant.configuration
            v = plant.base_twist
            yield contract.BASE_ODOM, self._odom_writer.encode(t_ns, x[:3], x[3:7], v[:3], v[3:6])
