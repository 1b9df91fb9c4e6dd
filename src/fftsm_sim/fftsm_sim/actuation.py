"""What lies between the law and the joints: the actuators, the sensors and pushes
(docs/plant.md "Actuators, sensors and pushes").

Each is off unless a scenario's ``plant`` section names it, and then acts per step k of the
loop (time ``t_k = k dt``):

* :class:`Actuator`: the law's command ``u_k`` (N*m) becomes the torque the joints get,
  ``tau_applied_k``, in this order: a transport delay of K steps (``u_{k-K}``, zero before the
  run's first K commands), a first-order lag of time constant T (``y_k = y_{k-1} + a (x_k -
  y_{k-1})``, ``a = 1 - exp(-dt/T)``: the lag's exact response to an input held over the step,
  read at the step's end and held over it), saturation at the torque limit, then joint
  friction at the step's start velocity ``-B qdot_k - F sign(qdot_k)``. The reflected rotor
  inertia (``armature``) goes into the plant's model instead (Pinocchio's ``armature``, which
  its ABA and CRBA add to the joint's diagonal).
* :class:`Sensor`: what the controller sees, ``q_measured = Q round((q + n_q) / Q)`` and
  ``qdot_measured = qdot + n_v``, with Gaussian ``n_q``, ``n_v`` of the stated standard
  deviations; the noise of step k depends only on the seed and k (drawn in blocks of
  :data:`NOISE_BLOCK` steps from ``numpy.random.default_rng([seed, k // NOISE_BLOCK])``), so a
  re-sent or a re-computed state is measured the same: headless, batched and through the nodes.
* :class:`Pushes`: an impulse (N*s, N*m*s) on a link, the base (``base``) or the body the
  last controlled joint moves (``tip``), world-aligned axes at the link's origin, spread over
  the one step that contains its time as the constant generalized force
  ``J(x_k)^T (impulse / dt)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fftsm_sim._parsing import as_float, as_int, as_mapping, as_vector, check_keys
from fftsm_sim.errors import SimError

_ACTUATOR_KEYS = ('torque_limit', 'lag_s', 'delay_steps', 'armature', 'friction')
_FRICTION_KEYS = ('viscous', 'coulomb')
_SENSOR_KEYS = ('position_noise', 'velocity_noise', 'quantization', 'seed')
_PUSH_KEYS = ('time', 'link', 'impulse')
#: Steps of sensor noise drawn at a time (the noise of step k is row k % NOISE_BLOCK of the
#: block k // NOISE_BLOCK).
NOISE_BLOCK = 1024
#: The link name of a push on the free-flyer base.
BASE = 'base'
#: The link name of a push on the body the last controlled joint moves (the arm's tip).
TIP = 'tip'

Vector = NDArray[np.float64]


def _per_joint(value: object, path: str, n: int, minimum: float = 0.0) -> tuple[float, ...]:
    """One number (every joint) or a list of ``n``, each finite and >= ``minimum``."""
    if isinstance(value, Sequence | np.ndarray) and not isinstance(value, str | bytes):
        return tuple(float(v) for v in as_vector(value, path, n, minimum=minimum))
    return (as_float(value, path, minimum=minimum),) * n


# -- the actuators ------------------------------------------------------------------------------

@dataclass(frozen=True)
class ActuatorConfig:
    """The ``plant.actuator`` section. Every field's default leaves the command unchanged."""

    #: N*m per joint (None: no limit); the string ``'urdf'`` until resolved from the URDF
    torque_limit: tuple[float, ...] | str | None = None
    lag_s: float = 0.0  #: first-order lag time constant T, s (0: none)
    delay_steps: int = 0  #: transport delay K, steps
    armature: tuple[float, ...] | None = None  #: reflected rotor inertia, kg*m^2 per joint
    viscous: tuple[float, ...] | None = None  #: viscous friction B, N*m*s/rad per joint
    coulomb: tuple[float, ...] | None = None  #: Coulomb friction F, N*m per joint

    @property
    def shapes_command(self) -> bool:
        """Whether the torque the joints get can differ from the command (armature aside)."""
        return (self.torque_limit is not None or self.lag_s > 0.0 or self.delay_steps > 0
                or self.viscous is not None or self.coulomb is not None)

    def limits(self, urdf_limits: Sequence[float] | NDArray[np.float64]
               ) -> tuple[float, ...] | None:
        """The torque limit per joint, N*m, the URDF's effort limits for ``'urdf'``."""
        if self.torque_limit == 'urdf':
            limits = tuple(float(x) for x in urdf_limits)
            if not all(math.isfinite(x) and x > 0.0 for x in limits):
                raise SimError('plant.actuator.torque_limit: urdf, but the URDF gives no finite '
                               f'effort limit > 0 for every joint: {list(limits)!r}')
            return limits
        if isinstance(self.torque_limit, str):
            raise SimError(f'torque_limit: expected limits or urdf, got {self.torque_limit!r}')
        return self.torque_limit


