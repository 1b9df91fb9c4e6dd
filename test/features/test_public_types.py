"""The public signatures of the cores, the law, the plant, the interface contract and the
headless runners say what they take and give: every parameter and return is annotated, and
``typing.Any`` appears nowhere in them (issue 28, item 5).

Checked: each module's own public functions (numba kernels by their Python function), its
public classes' public methods (``__init__`` and ``__call__`` included, properties by their
getter and setter, class and static methods), and their annotated attributes (dataclass and
NamedTuple fields, Protocol members). Annotations are strings (``from __future__ import
annotations``): each is evaluated in its module's namespace and searched for ``Any`` through
its generic arguments (unions, ``Callable``, TypeVar bounds); one that names what only exists
under ``TYPE_CHECKING`` is searched as text. Private names (``_x``) may keep ``Any`` where the
typing is truly dynamic; rclpy-facing node code is outside these modules.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import inspect
import pkgutil
import re
import sys
import textwrap
import types
import typing
from collections.abc import Iterator

import numpy as np
import pytest

#: Packages whose every module is checked (the package module itself included).
PACKAGES = ('fftsm_msgs_py', 'fftsm_controller.law')
#: Single modules checked.
MODULES = (
    'fftsm_controller.core',
    'fftsm_sim.core',
    'fftsm_sim.plant',
    'fftsm_sim.plant_config',
    'fftsm_sim.plant_model',
    'fftsm_sim.integrators',
    'fftsm_sim.actuation',
    'fftsm_sim.disturbance',
    'fftsm_sim.uncertainty',
    'fftsm_sim.robot',
    'fftsm_tools.headless.loop',
    'fftsm_tools.headless.batch',
)

_ANY_TEXT = re.compile(r'(?<![\w.])(typing\.)?Any(?!\w)')
_MISSING = object()


def module_names() -> list[str]:
    """Every module the test covers, packages expanded."""
    names: list[str] = []
    for package in PACKAGES:
        module = importlib.import_module(package)
        names.append(package)
        names += sorted(info.name for info in pkgutil.iter_modules(module.__path__, f'{package}.'))
    return names + list(MODULES)


def _mentions_any(tp: object, namespace: dict[str, object], seen: set[int]) -> bool:
    """Whether the evaluated annotation ``tp`` is or contains ``typing.Any``."""
    if tp is typing.Any:
        return True
    if isinstance(tp, str):
        return _text_mentions_any(tp, namespace)
    if isinstance(tp, typing.ForwardRef):
        return _text_mentions_any(tp.__forward_arg__, namespace)
    if id(tp) in seen:
        return False
    seen.add(id(tp))
    if isinstance(tp, typing.TypeVar):
        parts: tuple[object, ...] = (tp.__bound__, *tp.__constraints__)
        return any(_mentions_any(p, namespace, seen) for p in parts if p is not None)
    if isinstance(tp, list | tuple):
        return any(_mentions_any(p, namespace, seen) for p in tp)
    origin = typing.get_origin(tp)
    if getattr(origin, '__module__', '').startswith('numpy._typing'):
        return False  # (numpy's own protocols of ArrayLike, DTypeLike: numpy's to type)
    args = typing.get_args(tp)
    if origin is np.ndarray:  # NDArray[X]: numpy's own any-shape, X's dtype
        args = args[1:]
    return any(_mentions_any(arg, namespace, seen) for arg in args)


def _text_mentions_any(text: str, namespace: dict[str, object]) -> bool:
    """An annotation string: evaluated in ``namespace`` and searched, or (a name that exists
    only under TYPE_CHECKING) searched as text."""
    try:
        value = eval(text, dict(namespace))
    except (NameError, AttributeError, TypeError):
        return _ANY_TEXT.search(text) is not None
    if isinstance(value, str):  # (a quoted annotation inside the string)
        return _ANY_TEXT.search(value) is not None
    return _mentions_any(value, namespace, set())


def _signature_offences(where: str, func: types.FunctionType, namespace: dict[str, object],
                        bound: bool) -> Iterator[str]:
    """``where:param`` for each unannotated or Any-annotated parameter or return of ``func``
    (``bound``: its first parameter is self or cls)."""
    annotations = getattr(func, '__annotations__', {})
    params = list(inspect.signature(func, eval_str=False).parameters.values())
    if bound and params:
        params = params[1:]
    for param in params:
        annotation = annotations.get(param.name, _MISSING)
        if annotation is _MISSING:
            yield f'{where}:{param.name} (not annotated)'
        elif _mentions_any(annotation, namespace, set()):
            yield f'{where}:{param.name}'
    returned = annotations.get('return', _MISSING)
    if returned is _MISSING:
        yield f'{where}:return (not annotated)'
    elif _mentions_any(returned, namespace, set()):
        yield f'{where}:return'


def _function(obj: object) -> types.FunctionType | None:
    """The Python function of ``obj``: itself, or a numba kernel's ``py_func``."""
    if isinstance(obj, types.FunctionType):
        return obj
    py_func = getattr(obj, 'py_func', None)
    return py_func if isinstance(py_func, types.FunctionType) else None


