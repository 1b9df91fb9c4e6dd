"""One parameter schema for both nodes and the gains (docs/parameters.md,
docs/sim_parameters.md).

A :class:`ParamSpec` is one ROS parameter: its type, default, description with units, whether
it may change while the node runs, and its rule with the reason. The one validator,
:meth:`ParamSpec.check`, serves the node's declaration and its set-parameters callback (so a
``--params-file`` or ``-p`` value meets it too) and ``fftsm run --set``; the descriptor the
node declares with, the generated YAML defaults and the docs tables come from the same record.
The model is generate_parameter_library's YAML (type, default_value, description, read_only,
validation), written here as data because that library is not on PyPI.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

if TYPE_CHECKING:
    from rcl_interfaces.msg import ParameterDescriptor

#: The ROS parameter types a spec may have.
Kind = Literal['bool', 'integer', 'double', 'string', 'double_array', 'string_array']
#: A parameter's default, of its kind: a bool, an integer, a real, a string, a list (or tuple)
#: of reals or of strings.
ParamValue: TypeAlias = (bool | int | float | str | list[float] | list[str] | tuple[float, ...]
                         | tuple[str, ...])
#: A value rule: why a value is refused, or None. It is called with a value that passed the
#: kind's type check (any value, for a spec with ``rule_types``), so it takes any object.
Rule: TypeAlias = Callable[[object], str | None]


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter of a node.

    Args:
        name: the parameter's name.
        default: its default value.
        kind: its ROS type.
        description: what it means, with its units.
        dynamic: whether it may change while the node runs (else read-only).
        rule: after the type check, why a value is refused (None: admissible).
        rule_text: the rule in words, for the docs table.
        unit: the unit a refusal of a number names (``' (s)'``).
        length: arrays: the number of elements (None: any).
        other_types: ROS ``dynamic_typing``: the node takes a value of another ROS type
            (an integer for a real, ``-p cpu_affinity:=1``, the untyped ``[]`` of a params
            file); reals and real arrays always do.
        rule_types: the rule checks the type too, with messages of its own (the gains: their
            record's), so the generic type check is skipped.
    """

    name: str
    default: ParamValue
    kind: Kind
    description: str
    dynamic: bool = False
    rule: Rule | None = None
    rule_text: str = ''
    unit: str = ''
    length: int | None = None
    other_types: bool = False
    rule_types: bool = False

    def check(self, value: object) -> str | None:
        """Why ``value`` is not admissible for this parameter on its own, or None."""
        reason = self._type_reason(value)
        if reason is None and self.rule is not None:
            reason = self.rule(value)
        return reason

    def _type_reason(self, value: object) -> str | None:
        name, kind = self.name, self.kind
        if self.rule_types:
            return None
        if kind == 'bool':
            return None if isinstance(value, bool) else f'{name}={value!r}: expected true or false'
        if kind == 'integer':
            if isinstance(value, bool) or not isinstance(value, int):
                return f'{name}={value!r}: expected an integer'
            return None
        if kind == 'double':
            if not _real(value):
                return f'{name}={value!r}: expected a finite number{self.unit}'
            return None
        if kind == 'double_array':
            if isinstance(value, str) or not isinstance(value, list | tuple) or \
                    (self.length is not None and len(value) != self.length) or \
                    not all(_real(x) for x in value):
                size = '' if self.length is None else f'{self.length} '
                return f'{name}={value!r}: expected {size}finite numbers'
            return None
        if kind == 'string_array':
            if value is None:  # an empty list in a params file: ROS cannot type it, says None
                return None
            if not isinstance(value, list | tuple) or not all(isinstance(x, str) for x in value):
                return f'{name}={value!r}: expected a list of names'
            return None
        return None if isinstance(value, str) else f'{name}={value!r}: expected a string'

    @property
    def ros_type(self) -> str:
        """The type name the docs tables show."""
        if self.kind == 'double_array' and self.length is not None:
            return f'double[{self.length}]'
        return self.kind

    def descriptor(self) -> ParameterDescriptor:
        """The rcl_interfaces ParameterDescriptor the node declares this parameter with."""
        from rcl_interfaces.msg import ParameterDescriptor

        return ParameterDescriptor(
            name=self.name, description=self.description, read_only=not self.dynamic,
            additional_constraints=self.rule_text,
            dynamic_typing=self.other_types or self.kind in ('double', 'double_array'))


def _real(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and \
        math.isfinite(value)


def by_name(specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    """The specs keyed by name (each name once)."""
    table: dict[str, ParamSpec] = {}
    for spec in specs:
        if spec.name in table:
            raise ValueError(f'parameter {spec.name!r} is specified twice')
        table[spec.name] = spec
    return table


def check_value(specs: Mapping[str, ParamSpec], node: str, name: str, value: object
                ) -> str | None:
    """Why ``value`` is not admissible for ``node``'s parameter ``name``, or None; an unknown
    name is refused with the known ones."""
    spec = specs.get(name)
    if spec is None:
        return f'unknown {node} parameter {name!r}; known: {", ".join(specs)}'
    return spec.check(value)


def real_names(specs: Iterable[ParamSpec]) -> tuple[frozenset[str], frozenset[str]]:
    """The real scalar and the real array parameters, whose integer values a node stores as
    doubles (``fftsm_msgs_py.runtime.keep_reals_real``)."""
    specs = tuple(specs)
    return (frozenset(s.name for s in specs if s.kind == 'double'),
            frozenset(s.name for s in specs if s.kind == 'double_array'))


def positive(name: str, unit: str = '') -> Rule:
    """The rule ``value > 0`` (of a real: the type check comes first)."""
    def rule(value: Any) -> str | None:  # (a real number)
        return None if value > 0 else f'{name}={value!r}: expected a number > 0{unit}'

    return rule


def integer_range(name: str, low: int, high: int | None = None) -> Rule:
    """The rule ``low <= value <= high`` (None: unbounded) of an integer parameter."""
    def rule(value: Any) -> str | None:  # (an integer: the type check comes first)
        if value < low or (high is not None and value > high):
            span = f'>= {low}' if high is None else f'from {low} to {high}'
            return f'{name}={value!r}: expected an integer {span}'
        return None

    return rule


def one_of(name: str, choices: Iterable[str], what: str = 'value') -> Rule:
    """The rule ``value in choices``."""
    choices = tuple(choices)
    return lambda value: None if value in choices else \
        f'{name}={value!r}: unknown {what}; known: {", ".join(choices)}'


def range_text(low: int, high: int | None = None) -> str:
    """An integer range in words, for the docs tables."""
    return f'>= {low}' if high is None else f'{low} to {high}'


def integer_param(name: str, default: int, description: str, low: int,
                  high: int | None = None, dynamic: bool = False) -> ParamSpec:
    """An integer parameter from ``low`` to ``high`` (None: unbounded)."""
    return ParamSpec(name, default, 'integer', description, dynamic,
                     integer_range(name, low, high), range_text(low, high))


def seconds_param(name: str, default: float, description: str, dynamic: bool = False
                  ) -> ParamSpec:
    """A duration in seconds, > 0."""
    return ParamSpec(name, default, 'double', description, dynamic, positive(name, ' (s)'),
                     '> 0', ' (s)')
