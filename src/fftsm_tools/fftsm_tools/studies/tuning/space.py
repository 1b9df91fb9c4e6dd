"""The search space of ``fftsm tune``: each law's gains, with the ranges of their own schema
(docs/tuning.md).

The NFSMS gains and the comparison laws that share them take their ranges from
:data:`~fftsm_controller.law.gains.GAIN_SPECS` (``GainSpec.search``); the two model-based
baselines and a plug-in law (``module:Class``, an ``fftsm.laws`` entry point:
:mod:`fftsm_controller.law.plugins`) from their gains records' field metadata. A vector gain
is searched element by element (``eta[0]``, ``eta[1]``, ...). A user narrows the space, or
fixes gains, with a small YAML file (:func:`load_space_file`); every sampled set is then
validated by the law's own checks, so the rules between gains (the exponent conditions of
eqs. (7)-(24)) always hold in a run.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fftsm_controller.law.baselines import ComputedTorquePdGains, LinearBoundaryLayerGains
from fftsm_controller.law.comparison import COMPARISON_LAWS
from fftsm_controller.law.gains import SPECS_BY_NAME, GainSpec, SearchRange
from fftsm_tools.errors import ToolsError

if TYPE_CHECKING:
    from fftsm_tools.scenario import Scenario

#: Every built-in law ``fftsm tune`` (and ``fftsm compare``) knows, the proposed one first
#: (a plug-in law is named by ``module:Class`` or its entry point).
LAWS: tuple[str, ...] = ('nfsms', *COMPARISON_LAWS)

#: The gains of the shared schema each surface law uses (the others do not act on it).
_SURFACE_GAINS = ('k_a', 'k_b', 'delta', 'alpha1', 'beta1')
_REACHING_GAINS = ('alpha2', 'beta2', 'gamma1', 'gamma2', 'gamma3', 'ss_m', 'ss_n', 'ss_r')
_ADAPTIVE_GAINS = ('eta', 'eps_n', 'upsilon')
_NFSMS_FACTOR = ('s_m', 's_n', 's_r')
_PER_JOINT = ('k_joint', 'gamma_joint')

#: Law -> the gains it reads: ``('gains', names)`` of the shared schema, or
#: ``('law_options', record type)`` for a baseline with a gains record of its own.
_LAW_GAINS: dict[str, tuple[str, tuple[str, ...]]] = {
    'nfsms': ('gains', _SURFACE_GAINS + _NFSMS_FACTOR + _REACHING_GAINS + _ADAPTIVE_GAINS
              + _PER_JOINT),
    'nfsms_no_adaptive': ('gains', _SURFACE_GAINS + _NFSMS_FACTOR + _REACHING_GAINS
                          + _PER_JOINT),
    'classic_fixed_time': ('gains', _SURFACE_GAINS + _REACHING_GAINS + _ADAPTIVE_GAINS
                           + _PER_JOINT),
    'ni': ('gains', _SURFACE_GAINS + _REACHING_GAINS + _ADAPTIVE_GAINS + _PER_JOINT),
    'cao': ('gains', _SURFACE_GAINS + _REACHING_GAINS + _ADAPTIVE_GAINS + _PER_JOINT),
    'linear_boundary_layer': ('law_options',
                              tuple(f.name for f in fields(LinearBoundaryLayerGains))),
    'computed_torque_pd': ('law_options', tuple(f.name for f in fields(ComputedTorquePdGains))),
}
_RECORDS: dict[str, Any] = {'linear_boundary_layer': LinearBoundaryLayerGains,
                            'computed_torque_pd': ComputedTorquePdGains}
#: The shared schema's per-joint gains the two baselines read beside their own records
#: (written under ``controller.gains``: the diagonal gains of docs/comparison.md).
_BASELINE_PER_JOINT: dict[str, tuple[str, ...]] = {
    'linear_boundary_layer': ('k_joint', 'gamma_joint'), 'computed_torque_pd': ('k_joint',)}


def shared_gain_names(law: str) -> tuple[str, ...]:
    """The gains of the shared schema a law with its own gains record also reads (they go
    under ``controller.gains``, the record's under ``controller.law_options``)."""
    return _BASELINE_PER_JOINT.get(law, ())
assert set(_LAW_GAINS) == set(LAWS), 'every law has its gains listed'


@dataclass(frozen=True)
class Dimension:
    """One searched value: a scalar gain, or one element of a vector gain."""

    name: str  #: as shown and stored: ``gamma3``, ``eta[1]``, ``lam``
    gain: str  #: the gain it belongs to
    index: int | None  #: the element of a vector gain, None for a scalar
    low: float
    high: float
    log: bool
    default: float  #: the law's default value (the paper's, for the shared gains)
    description: str
    #: ``value``: the gain (element) itself; ``inertia_power``: the exponent p of a per-joint
    #: gain set from the joints' inertias, ``(m_i / m_max)^-p`` (:data:`PER_JOINT_MODES`)
    kind: str = 'value'


#: How the per-joint gains are searched (``fftsm tune --per-joint``): ``inertia`` one exponent
#: a gain, each joint's scale ``(m_i / m_max)^-p`` from its nominal inertia ``m_i = H0_ii(q0)``
#: (a light joint gets the higher bandwidth it needs; p = 0 is the paper's law); ``free`` one
#: dimension a joint; ``none`` not searched (scalar gains, the paper's form).
PER_JOINT_MODES: tuple[str, ...] = ('inertia', 'free', 'none')


@dataclass(frozen=True)
class SearchSpace:
    """The dimensions searched for ``law`` and the values held fixed (gain -> value)."""

    law: str
    target: str  #: where the values go in a scenario's controller section
    dimensions: tuple[Dimension, ...]
    fixed: Mapping[str, Any]
    n: int | None = None  #: the robot's joints (the per-joint gains' length)
    #: the joints' nominal inertias ``H0_ii(q0)`` (kg m^2) for ``inertia_power`` dimensions
    inertia: tuple[float, ...] | None = None

    def controller_values(self, params: Mapping[str, float]) -> dict[str, Any]:
        """The gain values of one sampled point (``Dimension.name -> value``), vectors
        assembled, with the fixed values: what goes under ``controller.<target>``."""
        values: dict[str, Any] = dict(self.fixed)
        vectors: dict[str, list[float]] = {}
        for dim in self.dimensions:
            if dim.kind == 'inertia_power':
                values[dim.gain] = inertia_scales(self.inertia, float(params[dim.name]))
            elif dim.index is None:
                values[dim.gain] = float(params[dim.name])
            else:
                default = _vector_default(dim.gain)
                if SPECS_BY_NAME[dim.gain].per_joint and self.n is not None:
                    default = default * self.n if len(default) == 1 else default
                vector = vectors.setdefault(dim.gain, list(default))
                vector[dim.index] = float(params[dim.name])
        values.update(vectors)
        return values

    def defaults(self) -> dict[str, float]:
        """The law's default point (the paper's gains for the NFSMS laws)."""
        return {dim.name: dim.default for dim in self.dimensions}

    def describe(self) -> list[str]:
        """The space as lines of a table (``fftsm tune --list-space``)."""
        lines = [f'search space of law {self.law} ({self.target}):',
                 f'  {"name":<12} {"low":>10} {"high":>10}  {"scale":<6} {"default":>10}  '
                 'description']
        for dim in self.dimensions:
            lines.append(f'  {dim.name:<12} {dim.low:>10.4g} {dim.high:>10.4g}  '
                         f'{"log" if dim.log else "linear":<6} {dim.default:>10.4g}  '
                         f'{dim.description}')
        if self.fixed:
            lines.append('  fixed: ' + ', '.join(f'{k}={v!r}' for k, v in self.fixed.items()))
        if self.inertia is not None:
            lines.append('  joint inertias m_i = H0_ii(q0) (kg m^2): '
                         + ', '.join(f'{m:.3g}' for m in self.inertia))
        return lines


def inertia_scales(inertia: Sequence[float] | None, power: float) -> list[float]:
    """Per-joint scales ``(m_i / m_max)^-power`` of the joints' inertias ``m_i``."""
    if inertia is None:
        raise ToolsError("an inertia-scaled per-joint gain needs the joints' inertias")
    top = max(inertia)
    return [float((m / top) ** -power) for m in inertia]


def _vector_default(gain: str) -> tuple[float, ...]:
    default = SPECS_BY_NAME[gain].default
    return default if isinstance(default, tuple) else (default,)


def _candidates(law: str, n: int | None) -> dict[str, tuple[Dimension, ...]]:
    """Gain -> its dimensions (with the schema's ranges), every gain ``law`` reads, for a
    robot of ``n`` joints (None: not known, a per-joint gain is one dimension ``name[*]``,
    to be shown)."""
    target, names = _law_gains(law)
    table: dict[str, tuple[Dimension, ...]] = {}
    if target == 'gains':
        for name in names:
            spec = SPECS_BY_NAME[name]
            if spec.search is None:
                continue
            table[name] = _spec_dimensions(spec, spec.search, n)
        return table
    for name, search, default in _record_fields(law):
        table[name] = (Dimension(name, name, None, search.low, search.high, search.log,
                                 default, f'{law} option {name}'),)
    for name in shared_gain_names(law):
        spec = SPECS_BY_NAME[name]
        assert spec.search is not None
        table[name] = _spec_dimensions(spec, spec.search, n)
    return table


def _record_type(law: str) -> type[Any]:
    """The gains record type of a law with one of its own (a baseline, a plug-in law named by
    ``module:Class`` or an entry point); ToolsError for an unknown or broken law."""
    if law in _RECORDS:
        record: type[Any] = _RECORDS[law]
        return record
    from fftsm_controller.law.errors import LawError
    from fftsm_controller.law.plugins import entry_point_laws, known_laws, resolve_law

    try:
        if ':' not in law and law not in entry_point_laws():
            raise ToolsError(f'--law {law!r}: unknown law; known: {", ".join(known_laws())}; '
                             'or a plug-in named module:Class')
        plugin = resolve_law(law)
    except LawError as err:
        raise ToolsError(f'--law {law!r}: {err}') from err
    assert plugin is not None  # (a built-in law is in _LAW_GAINS)
    return plugin.gains_type


def _record_fields(law: str) -> tuple[tuple[str, SearchRange, float], ...]:
    """``(field, range, default)`` of the searchable fields of a law with its own gains
    record, in field order."""
    from fftsm_controller.law.errors import LawError
    from fftsm_controller.law.plugins import searched_fields

    try:
        return searched_fields(law, _record_type(law))
    except LawError as err:
        raise ToolsError(f'--law {law!r}: {err}') from err


def _law_gains(law: str) -> tuple[str, tuple[str, ...]]:
    """:data:`_LAW_GAINS` of ``law``; for a plug-in, its searchable gains record fields."""
    if law in _LAW_GAINS:
        return _LAW_GAINS[law]
    return 'law_options', tuple(name for name, _, _ in _record_fields(law))


def _spec_dimensions(spec: GainSpec, search: SearchRange, n: int | None
                     ) -> tuple[Dimension, ...]:
    description = spec.description.split(',')[0].split(' eq')[0].split(':')[0].rstrip('.')
    if spec.per_joint:
        if n is None:
            return (Dimension(f'{spec.name}[*]', spec.name, None, search.low, search.high,
                              search.log, 1.0, f'{description}, one per joint'),)
        return tuple(Dimension(f'{spec.name}[{i}]', spec.name, i, search.low, search.high,
                               search.log, 1.0, f'{description}, joint {i}')
                     for i in range(n))
    if spec.length is None:
        assert isinstance(spec.default, float | int)
        return (Dimension(spec.name, spec.name, None, search.low, search.high, search.log,
                          float(spec.default), description),)
    defaults = _vector_default(spec.name)
    return tuple(Dimension(f'{spec.name}[{i}]', spec.name, i, search.low, search.high,
                           search.log, defaults[i], f'{description}, element {i}')
                 for i in range(spec.length))


def _tuned_by_default(law: str, gain: str) -> bool:
    if gain in shared_gain_names(law):
        shared = SPECS_BY_NAME[gain].search
        return shared is not None and shared.tuned
    if law not in _LAW_GAINS or _LAW_GAINS[law][0] == 'law_options':
        return any(name == gain and search.tuned for name, search, _ in _record_fields(law))
    search = SPECS_BY_NAME[gain].search
    return search is not None and search.tuned


def search_space(law: str, user: Mapping[str, Any] | None = None, n: int | None = None,
                 per_joint: str = 'free', inertia: Sequence[float] | None = None
                 ) -> SearchSpace:
    """The space of ``law`` for a robot of ``n`` joints, narrowed by a user's space mapping
    (:func:`load_space_file`'s), its per-joint gains searched as ``per_joint`` says
    (:data:`PER_JOINT_MODES`; ``inertia`` needs the joints' ``inertia``). Without ``n``
    (``--list-space`` alone) a per-joint gain shows as one row.

    Raises:
        ToolsError: an unknown law, or a space mapping that names a gain the law does not
            read, a range outside the schema's admissible range, or a bad value.
    """
    if law not in _LAW_GAINS:
        _record_type(law)  # (ToolsError for an unknown or broken law)
    if per_joint not in PER_JOINT_MODES:
        raise ToolsError(f'--per-joint {per_joint!r}: expected one of '
                         f'{", ".join(PER_JOINT_MODES)}')
    candidates = _candidates(law, n)
    for gain in _PER_JOINT:
        if gain not in candidates:
            continue
        if per_joint == 'none':
            del candidates[gain]
        elif per_joint == 'inertia' and n is not None:
            if inertia is None or len(inertia) != n or not all(m > 0 for m in inertia):
                raise ToolsError(f'--per-joint inertia needs {n} inertias > 0, got {inertia!r}')
            candidates[gain] = (Dimension(
                f'{gain}^p', gain, None, 0.0, 1.0, False, 0.0,
                'exponent p: joint i scaled by (m_i / m_max)^-p', 'inertia_power'),)
    user = dict(user or {})
    unknown = sorted(set(user) - {'search', 'fixed'})
    if unknown:
        raise ToolsError(f'space: unknown key(s) {unknown}; expected search, fixed')
    search = user.get('search')
    fixed = user.get('fixed') or {}
    if search is not None and not isinstance(search, Mapping | list):
        raise ToolsError(f'space.search: expected a mapping gain -> [low, high] (or a list of '
                         f'gains), got {search!r}')
    if not isinstance(fixed, Mapping):
        raise ToolsError(f'space.fixed: expected a mapping gain -> value, got {fixed!r}')
    reads = ', '.join(candidates)
    for gain in (*(search or ()), *fixed):
        if gain not in candidates:
            raise ToolsError(f'space: law {law} does not read a gain {gain!r} that can be '
                             f'searched; it reads {reads}')
    both = sorted(set(search or ()) & set(fixed))
    if both:
        raise ToolsError(f'space: {both} both searched and fixed')
    if search is None:
        chosen: dict[str, Any] = {g: None for g in candidates
                                  if _tuned_by_default(law, g) and g not in fixed}
    elif isinstance(search, list):
        chosen = {str(g): None for g in search}
    else:
        chosen = dict(search)
    dims: list[Dimension] = []
    for gain, bounds in chosen.items():
        for dim in candidates[gain]:
            dims.append(_narrowed(law, dim, bounds))
    if not dims:
        raise ToolsError(f'space: nothing left to search for law {law}')
    _check_fixed(law, fixed)
    for gain in _PER_JOINT:
        value = fixed.get(gain)
        if n is not None and isinstance(value, list | tuple) and len(value) not in (1, n):
            raise ToolsError(f'space.fixed.{gain}: expected one entry or n = {n}, got '
                             f'{list(value)!r}')
    target = _law_gains(law)[0]
    shown = None if inertia is None else tuple(float(m) for m in inertia)
    return SearchSpace(law, target, tuple(dims), dict(fixed), n, shown)


def _narrowed(law: str, dim: Dimension, bounds: Any) -> Dimension:
    """``dim`` with the user's ``[low, high]`` (or ``{low, high, log}``), checked."""
    if bounds is None or bounds == 'default':
        return dim
    log = dim.log
    if isinstance(bounds, Mapping):
        log = bounds.get('log', log)
        bounds = [bounds.get('low', dim.low), bounds.get('high', dim.high)]
    if not isinstance(bounds, list | tuple) or len(bounds) != 2 or not all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
            for x in bounds) or not isinstance(log, bool):
        raise ToolsError(f'space.search.{dim.gain}: expected [low, high] (finite numbers) or '
                         f'{{low, high, log}}, got {bounds!r}')
    low, high = float(bounds[0]), float(bounds[1])
    if not low < high:
        raise ToolsError(f'space.search.{dim.gain}: low={low!r} must be below high={high!r}')
    if log and low <= 0.0:
        raise ToolsError(f'space.search.{dim.gain}: a log scale needs low > 0, got {low!r}')
    for value in (low, high) if dim.kind == 'value' else ():  # (any exponent is admissible)
        reason = _admissible(law, dim.gain, value)
        if reason is not None:
            raise ToolsError(f'space.search.{dim.gain}: [{low!r}, {high!r}] leaves the '
                             f'admissible range: {reason}')
    return Dimension(dim.name, dim.gain, dim.index, low, high, log, dim.default,
                     dim.description, dim.kind)


