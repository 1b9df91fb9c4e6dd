"""A scenario's robot: your own URDF, the joints the law controls, locked joints, the spacecraft
(the ``robot:`` section and every refusal: docs/robots.md).

:func:`compose` turns the section into one URDF text, the *robot description* that the plant
(with its uncertainty), the nominal model and ``/robot_description`` all use: locked joints
become fixed joints at their value (a mimic joint whose leader is locked too, at
``multiplier * leader + offset``), continuous joints revolute ones, and a ``base`` adds a
root link ``spacecraft`` with a fixed joint ``spacecraft_mount`` to the arm's root. Without a
``robot`` section the shipped arm's URDF is used unmodified.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.free_flyer import free_flyer_model
from fftsm_sim._parsing import as_float, as_mapping, as_names, as_vector, check_keys
from fftsm_sim.errors import SimError

_ROBOT_KEYS = ('urdf', 'joints', 'locked', 'base')
_BASE_KEYS = ('mass', 'inertia', 'mount')
_MOUNT_KEYS = ('xyz', 'rpy')
_MOVABLE = ('revolute', 'continuous', 'prismatic')
_PACKAGE = 'package://fftsm_sim/'
#: The names :func:`compose` gives the spacecraft body and its mount.
BASE_LINK = 'spacecraft'
BASE_MOUNT = 'spacecraft_mount'


@dataclass(frozen=True)
class Robot:
    """A robot description and the joints the law controls (in the order of every vector)."""

    urdf: str  #: the composed URDF text
    joints: tuple[str, ...]
    source: str  #: where the URDF came from, for messages

    @property
    def n(self) -> int:
        """The number of controlled joints."""
        return len(self.joints)

    def effort_limits(self) -> tuple[float, ...] | None:
        """The URDF's ``<limit effort>`` of each controlled joint (N*m, or N for a prismatic
        one), in the order of :attr:`joints`; None when a joint has none."""
        from fftsm_msgs_py.divergence import urdf_effort_limits

        return urdf_effort_limits(self.urdf, self.joints)


def shipped_robot() -> Robot:
    """The reference 7-DOF arm, its URDF unmodified."""
    from fftsm_msgs_py.contract import JOINT_NAMES
    from fftsm_sim.description import URDF_PATH

    return Robot(URDF_PATH.read_text(encoding='utf-8'), JOINT_NAMES, str(URDF_PATH))


def parse_robot(section: object, directory: Path | None, path: str = 'robot') -> Robot:
    """The robot of a scenario's ``robot`` section (``None``: the shipped arm).

    Args:
        section: the mapping of the module docstring.
        directory: the scenario file's directory, for a relative ``urdf`` path.
        path: the key path, for messages.

    Raises:
        SimError: naming the key, and the joint or link at fault.
    """
    if section is None:
        return shipped_robot()
    section = as_mapping(section, path)
    check_keys(section, _ROBOT_KEYS, path)
    if 'urdf' not in section:
        raise SimError(f'{path}.urdf: required key missing (a URDF path)')
    file = resolve_urdf(section['urdf'], directory, f'{path}.urdf')
    try:
        text = file.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as err:
        raise SimError(f'{path}.urdf: cannot read {str(file)!r} ({err})') from err
    locked = _locked(section.get('locked'), f'{path}.locked')
    base = None if section.get('base') is None else parse_base(section['base'], f'{path}.base')
    joints = section.get('joints')
    urdf, names = compose(text, locked, base,
                          None if joints is None else as_names(joints, f'{path}.joints'),
                          f'{path} ({file.name})')
    return Robot(urdf, names, str(file))


def resolve_urdf(value: object, directory: Path | None, path: str) -> Path:
    """``value`` as a file: ``package://fftsm_sim/...`` (the shipped package's data),
    absolute, or relative to ``directory``."""
    if not isinstance(value, str) or not value:
        raise SimError(f'{path}: expected a URDF path, got {value!r}')
    if value.startswith(_PACKAGE):
        file = Path(__file__).resolve().parent / value[len(_PACKAGE):]
    else:
        file = Path(value).expanduser()
        if not file.is_absolute() and directory is not None:
            file = directory / file
    if not file.is_file():
        raise SimError(f'{path}: no URDF file at {str(file)!r}')
    return file


@dataclass(frozen=True)
class Base:
    """The spacecraft: its mass (kg), inertia about its CoM (kg m^2, 3x3) and the arm root's
    pose in its frame (m, rad)."""

    mass: float
    inertia: NDArray[np.float64]
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]


def parse_base(section: object, path: str) -> Base:
    section = as_mapping(section, path)
    check_keys(section, _BASE_KEYS, path)
    for key in ('mass', 'inertia'):
        if key not in section:
            raise SimError(f'{path}.{key}: required key missing')
    mass = as_float(section['mass'], f'{path}.mass', strictly_positive=True)  # kg
    try:
        inertia = np.array(section['inertia'], dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise SimError(f'{path}.inertia: expected 3 principal values or a 3x3 matrix, got '
                       f'{section["inertia"]!r}') from err
    if inertia.shape == (3,):
        inertia = np.diag(inertia)
    if inertia.shape != (3, 3) or not np.isfinite(inertia).all() or \
            not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * np.abs(inertia).max()) or \
            np.linalg.eigvalsh(inertia).min() <= 0:
        raise SimError(f'{path}.inertia: expected 3 positive principal values or a symmetric '
                       f'positive definite 3x3 matrix (kg m^2), got {section["inertia"]!r}')
    mount = as_mapping(section.get('mount') or {}, f'{path}.mount')
    check_keys(mount, _MOUNT_KEYS, f'{path}.mount')
    xyz = _triple(mount.get('xyz', (0.0, 0.0, 0.0)), f'{path}.mount.xyz')  # m
    rpy = _triple(mount.get('rpy', (0.0, 0.0, 0.0)), f'{path}.mount.rpy')  # rad
    return Base(mass, inertia, xyz, rpy)


def _triple(value: object, path: str) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in as_vector(value, path, 3))
    return (x, y, z)


def _locked(value: object, path: str) -> dict[str, float]:
    """``{joint: value}`` (rad or m), each value a finite number."""
    if value is None:
        return {}
    return {name: as_float(x, f'{path}.{name}')
            for name, x in as_mapping(value, path).items()}


# --- composing the description ----------------------------------------------------------------


def _floats(text: str | None, default: tuple[float, ...]) -> NDArray[np.float64]:
    return np.array([float(v) for v in text.split()] if text else default, dtype=np.float64)


def _text(values: NDArray[np.float64] | Sequence[float]) -> str:
    return ' '.join(repr(float(v)) for v in values)


def _lock(joint: ET.Element, kind: str, value: float) -> None:
    """Make ``joint`` fixed at ``value``: its origin followed by its motion at that value."""
    origin = joint.find('origin')
    xyz = _floats(None if origin is None else origin.get('xyz'), (0.0, 0.0, 0.0))
    rpy = _floats(None if origin is None else origin.get('rpy'), (0.0, 0.0, 0.0))
    axis_el = joint.find('axis')
    axis = _floats(None if axis_el is None else axis_el.get('xyz'), (1.0, 0.0, 0.0))
    R = pin.rpy.rpyToMatrix(rpy)  # URDF's fixed-axis roll-pitch-yaw
    unit = axis / np.linalg.norm(axis)
    if kind == 'prismatic':
        xyz = xyz + R @ (unit * value)
    else:
        R = R @ pin.exp3(unit * value)  # the rotation about the axis by the value
    for tag in ('origin', 'axis', 'limit', 'dynamics', 'safety_controller', 'calibration',
                'mimic'):
        for el in joint.findall(tag):
            joint.remove(el)
    joint.set('type', 'fixed')
    ET.SubElement(joint, 'origin', xyz=_text(xyz), rpy=_text(pin.rpy.matrixToRpy(R)))


def _with_mimics(joints: Sequence[ET.Element], locked: Mapping[str, float], where: str
                 ) -> dict[str, float]:
    """``locked`` and the mimic joints it fixes (rad or m). A mimic joint that is not locked
    itself stays at ``multiplier * leader + offset`` (URDF semantics, defaults 1 and 0) once
    its leader is locked (a chain of them in turn). A mimic joint neither locked nor led by a
    locked joint is refused: the plant has no mimic constraint.

    Raises:
        SimError: naming the mimic joint and its leader.
    """
    movable = {j.get('name', '') for j in joints if j.get('type') in _MOVABLE}
    mimics: dict[str, tuple[str, float, float]] = {}  # follower -> (leader, multiplier, offset)
    for joint in joints:
        mimic = joint.find('mimic')
        if mimic is None:
            continue
        name, leader = joint.get('name', ''), mimic.get('joint', '')
        if leader not in movable or leader == name:
            raise SimError(f'{where}: joint {name!r} mimics {leader!r}, which is not another '
                           f'movable joint of the URDF (those are {sorted(movable)})')
        factors = (mimic.get('multiplier', '1'), mimic.get('offset', '0'))
        try:
            multiplier, offset = (float(x) for x in factors)
        except ValueError:
            multiplier = offset = float('nan')
        if not (np.isfinite(multiplier) and np.isfinite(offset)):
            raise SimError(f'{where}: joint {name!r}: <mimic> multiplier and offset must be '
                           f'finite numbers, got {factors[0]!r} and {factors[1]!r}')
        mimics[name] = (leader, multiplier, offset)
    values = dict(locked)
    pending = {name: m for name, m in mimics.items() if name not in values}
    while ready := [name for name, (leader, _, _) in pending.items() if leader in values]:
        for name in ready:
            leader, multiplier, offset = pending.pop(name)
            values[name] = multiplier * values[leader] + offset
    if pending:
        name, (leader, _, _) = next(iter(pending.items()))
        raise SimError(f'{where}: joint {name!r} mimics {leader!r} and neither is locked; the '
                       f'plant has no mimic joints: lock {name!r} or its leader {leader!r} '
                       '(robot.locked)')
    for name in locked:
        if name in mimics and mimics[name][0] in values:
            leader, multiplier, offset = mimics[name]
            follows = multiplier * values[leader] + offset
            if not np.isclose(locked[name], follows, rtol=1e-12, atol=1e-12):
                raise SimError(f'{where}: locked joint {name!r} = {locked[name]!r} contradicts '
                               f'its mimic of {leader!r} = {values[leader]!r} (multiplier '
                               f'{multiplier!r}, offset {offset!r}: {follows!r}); lock one of '
                               'them, or both consistently')
    return values


def _has_mass(link: ET.Element) -> bool:
    inertial = link.find('inertial')
    mass = None if inertial is None else inertial.find('mass')
    try:
        return mass is not None and float(mass.get('value', 'nan')) > 0.0
    except ValueError:
        return False


def compose(text: str, locked: Mapping[str, float], base: Base | None,
            joints: tuple[str, ...] | None, where: str) -> tuple[str, tuple[str, ...]]:
    """The robot description and its controlled joints (see the module docstring).

    Raises:
        SimError: naming the joint or link at fault.
    """
    try:
        root_el = ET.fromstring(text)
    except ET.ParseError as err:
        raise SimError(f'{where}: the URDF is not XML ({err})') from err
    if root_el.tag != 'robot':
        raise SimError(f'{where}: expected a <robot> element, got <{root_el.tag}>')
    links = {link.get('name', ''): link for link in root_el.findall('link')}
    all_joints = root_el.findall('joint')
    children: dict[str, ET.Element] = {}
    for joint in all_joints:
        name = joint.get('name', '')
        kind = joint.get('type', '')
        if kind not in (*_MOVABLE, 'fixed'):
            raise SimError(f'{where}: joint {name!r} is {kind!r}; the plant supports revolute, '
                           'continuous, prismatic and fixed joints (the only floating joint is '
                           'the base)')
        parent, child = joint.find('parent'), joint.find('child')
        if parent is None or child is None:
            raise SimError(f'{where}: joint {name!r} lacks its <parent> or <child>')
        children[child.get('link', '')] = joint
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise SimError(f'{where}: expected one root link (a link no joint moves), got {roots}')
    by_name = {joint.get('name', ''): joint for joint in all_joints}
    for name in locked:
        target = by_name.get(name)
        if target is None or target.get('type') not in _MOVABLE:
            names = [j.get('name') for j in all_joints if j.get('type') in _MOVABLE]
            raise SimError(f'{where}: locked joint {name!r} is not a movable joint of the URDF '
                           f'(those are {names})')
    for name, value in _with_mimics(all_joints, locked, where).items():
        target = by_name[name]
        _lock(target, str(target.get('type')), value)
    for joint in all_joints:
        if joint.get('type') == 'continuous':  # an unbounded revolute joint: limits are ignored
            joint.set('type', 'revolute')
            if joint.find('limit') is None:
                ET.SubElement(joint, 'limit', lower=repr(-1e10), upper=repr(1e10),
                              effort=repr(1e10), velocity=repr(1e10))
    for joint in all_joints:
        child_el = joint.find('child')
        assert child_el is not None
        moved = child_el.get('link', '')
        if joint.get('type') != 'fixed' and not _has_mass(links.get(moved, ET.Element('x'))):
            raise SimError(f'{where}: link {moved!r}, moved by joint {joint.get("name")!r}, has '
                           'no <inertial> with a mass > 0 (every moving body needs one)')
    if base is None and not _has_mass(links[roots[0]]):
        raise SimError(f'{where}: the root link {roots[0]!r} has no <inertial> with a mass > 0; '
                       'it is the floating base: give it one, or describe the spacecraft in '
                       'robot.base')
    if base is not None:
        if BASE_LINK in links:
            raise SimError(f'{where}: the URDF already has a link {BASE_LINK!r}, the name of '
                           'the base robot.base adds')
        base_el = ET.Element('link', name=BASE_LINK)
        inertial = ET.SubElement(base_el, 'inertial')
        ET.SubElement(inertial, 'origin', xyz='0 0 0', rpy='0 0 0')
        ET.SubElement(inertial, 'mass', value=repr(base.mass))
        i = base.inertia
        ET.SubElement(inertial, 'inertia', attrib={
            key: repr(float(i[r, c])) for key, (r, c) in (
                ('ixx', (0, 0)), ('ixy', (0, 1)), ('ixz', (0, 2)), ('iyy', (1, 1)),
                ('iyz', (1, 2)), ('izz', (2, 2)))})
        root_el.insert(0, base_el)
        mount = ET.SubElement(root_el, 'joint', name=BASE_MOUNT, type='fixed')
        ET.SubElement(mount, 'origin', xyz=_text(base.xyz), rpy=_text(base.rpy))
        ET.SubElement(mount, 'parent', link=BASE_LINK)
        ET.SubElement(mount, 'child', link=roots[0])
    urdf = ET.tostring(root_el, encoding='unicode')
    movable = _model_joints(urdf, where)
    if joints is None:
        joints = movable
    elif sorted(joints) != sorted(movable) or len(set(joints)) != len(joints):
        raise SimError(f'{where}: joints must name each movable joint once, got {list(joints)} '
                       f'for the {len(movable)} movable (and not locked) joints {list(movable)}')
    if not joints:
        raise SimError(f'{where}: no movable joint is left to control')
    return urdf, tuple(joints)


def _model_joints(urdf: str, where: str) -> tuple[str, ...]:
    """The movable joints of the composed description in Pinocchio's tree order (the order of
    its model, which the plant and the nominal model follow)."""
    try:
        return tuple(free_flyer_model(urdf).names)[2:]
    except InterfaceError as err:
        raise SimError(f'{where}: Pinocchio cannot build the robot ({err})') from err
