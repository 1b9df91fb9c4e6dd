"""Parametric uncertainty of the true plant relative to the nominal robot description.

The paper scenario (docs/design.md): every link's mass and inertia 10 % heavier in the plant than
in the controller's model, the base unchanged, i.e. ``Uncertainty.paper()``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fftsm_msgs_py.contract import JOINT_NAMES, N_JOINTS
from fftsm_sim._parsing import as_float, as_int, as_mapping, as_scale, as_vector, check_keys
from fftsm_sim.errors import SimError

_UNCERTAINTY_KEYS = (
    'mass_scale', 'inertia_scale', 'base_mass_scale', 'base_inertia_scale', 'payload', 'random',
)
_PAYLOAD_KEYS = ('mass', 'inertia', 'offset')
_RANDOM_KEYS = ('mass_spread', 'inertia_spread', 'seed')


@dataclass(frozen=True)
class RandomScales:
    """Seeded random per-link factors on top of the fixed scales: link i's mass factor is
    ``1 + mass_spread * u_i`` and its inertia factor ``1 + inertia_spread * w_i``, with ``u``,
    ``w`` uniform on [-1, 1] (``numpy.random.default_rng(seed)``: ``u`` = the first n draws,
    ``w`` the next n). Spreads in [0, 1)."""

    mass_spread: float = 0.0
    inertia_spread: float = 0.0
    seed: int = 0

    def factors(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The per-link (mass, inertia) factors for ``n`` links."""
        draws = np.random.default_rng(self.seed).uniform(-1.0, 1.0, 2 * n)
        return 1.0 + self.mass_spread * draws[:n], 1.0 + self.inertia_spread * draws[n:]


@dataclass(frozen=True)
class Payload:
    """A rigid payload held by the end effector (fixed to the last link's frame).

    Attributes:
        mass: payload mass, kg (>= 0).
        inertia: principal moments (Ixx, Iyy, Izz) about the payload CoM, along the last link's
            axes, kg*m^2 (>= 0, triangle inequality).
        offset: payload CoM in the last link's frame (the joint_7 frame), m.
    """

    mass: float
    inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        _check_payload(self, 'Payload')

    def spatial_inertia(self) -> pin.Inertia:
        """The payload's spatial inertia expressed in the last link's frame."""
        return pin.Inertia(self.mass, np.array(self.offset), np.diag(self.inertia))


@dataclass(frozen=True)
class Uncertainty:
    """Scale factors applied to the nominal inertial parameters to build the true plant.

    A scale is one number for all links or a tuple with one number per joint of ``joint_names``
    (link i is the body moved by joint i). ``mass_scale`` multiplies the mass (CoM unchanged);
    ``inertia_scale`` multiplies the rotational inertia about the CoM. With both equal to ``s``
    the link's spatial inertia is exactly ``s`` times the nominal one.

    Attributes:
        mass_scale: link mass factor(s), > 0 (1 = nominal).
        inertia_scale: link rotational-inertia factor(s), > 0.
        base_mass_scale: base mass factor, > 0.
        base_inertia_scale: base rotational-inertia factor, > 0.
        payload: optional payload added to the last link.
    """

    mass_scale: float | tuple[float, ...] = 1.0
    inertia_scale: float | tuple[float, ...] = 1.0
    base_mass_scale: float = 1.0
    base_inertia_scale: float = 1.0
    payload: Payload | None = None
    random: RandomScales | None = None  #: seeded per-link factors on top of the scales

    def __post_init__(self) -> None:
        for name in ('mass_scale', 'inertia_scale'):
            value = getattr(self, name)  # (a tuple's length is checked against the joints)
            length = len(value) if isinstance(value, tuple | list) and value else N_JOINTS
            object.__setattr__(self, name, as_scale(value, f'Uncertainty.{name}', length))
        for name in ('base_mass_scale', 'base_inertia_scale'):
            object.__setattr__(
                self, name,
                as_float(getattr(self, name), f'Uncertainty.{name}', strictly_positive=True),
            )
        if self.payload is not None and not isinstance(self.payload, Payload):
            raise SimError(
                f'Uncertainty.payload: expected a Payload or None, got {self.payload!r}'
            )

    @classmethod
    def paper(cls) -> Uncertainty:
        """The paper scenario: every link's mass and inertia 10 % heavier, base unchanged."""
        return cls(mass_scale=1.1, inertia_scale=1.1)

    def apply(self, model: pin.Model, joint_names: Sequence[str] = JOINT_NAMES) -> pin.Model:
        """Return a modified copy of ``model`` (the input is left untouched).

        Args:
            model: a free-floating model whose joint 1 is the base (root) joint.
            joint_names: the arm joints, in the order of the per-link scale tuples.

        Raises:
            SimError: if a joint of ``joint_names`` is not in the model.
        """
        missing = [name for name in joint_names if not model.existJointName(name)]
        if missing:
            raise SimError(f'Uncertainty.apply: joints {missing!r} are not in the model')
        n = len(joint_names)
        for name in ('mass_scale', 'inertia_scale'):
            value = getattr(self, name)
            if isinstance(value, tuple) and len(value) != n:
                raise SimError(f'Uncertainty.{name}: {len(value)} scales for the {n} joints '
                               f'{list(joint_names)!r}')
        out = pin.Model(model)
        mass_scale = _per_link(self.mass_scale, n)
        inertia_scale = _per_link(self.inertia_scale, n)
        if self.random is not None:
            mass_random, inertia_random = self.random.factors(n)
            mass_scale = tuple(float(a * b) for a, b in zip(mass_scale, mass_random, strict=True))
            inertia_scale = tuple(float(a * b) for a, b in zip(inertia_scale, inertia_random,
                                                                strict=True))
        for i, name in enumerate(joint_names):
            joint_id = out.getJointId(name)
            out.inertias[joint_id] = _scaled(out.inertias[joint_id], mass_scale[i],
                                             inertia_scale[i])
        base_id = 1  # the free-flyer root joint; joint 0 is the universe
        out.inertias[base_id] = _scaled(out.inertias[base_id], self.base_mass_scale,
                                        self.base_inertia_scale)
        if self.payload is not None:
            last_id = out.getJointId(joint_names[-1])
            out.inertias[last_id] = out.inertias[last_id] + self.payload.spatial_inertia()
        return out


