"""The bytes of the controller's 1 kHz topics for its controlled joints, ROS-free: the joint
state it reads, the command and the introspection topics it writes (docs/interfaces.md).

:class:`JointCodecs` holds the readers and writers of ``fftsm_msgs_py.cdr`` for one set of
controlled joints (made with the nominal model). The contract says which field of each
per-joint introspection topic carries which vector of the reference or of the law's output;
:meth:`~JointCodecs.introspection` gives the messages of one answered state, topic by topic,
in the contract's order.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from fftsm_controller.errors import FftsmControllerError
from fftsm_msgs_py import contract
from fftsm_msgs_py.cdr import Float64ArrayWriter, JointStateReader, JointStateWriter

#: The introspection topics that are not per joint: (values, label) of each.
_VECTORS = {contract.C_HAT: (3, 'c_hat'), contract.TIMING: (4, 'timing')}


class JointCodecs:
    """Readers and writers of the joint topics, for ``joints`` (the controlled joints).

    Raises:
        FftsmControllerError: the writers do not cover the contract's introspection topics.
    """

    def __init__(self, joints: Sequence[str]) -> None:
        self.n = len(joints)
        self.state = JointStateReader(joints)  #: /joint_states
        self.command = Float64ArrayWriter(self.n)  #: the effort command
        self._joint_writers = {
            name: JointStateWriter(joints, tuple(field for _, field in series))
            for name, series in contract.JOINT_VECTOR_TOPICS.items()}
        self._vector_writers = {name: Float64ArrayWriter(size, label)
                                for name, (size, label) in _VECTORS.items()}
        #: For each per-joint topic, the series in its (position, velocity, effort) slots.
        self._slots = {
            name: tuple(dict((field, key) for key, field in series).get(f)
                        for f in ('position', 'velocity', 'effort'))
            for name, series in contract.JOINT_VECTOR_TOPICS.items()}
        topics = {*self._joint_writers, *self._vector_writers}
        if topics != set(contract.INTROSPECTION):
            raise FftsmControllerError('introspection writers do not match the contract: '
                                       f'{sorted(topics)!r}')

    def zero_command(self) -> bytes:
        """A zero-torque command."""
        return self.command.encode(np.zeros(self.n))

    def introspection(self, stamp_ns: int, ref: Any, out: Any,
                      timing: tuple[float, float, float, float], every_topic: bool
                      ) -> Iterator[tuple[str, bytes]]:
        """(topic, message) of the state stamped ``stamp_ns``: the reference (``ref``) always,
        so that e1 and e2 are known at every answered state; the law's output (``out``), c_hat
        and ``timing`` only when ``every_topic``. Each message is encoded when asked for."""
        for name, slots in self._slots.items():
            if name != contract.REFERENCE and not every_topic:
                continue
            source = ref if name == contract.REFERENCE else out  # Reference or LawOutput
            pos, vel, eff = (None if key is None else getattr(source, key) for key in slots)
            yield name, self._joint_writers[name].encode(stamp_ns, pos, vel, eff)
        if not every_topic:
            return
        for name, values in ((contract.C_HAT, out.c_hat), (contract.TIMING, np.array(timing))):
            yield name, self._vector_writers[name].encode(values)
