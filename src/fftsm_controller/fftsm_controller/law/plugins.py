"""Control laws as plug-ins: a user's law, named beside the built-in ones, without editing the
project (docs/benchmark.md, "Adding your own law (plug-ins)").

A law name is one of

- a built-in law: ``nfsms`` (the paper's) or a key of
  :data:`~fftsm_controller.law.comparison.COMPARISON_LAWS`;
- ``module:Class``: a class of an importable module (``mypkg.mylaw:MyLaw``);
- the name of a Python entry point of the group ``fftsm.laws`` whose value is ``module:Class``
  (a package's ``[project.entry-points."fftsm.laws"]``); a built-in name wins over an entry
  point of the same name.

:func:`make_law` builds any of them (a comparison law by :func:`make_comparison_law`, which
says what a name that is none is); :func:`resolve_law` finds a plug-in's class and checks it
against :class:`LawPlugin`; :func:`plugin_gains` builds its gains record from a scenario's
``controller.law_options``. Everything here is ROS-free; errors are :class:`LawError`.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import math
import re
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from fftsm_controller.law.comparison import COMPARISON_LAWS, ComparisonLaw
from fftsm_controller.law.control import LawOutput, NfsmsController
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains, SearchRange
from fftsm_controller.law.step_checks import checked_n_joints

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]
#: A gains record type: a dataclass (a plug-in's ``gains_type``, the baselines' records).
_Record = TypeVar('_Record', bound='DataclassInstance')

#: The entry-point group a package registers its laws under (value ``module:Class``).
ENTRY_POINT_GROUP = 'fftsm.laws'
#: The proposed law's name.
PROPOSED = 'nfsms'

__all__ = [
    'ENTRY_POINT_GROUP',
    'ControlLaw',
    'LawPlugin',
    'LawPluginClass',
    'PluginLaw',
    'ReplaceableGains',
    'builtin_laws',
    'check_law_name',
    'entry_point_laws',
    'gains_record',
    'known_laws',
    'make_comparison_law',
    'make_law',
    'plugin_gains',
    'resolve_law',
    'searched_fields',
    'unknown_law_error',
]


class ControlLaw(Protocol):
    """What every law is, built-in or plug-in: a gains record, a state to reset, a step."""

    @property
    def gains(self) -> object:
        """The gains record in use (assigning a new one takes effect at the next step).

        Its type is the law's own (:class:`~fftsm_controller.law.gains.Gains`, a baseline's
        record, a plug-in's ``gains_type``): the core does not know it, so the setter is
        handed any object and refuses one that is not a record it takes with LawError."""
        ...

    @gains.setter
    def gains(self, gains: object) -> None: ...

    def reset(self) -> None:
        """Return the law's state (integrators, estimates) to its initial value."""
        ...

    def step(self, q: Vector, qdot: Vector, q_d: Vector, qdot_d: Vector, qddot_d: Vector,
             H0: Matrix, C0qdot: Vector, dt: float) -> LawOutput:
        """One control step: state ``(q rad, qdot rad/s)``, reference ``(q_d, qdot_d,
        qddot_d)`` (rad, rad/s, rad/s^2), nominal terms ``H0`` (kg*m^2) and ``C0qdot`` (N*m),
        ``dt`` (s) since the previous step (0 at the first). Raises LawError on bad input."""
        ...


@runtime_checkable
class LawPlugin(ControlLaw, Protocol):
    """The interface of a plug-in law (the model-based baselines of
    :mod:`~fftsm_controller.law.baselines` have this shape).

    Requirements beyond the members below:

    - ``gains_type``: a dataclass type (frozen, by convention) whose fields all have defaults,
      the law's default gains. A field with ``metadata={'search': SearchRange(low, high,
      log, tuned)}`` is a dimension of ``fftsm tune`` (``tuned=True``: searched by default).
      Option values are checked by the record's own ``replace(changes: Mapping) -> record``
      if it has one, else they must be finite numbers (a bool for a bool field) and the
      record's ``__post_init__`` checks the rest.
    - the constructor ``Class(gains_record, n_joints)``.
    - ``step`` returns a :class:`LawOutput` of fresh float64 arrays: ``tau, u_eq, u_sw, u_ad,
      e1, e2, s, s_bar`` of ``n_joints`` entries and ``c_hat``, ``Theta`` of 3 (zeros, or
      :func:`~fftsm_controller.law.control.regressor`, for a law without adaptive estimates).
    """

    gains_type: ClassVar[type[DataclassInstance]]