def parse_actuator(mapping: Mapping[str, object] | None, path: str, n: int) -> ActuatorConfig:
    """Parse ``{torque_limit: VALUE | [n] | urdf, lag_s: T, delay_steps: K, armature: VALUE
    | [n], friction: {viscous: B | [n], coulomb: F | [n]}}``; errors name the key path."""
    if mapping is None:
        return ActuatorConfig()
    section = as_mapping(mapping, path)
    check_keys(section, _ACTUATOR_KEYS, path)
    limit: tuple[float, ...] | str | None = None
    raw = section.get('torque_limit')
    if raw == 'urdf':
        limit = 'urdf'
    elif raw is not None:
        limit = _per_joint(raw, f'{path}.torque_limit', n)
        if min(limit) <= 0.0:
            raise SimError(f'{path}.torque_limit: expected limits > 0 (N*m) or urdf, got {raw!r}')
    friction = section.get('friction')
    viscous = coulomb = None
    if friction is not None:
        fsec = as_mapping(friction, f'{path}.friction')
        check_keys(fsec, _FRICTION_KEYS, f'{path}.friction')
        if 'viscous' in fsec:
            viscous = _per_joint(fsec['viscous'], f'{path}.friction.viscous', n)
        if 'coulomb' in fsec:
            coulomb = _per_joint(fsec['coulomb'], f'{path}.friction.coulomb', n)
    armature = None if section.get('armature') is None else \
        _per_joint(section['armature'], f'{path}.armature', n)
    return ActuatorConfig(
        torque_limit=limit,
        lag_s=as_float(section.get('lag_s', 0.0), f'{path}.lag_s', minimum=0.0),
        delay_steps=as_int(section.get('delay_steps', 0), f'{path}.delay_steps', minimum=0),
        armature=armature, viscous=viscous, coulomb=coulomb)


class Actuator:
    """The torque the joints get from the law's commands (module docstring), one per plant.

    Args:
        config: the ``plant.actuator`` section.
        n: the number of joints.
        dt: the loop's step, s.
        urdf_limits: the URDF's effort limits, N*m (for ``torque_limit: urdf``).
    """

    def __init__(self, config: ActuatorConfig, n: int, dt: float,
                 urdf_limits: Sequence[float] | NDArray[np.float64] = ()) -> None:
        self.config = config
        self.n = n
        limits = config.limits(urdf_limits)
        self.limit: Vector | None = None if limits is None else np.array(limits)
        self.alpha = 1.0 if config.lag_s == 0.0 else -math.expm1(-dt / config.lag_s)
        self.viscous = None if config.viscous is None else np.array(config.viscous)
        self.coulomb = None if config.coulomb is None else np.array(config.coulomb)
        self._history = np.zeros((config.delay_steps, n))  # the last K commands, a ring
        self._lagged = np.zeros(n)
        self._k = 0

    def reset(self) -> None:
        """Back to rest: no command in the delay line, the lag at zero torque."""
        self._history[:] = 0.0
        self._lagged[:] = 0.0
        self._k = 0

    def apply(self, u: Vector, qdot: Vector) -> Vector:
        """The torque (N*m) the joints get over this step from the command ``u`` (N*m) at the
        joint velocity ``qdot`` (rad/s) of the step's start; call once a step, in order."""
        c = self.config
        x = np.array(u, dtype=np.float64)
        if c.delay_steps:
            slot = self._k % c.delay_steps
            x, self._history[slot] = self._history[slot].copy(), x
        self._k += 1
        if c.lag_s > 0.0:
            self._lagged += self.alpha * (x - self._lagged)
            x = self._lagged.copy()
        if self.limit is not None:
            np.clip(x, -self.limit, self.limit, out=x)
        if self.viscous is not None:
            x -= self.viscous * qdot
        if self.coulomb is not None:
            x -= self.coulomb * np.sign(qdot)
        return x


def with_armature(model: pin.Model, armature: Sequence[float], idx_v: Sequence[int]
                  ) -> pin.Model:
    """A copy of ``model`` with the rotor inertias ``armature`` (kg*m^2) on the velocity
    entries ``idx_v`` (the arm's joints)."""
    out = pin.Model(model)
    values = np.array(out.armature)
    values[list(idx_v)] = armature
    out.armature = values
    return out


# -- the sensors --------------------------------------------------------------------------------

@dataclass(frozen=True)
class SensorConfig:
    """The ``plant.sensor`` section (every default: the exact state)."""

    position_noise: float = 0.0  #: rad, standard deviation
    velocity_noise: float = 0.0  #: rad/s, standard deviation
    quantization: float = 0.0  #: rad, the encoder's step (0: none)
    seed: int = 0

    @property
    def active(self) -> bool:
        """Whether the measurement can differ from the state."""
        return self.position_noise > 0.0 or self.velocity_noise > 0.0 or self.quantization > 0.0