def parse_uncertainty(mapping: Mapping[str, object] | None,
                      path: str = 'uncertainty', n: int = N_JOINTS) -> Uncertainty:
    """Build an :class:`Uncertainty` from a configuration mapping (e.g. a YAML section).

    ``None`` or an empty mapping means no uncertainty (the plant equals the nominal model).
    Form::

        mass_scale: 1.1            # or a list of n (one per controlled joint's link)
        inertia_scale: 1.1         # or a list of n
        base_mass_scale: 1.0
        base_inertia_scale: 1.0
        payload: {mass: 5.0, inertia: [0.1, 0.1, 0.1], offset: [0.6, 0.0, 0.0]}
        random: {mass_spread: 0.2, inertia_spread: 0.2, seed: 0}   # see RandomScales

    Raises:
        SimError: on an unknown key or a bad value, naming its key path under ``path``.
    """
    if mapping is None:
        return Uncertainty()
    section = as_mapping(mapping, path)
    check_keys(section, _UNCERTAINTY_KEYS, path)
    kwargs: dict[str, object] = {}
    for name in ('mass_scale', 'inertia_scale'):
        if name in section:
            kwargs[name] = as_scale(section[name], f'{path}.{name}', n)
    for name in ('base_mass_scale', 'base_inertia_scale'):
        if name in section:
            kwargs[name] = as_float(section[name], f'{path}.{name}', strictly_positive=True)
    payload = section.get('payload')
    if payload is not None:
        kwargs['payload'] = _parse_payload(payload, f'{path}.payload')
    if section.get('random') is not None:
        kwargs['random'] = _parse_random(section['random'], f'{path}.random')
    return Uncertainty(**kwargs)  # type: ignore[arg-type]


def _parse_random(value: object, path: str) -> RandomScales:
    section = as_mapping(value, path)
    check_keys(section, _RANDOM_KEYS, path)
    spreads = {}
    for key in ('mass_spread', 'inertia_spread'):
        spread = as_float(section.get(key, 0.0), f'{path}.{key}', minimum=0.0)
        if spread >= 1.0:
            raise SimError(f'{path}.{key}: expected a spread in [0, 1) (factors stay > 0), '
                           f'got {section[key]!r}')
        spreads[key] = spread
    return RandomScales(spreads['mass_spread'], spreads['inertia_spread'],
                        as_int(section.get('seed', 0), f'{path}.seed', minimum=0))


def _parse_payload(value: object, path: str) -> Payload:
    section = as_mapping(value, path)
    check_keys(section, _PAYLOAD_KEYS, path)
    if 'mass' not in section:
        raise SimError(f'{path}.mass: required key missing (payload mass, kg)')
    mass, inertia, offset = _payload_fields(
        section['mass'], section.get('inertia', (0.0, 0.0, 0.0)),
        section.get('offset', (0.0, 0.0, 0.0)), path,
    )
    return Payload(mass=mass, inertia=inertia, offset=offset)


def _check_payload(payload: Payload, path: str) -> None:
    mass, inertia, offset = _payload_fields(payload.mass, payload.inertia, payload.offset, path)
    object.__setattr__(payload, 'mass', mass)
    object.__setattr__(payload, 'inertia', inertia)
    object.__setattr__(payload, 'offset', offset)


def _payload_fields(mass: object, inertia: object, offset: object, path: str
                    ) -> tuple[float, tuple[float, float, float], tuple[float, float, float]]:
    """Validate payload mass (kg), principal moments (kg*m^2) and CoM offset (m)."""
    mass_kg = as_float(mass, f'{path}.mass', minimum=0.0)
    moments = _triple(inertia, f'{path}.inertia', 0.0)
    ixx, iyy, izz = moments
    if ixx + iyy < izz or iyy + izz < ixx or izz + ixx < iyy:
        raise SimError(
            f'{path}.inertia: principal moments must satisfy the triangle inequality, '
            f'got {inertia!r}'
        )
    return mass_kg, moments, _triple(offset, f'{path}.offset', None)


def _triple(value: object, path: str, minimum: float | None) -> tuple[float, float, float]:
    x, y, z = (float(item) for item in as_vector(value, path, 3, minimum=minimum))
    return (x, y, z)


def _per_link(scale: float | tuple[float, ...], n: int) -> tuple[float, ...]:
    return scale if isinstance(scale, tuple) else (scale,) * n


def _scaled(inertia: pin.Inertia, mass_scale: float, inertia_scale: float) -> pin.Inertia:
    """Scale mass (CoM kept) and rotational inertia about the CoM."""
    return pin.Inertia(inertia.mass * mass_scale, inertia.lever.copy(),
                       inertia.inertia * inertia_scale)