class LawPluginClass(Protocol):
    """A plug-in law's class as :func:`resolve_law` has checked it: its ``gains_type`` (a
    dataclass type with defaults for every field) and its constructor ``Class(gains_record,
    n_joints)``, whose instance :func:`make_law` checks against :class:`LawPlugin`."""

    __name__: str

    @property
    def gains_type(self) -> type[DataclassInstance]:
        """The class's gains record type (its fields' defaults: the law's default gains)."""
        ...

    def __call__(self, gains: DataclassInstance, n_joints: int, /) -> object: ...


@runtime_checkable
class ReplaceableGains(Protocol):
    """A gains record with its own validated ``replace(changes) -> record`` (the proposed law's
    :class:`~fftsm_controller.law.gains.Gains` and the baselines' records have one; a plug-in's
    may)."""

    def replace(self, changes: Mapping[str, object]) -> object:
        """A validated copy of the record with ``changes`` (gain name -> value in its units)."""
        ...


class PluginLaw(NamedTuple):
    """A resolved plug-in: its name as given, its ``module:Class`` and the class."""

    name: str  #: ``module:Class`` or the entry point's name
    target: str  #: ``module:Class``
    cls: LawPluginClass

    @property
    def gains_type(self) -> type[DataclassInstance]:
        """The class's gains record type."""
        return self.cls.gains_type

    @property
    def description(self) -> str:
        """The first line of the class's docstring, else ``plug-in law module:Class``."""
        doc = (self.cls.__doc__ or '').strip()
        return doc.splitlines()[0].strip() if doc else f'plug-in law {self.target}'


def builtin_laws() -> tuple[str, ...]:
    """The built-in laws: the proposed one, then the comparison laws."""
    return (PROPOSED, *COMPARISON_LAWS)


def entry_point_laws() -> dict[str, str]:
    """The laws registered under :data:`ENTRY_POINT_GROUP`: name -> ``module:Class``.

    Raises:
        LawError: two installed packages register one name with different classes.
    """
    laws: dict[str, str] = {}
    for point in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if laws.get(point.name, point.value) != point.value:
            raise LawError(f'entry point {point.name!r} of group {ENTRY_POINT_GROUP} is '
                           f'registered twice: {laws[point.name]!r} and {point.value!r}')
        laws[point.name] = point.value
    return laws


def known_laws() -> tuple[str, ...]:
    """Every law that can be named by a plain name: the built-ins, then the entry points."""
    builtins = builtin_laws()
    return builtins + tuple(name for name in entry_point_laws() if name not in builtins)


def unknown_law_error(name: str) -> LawError:
    """The error for a plain name that is neither a built-in nor an entry point."""
    return LawError(f'unknown control law {name!r}; known: {", ".join(known_laws())}; or a '
                    'plug-in class named module:Class')


_TARGET = re.compile(r'^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$')
_MEMBERS = ('gains', 'reset', 'step')


def resolve_law(name: str) -> PluginLaw | None:
    """The plug-in ``name`` names (None for a built-in law), its class checked.

    Raises:
        LawError: an unknown plain name (the message lists the known ones), a malformed
            ``module:Class``, a module that cannot be imported, no such class in it, or a class
            that lacks the :class:`LawPlugin` members or whose ``gains_type`` is not a
            dataclass with defaults for all fields.
    """
    if not isinstance(name, str):
        raise LawError(f'a law name must be a string, got {name!r}')
    if name in builtin_laws():
        return None
    if ':' in name:
        target = name
    else:
        target_of = entry_point_laws().get(name)
        if target_of is None:
            raise unknown_law_error(name)
        target = target_of
    return PluginLaw(name, target, _plugin_class(name, target))