def _admissible(law: str, gain: str, value: float) -> str | None:
    """Why ``value`` is not admissible for ``gain`` on its own (the schema's rule), or None."""
    if (law in _LAW_GAINS and _LAW_GAINS[law][0] == 'gains') or gain in shared_gain_names(law):
        spec = SPECS_BY_NAME[gain]
        if spec.check(value):
            return None
        return f'{gain}={value!r} violates {spec.rule}' + (f' ({spec.why})' if spec.why else '')
    from fftsm_controller.law.errors import LawError
    from fftsm_controller.law.plugins import gains_record

    try:  # (the record's own checks: a baseline's gains are > 0)
        gains_record(law, _record_type(law), {gain: value})
    except LawError as err:
        return str(err)
    return None


def _check_fixed(law: str, fixed: Mapping[str, Any]) -> None:
    from fftsm_controller.law.errors import LawError
    from fftsm_controller.law.gains import Gains
    from fftsm_controller.law.plugins import gains_record

    try:
        if law in _LAW_GAINS and _LAW_GAINS[law][0] == 'gains':
            Gains.paper().replace(fixed)
        else:
            shared = shared_gain_names(law)
            Gains.paper().replace({k: v for k, v in fixed.items() if k in shared})
            gains_record(law, _record_type(law), {k: v for k, v in fixed.items()
                                                  if k not in shared})
    except LawError as err:
        raise ToolsError(f'space.fixed: {err}') from err