def parse_sensor(mapping: Mapping[str, object] | None, path: str) -> SensorConfig:
    """Parse ``{position_noise: SIGMA, velocity_noise: SIGMA, quantization: Q, seed: S}``."""
    if mapping is None:
        return SensorConfig()
    section = as_mapping(mapping, path)
    check_keys(section, _SENSOR_KEYS, path)
    return SensorConfig(
        position_noise=as_float(section.get('position_noise', 0.0), f'{path}.position_noise',
                                minimum=0.0),
        velocity_noise=as_float(section.get('velocity_noise', 0.0), f'{path}.velocity_noise',
                                minimum=0.0),
        quantization=as_float(section.get('quantization', 0.0), f'{path}.quantization',
                              minimum=0.0),
        seed=as_int(section.get('seed', 0), f'{path}.seed', minimum=0))


class Sensor:
    """The measured joint state of step k (module docstring): a function of the true state,
    the seed and k only."""

    def __init__(self, config: SensorConfig, n: int) -> None:
        self.config = config
        self.n = n
        self._block_index = -1
        self._block = np.zeros((NOISE_BLOCK, 2, n))

    def noise(self, k: int) -> Vector:
        """The standard normal draws of step ``k``, shape (2, n): position's, velocity's."""
        block = k // NOISE_BLOCK
        if block != self._block_index:
            rng = np.random.default_rng([self.config.seed, block])
            self._block = rng.standard_normal((NOISE_BLOCK, 2, self.n))
            self._block_index = block
        row: Vector = self._block[k % NOISE_BLOCK]
        return row

    def measure(self, k: int, q: Vector, qdot: Vector) -> tuple[Vector, Vector]:
        """``(q_measured rad, qdot_measured rad/s)`` of the true ``q``, ``qdot`` at step k."""
        c = self.config
        z = self.noise(k)
        q_m = q + c.position_noise * z[0]
        if c.quantization > 0.0:
            q_m = c.quantization * np.round(q_m / c.quantization)
        return q_m, qdot + c.velocity_noise * z[1]


# -- pushes --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Push:
    """An impulse on ``link`` (or the base) at ``time`` s: ``impulse`` is [fx fy fz] N*s and
    [mx my mz] N*m*s on world-aligned axes at the link's origin."""

    time: float
    link: str
    impulse: tuple[float, float, float, float, float, float]


def parse_pushes(value: object, path: str) -> tuple[Push, ...]:
    """Parse ``[{time: T, link: base | tip | LINK, impulse: [3] or [6]}, ...]``."""
    if value is None:
        return ()
    if not isinstance(value, Sequence) or isinstance(value, str | bytes):
        raise SimError(f'{path}: expected a list of pushes, got {value!r}')
    pushes = []
    for i, item in enumerate(value):
        where = f'{path}[{i}]'
        section = as_mapping(item, where)
        check_keys(section, _PUSH_KEYS, where)
        for key in _PUSH_KEYS:
            if key not in section:
                raise SimError(f'{where}.{key}: required key missing')
        link = section['link']
        if not isinstance(link, str) or not link:
            raise SimError(f'{where}.link: expected {BASE!r}, {TIP!r} or a link name, got '
                           f'{link!r}')
        raw = section['impulse']
        size = len(raw) if isinstance(raw, Sequence) and not isinstance(raw, str) else 0
        impulse = as_vector(raw, f'{where}.impulse', 6 if size == 6 else 3,
                            expect='[fx, fy, fz] (N*s) or [fx, fy, fz, mx, my, mz]')
        full = np.zeros(6)
        full[:impulse.size] = impulse
        a, b, c, d, e, f = (float(x) for x in full)
        pushes.append(Push(as_float(section['time'], f'{where}.time', minimum=0.0), link,
                           (a, b, c, d, e, f)))
    return tuple(pushes)


class Pushes:
    """The generalized forces of a scenario's pushes on one plant model."""

    def __init__(self, pushes: Sequence[Push], model: pin.Model, dt: float,
                 base_link: str, tip_link: str) -> None:
        self.model = model
        self.data = model.createData()
        self.dt = dt
        self.by_step: dict[int, list[tuple[int, Vector]]] = {}
        for push in pushes:
            name = {BASE: base_link, TIP: tip_link}.get(push.link, push.link)
            if not model.existFrame(name):
                links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
                raise SimError(f'plant.disturbance.pushes: no link {push.link!r} in the robot; '
                               f'links: {BASE}, {TIP}, {", ".join(links)}')
            # The step [k dt, (k + 1) dt) that holds the push's time (a time on a step's start,
            # up to rounding, is that step's).
            k = math.floor(push.time / dt + 1e-9)
            self.by_step.setdefault(k, []).append((model.getFrameId(name),
                                                   np.array(push.impulse) / dt))

    def force(self, k: int, x: Vector) -> Vector | None:
        """The generalized force (model's velocity order: base twist entries, then the joints)
        over step ``k`` at configuration ``x``, or None when no push acts then."""
        acting = self.by_step.get(k)
        if not acting:
            return None
        total = np.zeros(self.model.nv)
        pin.computeJointJacobians(self.model, self.data, x)
        pin.updateFramePlacements(self.model, self.data)
        for frame, wrench in acting:
            J = pin.getFrameJacobian(self.model, self.data, frame,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            total += J.T @ wrench
        return total