def _plugin_class(name: str, target: str) -> LawPluginClass:
    """The class ``target`` (``module:Class``) names, checked; errors name ``name``."""
    where = name if name == target else f'{name} (entry point {target})'
    if not _TARGET.match(target):
        raise LawError(f'law {where!r}: expected module:Class (dotted names, one colon)')
    module_name, _, qualname = target.partition(':')
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name is not None and (module_name == err.name
                                     or module_name.startswith(f'{err.name}.')):
            raise LawError(f'law {where!r}: no module named {module_name!r} (is its package '
                           'installed, or its directory on PYTHONPATH?)') from err
        raise LawError(f'law {where!r}: importing {module_name!r} failed: {err}') from err
    except Exception as err:  # the module's own code failed: say so, with its error
        raise LawError(f'law {where!r}: importing {module_name!r} failed: '
                       f'{type(err).__name__}: {err}') from err
    obj: Any = module
    for part in qualname.split('.'):
        if not hasattr(obj, part):
            raise LawError(f'law {where!r}: module {module_name!r} has no class {qualname!r}')
        obj = getattr(obj, part)
    if not isinstance(obj, type):
        raise LawError(f'law {where!r}: {qualname!r} is a {type(obj).__name__}, not a class')
    missing = [m for m in _MEMBERS if not hasattr(obj, m)]
    missing += [m for m in ('reset', 'step') if m not in missing and not callable(getattr(obj, m))]
    if not hasattr(obj, 'gains_type'):
        missing.append('gains_type')
    if missing:
        raise LawError(f'law {where!r}: class {qualname} lacks {", ".join(missing)} of the law '
                       'interface (fftsm_controller.law.plugins.LawPlugin: gains_type, gains, '
                       'reset(), step(...) -> LawOutput)')
    cls: Any = obj  # (a class whose members were checked above; its gains_type is next)
    gains_type = cls.gains_type
    if not (isinstance(gains_type, type) and dataclasses.is_dataclass(gains_type)):
        raise LawError(f'law {where!r}: gains_type must be a dataclass type, got '
                       f'{gains_type!r}')
    no_default = [f.name for f in dataclasses.fields(gains_type)
                  if f.init and f.default is dataclasses.MISSING
                  and f.default_factory is dataclasses.MISSING]
    if no_default:
        raise LawError(f'law {where!r}: every field of gains_type {gains_type.__name__} needs '
                       f'a default; {", ".join(no_default)} has none')
    checked: LawPluginClass = cls
    return checked


def plugin_gains(plugin: PluginLaw, options: Mapping[str, object] | None = None
                 ) -> DataclassInstance:
    """The gains record of ``plugin`` with ``options`` (``controller.law_options``) over its
    defaults (:func:`gains_record`).

    Raises:
        LawError: naming the law and the option.
    """
    return gains_record(plugin.name, plugin.gains_type, options)


def gains_record(law: str, gains_type: type[_Record],
                 options: Mapping[str, object] | None = None) -> _Record:
    """A ``gains_type`` record of ``law`` with ``options`` over its defaults: by the record's
    own ``replace(options)`` if it has one, else field by field (known names, finite numbers,
    a bool for a bool field) then the record's own checks (``__post_init__``).

    Raises:
        LawError: naming the law and the option.
    """
    options = {} if options is None else options
    if not isinstance(options, Mapping):
        raise LawError(f'{law}: options must be a mapping, got {options!r}')
    try:
        base = gains_type()
    except (TypeError, ValueError) as err:
        raise _named(law, err, f'the defaults of {gains_type.__name__} are refused: ') from err
    own = getattr(base, 'replace', None)
    if callable(own):
        try:
            record = own(dict(options))
        except (TypeError, ValueError) as err:
            raise _named(law, err) from err
        if not isinstance(record, gains_type):
            raise LawError(f'{law}: {gains_type.__name__}.replace returned a '
                           f'{type(record).__name__}, not a {gains_type.__name__}')
        return record
    names = [f.name for f in dataclasses.fields(gains_type) if f.init]
    unknown = sorted(str(k) for k in options if k not in names)
    if unknown:
        raise LawError(f'{law}: unknown option(s) {unknown}; accepted: {", ".join(names)}')
    values: dict[str, object] = {}
    for key, value in options.items():
        default = getattr(base, key)
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise LawError(f'{law}: option {key}={value!r} must be true or false')
        elif isinstance(value, bool) or not isinstance(value, int | float) or \
                not math.isfinite(value):
            raise LawError(f'{law}: option {key}={value!r} must be a finite number')
        elif isinstance(default, float):
            value = float(value)
        values[key] = value
    try:
        return dataclasses.replace(base, **values)
    except (TypeError, ValueError) as err:
        raise _named(law, err) from err


def _named(law: str, err: Exception, lead: str = '') -> LawError:
    """``err`` as a LawError whose message starts with the law's name."""
    text = str(err)
    return LawError(text if text.startswith(f'{law}:') and not lead else f'{law}: {lead}{text}')