def load_space_file(path: Path) -> dict[str, Any]:
    """A user's space file: ``{search: {gain: [low, high] | default, ...}, fixed: {gain:
    value}}`` (both optional; without ``search`` the law's default gains are searched).

    Raises:
        ToolsError: the file cannot be read, is not UTF-8 YAML, or is not such a mapping.
    """
    import yaml

    try:
        doc = yaml.safe_load(path.read_text(encoding='utf-8'))
    except FileNotFoundError as err:
        raise ToolsError(f'--space: no file at {str(path)!r}') from err
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ToolsError(f'--space {str(path)!r}: cannot read it as UTF-8 YAML ({err})') from err
    if doc is None:
        return {}
    if not isinstance(doc, Mapping):
        raise ToolsError(f'--space {str(path)!r}: expected a mapping with search and/or fixed, '
                         f'got {doc!r}')
    return dict(doc)


def joint_inertias(scenario: Scenario) -> tuple[float, ...]:
    """Each controlled joint's inertia in the nominal model at the initial state,
    ``H0_ii(q0)`` (kg m^2; kg for a prismatic joint): what sets the bandwidth a light joint
    needs against a disturbance torque, and the torque a heavy one asks for."""
    import numpy as np

    from fftsm_controller.nominal import NominalModel

    robot = scenario.robot
    model = NominalModel.from_urdf_string(robot.urdf, robot.joints)
    H0, _ = model.terms(np.asarray(scenario.plant.q0, dtype=np.float64), np.zeros(robot.n))
    return tuple(float(x) for x in np.diag(H0))


def all_spaces() -> Sequence[SearchSpace]:
    """The default space of every law (the docs' table and ``--list-space`` without a law)."""
    return [search_space(law) for law in LAWS]


def torque_limit(text: str | None, urdf_limits: tuple[float, ...] | None, n: int
                 ) -> tuple[float, ...]:
    """The peak torque allowed (N*m a joint) from a ``--torque-limit`` text: one number, or
    ``n`` separated by commas; None: the URDF's effort limits (``fftsm tune``, ``fftsm
    bench``)."""
    if text is None:
        if urdf_limits is None:
            raise ToolsError("the robot's URDF gives no effort limit for every joint: give "
                             '--torque-limit')
        return urdf_limits
    try:
        values = tuple(float(x) for x in text.split(','))
    except ValueError as err:
        raise ToolsError(f'--torque-limit {text!r}: expected a number or {n} numbers '
                         'separated by commas') from err
    if len(values) == 1:
        values = values * n
    if len(values) != n or not all(math.isfinite(v) and v > 0 for v in values):
        raise ToolsError(f'--torque-limit {text!r}: expected one number > 0 or {n} (one per '
                         'joint)')
    return values