def _public_method(name: str) -> bool:
    return not name.startswith('_') or name in ('__init__', '__call__')


def _class_offences(module: types.ModuleType, cls: type) -> Iterator[str]:
    """The offences of ``cls``'s own public methods and annotated attributes."""
    namespace = {**vars(module), **vars(cls)}
    generated_init = dataclasses.is_dataclass(cls) or hasattr(cls, '_fields')
    for name, member in vars(cls).items():
        if not _public_method(name) or (name == '__init__' and generated_init):
            continue
        where = f'{module.__name__}.{cls.__qualname__}.{name}'
        if isinstance(member, property):
            for accessor in (member.fget, member.fset):
                func = _function(accessor)
                if func is not None:
                    yield from _signature_offences(where, func, namespace, bound=True)
            continue
        bound = not isinstance(member, staticmethod)
        if isinstance(member, classmethod | staticmethod):
            member = member.__func__
        func = _function(member)
        if func is not None and func.__module__ == module.__name__:
            yield from _signature_offences(where, func, namespace, bound)
    for name, annotation in vars(cls).get('__annotations__', {}).items():
        if not name.startswith('_') and _mentions_any(annotation, namespace, set()):
            yield f'{module.__name__}.{cls.__qualname__}:{name}'


def offences(module: types.ModuleType) -> list[str]:
    """Every public signature and attribute of ``module`` with Any or without an annotation,
    as ``module.qualname:param``."""
    found: list[str] = []
    namespace = vars(module)
    for name, obj in sorted(vars(module).items()):
        if name.startswith('_'):
            continue
        if isinstance(obj, type):
            if obj.__module__ == module.__name__:
                found += _class_offences(module, obj)
            continue
        func = _function(obj)
        if func is not None and func.__module__ == module.__name__:
            found += _signature_offences(f'{module.__name__}.{name}', func, namespace,
                                         bound=False)
    return found


@pytest.mark.parametrize('name', module_names())
def test_public_signatures_have_types_without_any(name: str) -> None:
    found = offences(importlib.import_module(name))
    assert not found, 'Any or no annotation in public signatures:\n' + '\n'.join(found)


_PROBE = """
from __future__ import annotations

import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from somewhere import Hidden

_B = TypeVar('_B', bound='Mapping[str, Any]')


def nested(x: dict[str, list[Any]], y: int | None = None) -> NDArray[np.float64]:
    return np.zeros(1)


def callback(rule: Callable[[Any], str]) -> None: ...


def bound(x: _B) -> _B:
    return x


def qualified(x: typing.Any) -> None: ...


def hidden(x: Hidden[Any], y: Hidden) -> Hidden:
    return y


def unannotated(x, *args: int) -> None: ...


def no_return(x: int): ...


def clean(x: Mapping[str, object], *args: float, **kwargs: str) -> list[int]:
    return []


def any_array(x: NDArray[Any]) -> None: ...


def array_like(x: ArrayLike | None, y: ArrayLike) -> None: ...


def _private(x: Any) -> Any:
    return x


@dataclass
class Record:
    ok: int
    loose: Mapping[str, Any]
    _hidden: Any = None

    @property
    def value(self) -> Any:
        return self.loose

    @classmethod
    def make(cls, x: Any) -> Record:
        return cls(1, {})

    @staticmethod
    def helper(y: int) -> Any:
        return y

    def _private(self, x: Any) -> Any:
        return x


class Pair(NamedTuple):
    a: int
    b: Any


class Law:
    def __init__(self, gains) -> None:
        self._gains = gains

    @property
    def gains(self) -> object:
        return self._gains

    @gains.setter
    def gains(self, gains: Any) -> None:
        self._gains = gains
"""


def test_the_check_finds_each_kind_of_offence() -> None:
    """The checker itself, on a module with one offence of each kind (and clean members)."""
    module = types.ModuleType('fftsm_probe')
    sys.modules['fftsm_probe'] = module
    try:
        exec(compile(textwrap.dedent(_PROBE), '<probe>', 'exec'), vars(module))
        assert offences(module) == [
            'fftsm_probe.Law.__init__:gains (not annotated)',
            'fftsm_probe.Law.gains:gains',
            'fftsm_probe.Pair:b',
            'fftsm_probe.Record.value:return',
            'fftsm_probe.Record.make:x',
            'fftsm_probe.Record.helper:return',
            'fftsm_probe.Record:loose',
            'fftsm_probe.any_array:x',
            'fftsm_probe.bound:x',
            'fftsm_probe.bound:return',
            'fftsm_probe.callback:rule',
            'fftsm_probe.hidden:x',
            'fftsm_probe.nested:x',
            'fftsm_probe.no_return:return (not annotated)',
            'fftsm_probe.qualified:x',
            'fftsm_probe.unannotated:x (not annotated)',
        ]
    finally:
        del sys.modules['fftsm_probe']


def test_every_listed_module_exists() -> None:
    """A module renamed or moved is a failure here, not a module silently unchecked."""
    for name in MODULES:
        assert importlib.util.find_spec(name) is not None, name