def searched_fields(law: str, gains_type: type[DataclassInstance]
                    ) -> tuple[tuple[str, SearchRange, float], ...]:
    """``(field, search range, default)`` of every field of ``law``'s gains record type with
    ``metadata['search']``, in field order: the law's dimensions for ``fftsm tune`` (each range
    and default in the units of its gain).

    Raises:
        LawError: a ``search`` entry that is not a SearchRange, or whose default is not a
            number.
    """
    base = gains_record(law, gains_type)
    out = []
    for f in dataclasses.fields(gains_type):
        search = f.metadata.get('search')
        if search is None:
            continue
        default = getattr(base, f.name)
        if not isinstance(search, SearchRange) or isinstance(default, bool) or \
                not isinstance(default, int | float):
            raise LawError(f'{law}: field {f.name} of {gains_type.__name__}: '
                           "metadata['search'] must be a SearchRange on a number, got "
                           f'{search!r} on {default!r}')
        out.append((f.name, search, float(default)))
    return tuple(out)


def make_comparison_law(name: str, gains: Gains, n: int,
                        options: Mapping[str, object] | None = None) -> ComparisonLaw:
    """The comparison law ``name`` for ``n`` joints.

    ``gains`` configures the surface laws (their surface from ``k_a, k_b, alpha1, beta1,
    delta``; reaching and adaptive laws as the proposed one); the two model-based baselines
    take their own gains from ``options`` (e.g. ``{'lam': 5.0}``) over their defaults, and
    their per-joint scales from ``gains.k_joint`` (and ``gamma_joint``: the boundary layer's
    switching gain).

    The laws are :data:`~fftsm_controller.law.comparison.COMPARISON_LAWS`. A plug-in law
    (``module:Class``, an ``fftsm.laws`` entry point) is built by :func:`make_law`, which
    builds every law.

    Raises:
        LawError: unknown ``name`` (the message lists the known ones, entry points included),
            a plug-in's name, or a bad option.
    """
    entry = COMPARISON_LAWS.get(name)
    if entry is None:
        if resolve_law(name) is not None:  # (else its own error: unknown, or a built-in)
            raise LawError(f'{name!r} is a plug-in law, not a comparison law: build it with '
                           'fftsm_controller.law.plugins.make_law')
        raise LawError(f'{name!r} is the proposed law, not a comparison law')
    if not isinstance(gains, Gains):
        raise LawError(f'gains must be a Gains record, got {type(gains).__name__}')
    return entry.build(gains, checked_n_joints(n), {} if options is None else options)


def make_law(name: str, gains: Gains, n: int, options: Mapping[str, object] | None = None,
             c_hat0: NDArray[np.float64] | None = None) -> ControlLaw:
    """The law ``name`` for ``n`` joints: the proposed law (``gains``, ``c_hat0``: the initial
    estimates of eq. (24)), a comparison law (``gains`` and ``options``) or a plug-in (its
    gains from ``options``).

    Raises:
        LawError: an unknown or broken law, a bad option, or the plug-in's constructor
            refusing its gains (the message names the law).
    """
    if name == PROPOSED:
        return NfsmsController(gains, n, c_hat0)
    if name in COMPARISON_LAWS:
        return make_comparison_law(name, gains, n, options)
    plugin = resolve_law(name)
    assert plugin is not None  # (not a built-in)
    record = plugin_gains(plugin, options)
    n = checked_n_joints(n)
    try:
        law = plugin.cls(record, n)
    except (TypeError, ValueError) as err:
        raise _named(name, err, f'{plugin.target}(gains, n_joints={n}) failed: ') from err
    if not isinstance(law, LawPlugin):
        raise LawError(f'{name}: an instance of {plugin.target} lacks a member of the law '
                       'interface (gains, reset, step, gains_type)')
    return law


def check_law_name(value: object) -> str | None:
    """Why ``value`` is not a law the controller can build, or None: the rule of the node's
    ``law`` parameter (a plug-in is imported and checked, its gains built from defaults)."""
    if isinstance(value, str) and value in builtin_laws():
        return None
    if not isinstance(value, str) or (':' not in value and value not in entry_point_laws()):
        return (f'law={value!r}: unknown control law; known: {", ".join(known_laws())}; or '
                'module:Class of a plug-in')
    try:
        plugin = resolve_law(value)
        assert plugin is not None
        plugin_gains(plugin)
    except LawError as err:
        return f'law={value!r}: {err}'
    return None
