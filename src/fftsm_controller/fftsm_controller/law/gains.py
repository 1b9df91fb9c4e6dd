"""The gains of the NFSMS controller: ONE schema, and the validated record built from it.

Every gain of the paper's section 4 is described once, in :data:`GAIN_SPECS` (name, default,
sentence description with units, admissible range and the reason for it). The ROS parameter
declarations of the controller node, the YAML defaults in ``config/controller.yaml``, the docs
table (``docs/parameters.md``) and the validation below are all generated from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, NamedTuple

from fftsm_controller.law.errors import LawError


class GainsError(LawError):
    """A gains set that violates the schema; ``problems`` lists one reason per violation."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__('invalid gains: ' + '; '.join(problems))
        self.problems = problems


class SearchRange(NamedTuple):
    """Where a tuner looks for a gain (``fftsm tune``, docs/tuning.md): ``low <= x <= high``,
    inside the admissible range, on a log scale where the gain spans decades. ``tuned``: searched
    unless the user's space says otherwise (the others keep their value)."""

    low: float
    high: float
    log: bool = True
    tuned: bool = False


@dataclass(frozen=True)
class GainSpec:
    """One gain of the schema.

    ``length`` is ``None`` for a real scalar and the array length for a real vector. The
    admissible set is ``lower < x < upper`` (``>=``/``<=`` where ``*_closed``); every element of
    a vector must satisfy it. ``why`` is appended to a rejection to say why the rule exists.
    ``search`` is the range a tuner explores (every element of a vector alike). A
    ``per_joint`` gain is a vector of one entry (the same for every joint) or of n entries,
    one per joint (its length is checked when the law is built for n joints).
    """

    name: str
    default: float | tuple[float, ...]
    description: str
    lower: float | None = None
    upper: float | None = None
    lower_closed: bool = False
    upper_closed: bool = False
    length: int | None = None
    why: str = ''
    search: SearchRange | None = None
    per_joint: bool = False

    @property
    def is_vector(self) -> bool:
        """True for a vector gain (of fixed length, or per joint)."""
        return self.length is not None or self.per_joint

    @property
    def rule(self) -> str:
        """The admissible range as a person reads it, e.g. ``0.75 < beta1 < 1``."""
        lo = '' if self.lower is None else f'{self.lower:g} {"<=" if self.lower_closed else "<"} '
        hi = '' if self.upper is None else f' {"<=" if self.upper_closed else "<"} {self.upper:g}'
        subject = self.name if not self.is_vector else f'each element of {self.name}'
        return f'{lo}{subject}{hi}'

    def check(self, value: float) -> bool:
        """True when the scalar ``value`` (one element for vectors; in the gain's units, as
        the schema gives them) is admissible."""
        if not math.isfinite(value):
            return False
        if self.lower is not None and (value < self.lower or
                                       (value == self.lower and not self.lower_closed)):
            return False
        if self.upper is not None and (value > self.upper or
                                       (value == self.upper and not self.upper_closed)):
            return False
        return True


_MISPRINT_5 = ('the reaching-law exponent 4*beta2 - 3 must be positive, otherwise u_sw is '
               'unbounded as s -> 0 (the paper allows 1/2 < beta2 < 1: misprint 5 of '
               'docs/control_law.md)')

#: The schema: every gain of the paper's section 4, with the paper's values as defaults.
GAIN_SPECS: tuple[GainSpec, ...] = (
    GainSpec('k_a', 0.8, 'Surface gain k_a on Sc, eq. (7) (1/s).', lower=0.0,
             search=SearchRange(0.1, 30.0, tuned=True)),
    GainSpec('k_b', 0.6, 'Surface gain k_b on Sz, eq. (7) (1/s).', lower=0.0,
             search=SearchRange(0.1, 30.0, tuned=True)),
    GainSpec('s_m', 0.5, 'Amplitude s_m of the surface factor N(e1), eq. (7) (-).', lower=0.0,
             search=SearchRange(0.01, 10.0)),
    GainSpec('s_n', 0.5, 'Scale s_n of the surface factor N(e1), eq. (7) (rad^-s_r).',
             lower=0.0,
             search=SearchRange(0.01, 100.0, tuned=True)),
    GainSpec('s_r', 1.0, 'Exponent s_r of the surface factor N(e1), eq. (7) (-).', lower=0.0,
             search=SearchRange(0.25, 4.0, log=False)),
    GainSpec('delta', 0.001, 'Half-width delta of the singularity-free switch region of '
             'Sc, Sz, eqs. (8)-(9) (rad).', lower=0.0, upper=1.0,
             search=SearchRange(1e-4, 0.1)),
    GainSpec('alpha1', 9 / 7, 'Surface exponent alpha1 (large errors), eqs. (8)-(9) (-).',
             lower=1.0,
             search=SearchRange(1.01, 3.0, log=False)),
    GainSpec('beta1', 15 / 17, 'Surface exponent beta1 (small errors), eqs. (8)-(9) (-).',
             lower=0.75, upper=1.0,
             why='the paper requires 3/4 < beta1 < 1 so that 4*beta1 - 3 > 0',
             search=SearchRange(0.76, 0.99, log=False)),
    GainSpec('alpha2', 9 / 7, 'Reaching-law exponent alpha2 (large errors), eq. (22) (-).',
             lower=1.0,
             search=SearchRange(1.01, 3.0, log=False)),
    GainSpec('beta2', 15 / 17, 'Reaching-law exponent beta2 (small errors), eq. (22) (-).',
             lower=0.75, upper=1.0, why=_MISPRINT_5,
             search=SearchRange(0.76, 0.99, log=False)),
    GainSpec('gamma1', 0.8, 'Reaching-law gain gamma1 on sig^(1+2 sigma2)(s), eq. (22) (1/s).',
             lower=0.0,
             search=SearchRange(0.01, 10.0, tuned=True)),
    GainSpec('gamma2', 0.6, 'Reaching-law gain gamma2 on sig^(2 lambda2 - 1)(s), eq. (22) '
             '(1/s).', lower=0.0,
             search=SearchRange(0.01, 10.0, tuned=True)),
    GainSpec('gamma3', 0.4, 'Reaching-law gain gamma3 on s, eq. (22) (1/s).', lower=0.0,
             search=SearchRange(0.1, 100.0, tuned=True)),
    GainSpec('ss_m', 0.5, 'Amplitude ss_m of the reaching-law factor N(s), eq. (22) (-).',
             lower=0.0,
             search=SearchRange(0.01, 10.0)),
    GainSpec('ss_n', 1.2, 'Scale ss_n of the reaching-law factor N(s), eq. (22) '
             '((rad/s)^-ss_r).', lower=0.0,
             search=SearchRange(0.01, 100.0)),
    GainSpec('ss_r', 2.0, 'Exponent ss_r of the reaching-law factor N(s), eq. (22) (-).',
             lower=0.0,
             search=SearchRange(0.25, 4.0, log=False)),
    GainSpec('eta', (0.8, 0.3, 2.0), 'Adaptation rates eta = diag(eta1, eta2, eta3), eq. (24) '
             '(-).', length=3, lower=0.0,
             search=SearchRange(1e-3, 100.0)),
    GainSpec('eps_n', 0.1, 'Adaptive-term constant epsilon_N, eqs. (23)-(24); eps_n^2 has the '
             'units of c_d^T theta ||s|| in eq. (27) (rad*s^-1.5).',
             lower=0.0,
             search=SearchRange(1e-2, 1e3, tuned=True)),
    GainSpec('upsilon', (0.01, 0.01, 0.01), 'Leakage upsilon = diag(upsilon1, upsilon2, '
             'upsilon3) of the adaptive law, eq. (24) (-).', length=3, lower=0.0,
             search=SearchRange(1e-4, 1.0)),
    GainSpec('k_joint', (1.0,), 'Per-joint scale kappa_i of the surface gains: joint i uses '
             'kappa_i k_a and kappa_i k_b in eq. (7); one entry for every joint, or one per '
             'joint (-).', lower=0.0, per_joint=True,
             search=SearchRange(1e-2, 1e2, tuned=True)),
    GainSpec('gamma_joint', (1.0,), 'Per-joint scale rho_i of the reaching law: joint i uses '
             'rho_i gamma1, rho_i gamma2, rho_i gamma3 in eq. (22); one entry for every '
             'joint, or one per joint (-).', lower=0.0, per_joint=True,
             search=SearchRange(1e-2, 1e2, tuned=True)),
)

SPECS_BY_NAME: dict[str, GainSpec] = {spec.name: spec for spec in GAIN_SPECS}


@dataclass(frozen=True)
class Gains:
    """A validated gains set (build it with :func:`make_gains` or :meth:`paper`)."""

    k_a: float
    k_b: float
    s_m: float
    s_n: float
    s_r: float
    delta: float
    alpha1: float
    beta1: float
    alpha2: float
    beta2: float
    gamma1: float
    gamma2: float
    gamma3: float
    ss_m: float
    ss_n: float
    ss_r: float
    eta: tuple[float, float, float]
    eps_n: float
    upsilon: tuple[float, float, float]
    k_joint: tuple[float, ...]
    gamma_joint: tuple[float, ...]

    @classmethod
    def paper(cls) -> Gains:
        """The paper's section 4 values (the schema defaults)."""
        return make_gains({})

    def as_dict(self) -> dict[str, float | tuple[float, ...]]:
        """Name -> value, in schema order (vectors as tuples), in the units the schema gives
        each gain."""
        return {spec.name: getattr(self, spec.name) for spec in GAIN_SPECS}

    def replace(self, changes: Mapping[str, object]) -> Gains:
        """A new validated set with ``changes`` applied; the whole set is checked at once."""
        return make_gains({**self.as_dict(), **changes})


def _coerce(spec: GainSpec, value: Any, problems: list[str]) -> float | tuple[float, ...] | None:
    """Turn an int/float (or a sequence of them) into floats, reporting what does not fit."""

    def real(x: object) -> float | None:
        if isinstance(x, bool) or not isinstance(x, int | float):
            return None
        return float(x)

    if not spec.is_vector:
        number = real(value)
        if number is None:
            problems.append(f'{spec.name}={value!r}: expected a real number ({spec.description})')
            return None
        return number
    size = 'one or n (one per joint)' if spec.per_joint else str(spec.length)
    if isinstance(value, str | bytes) or not hasattr(value, '__len__'):
        problems.append(f'{spec.name}={value!r}: expected a list of {size} real numbers')
        return None
    items = [real(x) for x in value]
    if (len(items) != spec.length if not spec.per_joint else not items) or \
            any(x is None for x in items):
        problems.append(f'{spec.name}={list(value)!r}: expected a list of {size} real '
                        'numbers')
        return None
    return tuple(x for x in items if x is not None)


def _switch_coefficients_finite(delta: float, beta1: float) -> bool:
    """True when the switch polynomial coefficients of eqs. (10)-(15) are finite numbers."""
    try:
        return all(math.isfinite(delta ** p) for p in (2 * beta1 - 4, 4 * beta1 - 6))
    except (OverflowError, ZeroDivisionError):
        return False


def make_gains(values: Mapping[str, object]) -> Gains:
    """Validate ``values`` (missing names take the schema default) into a :class:`Gains`.

    Integers are accepted where reals are expected. Every violation is reported at once, each
    naming the parameter, the value and the rule; unknown names are rejected.

    Raises:
        GainsError: when any value is unknown, of the wrong type or out of its range.
    """
    problems: list[str] = []
    unknown = sorted(set(values) - set(SPECS_BY_NAME))
    if unknown:
        problems.append(f'unknown gain(s) {unknown!r}; known: {", ".join(SPECS_BY_NAME)}')
    checked: dict[str, Any] = {}  # (name -> its kind of value: the Gains fields')
    for spec in GAIN_SPECS:
        value = _coerce(spec, values.get(spec.name, spec.default), problems)
        if value is None:
            continue
        elements = value if isinstance(value, tuple) else (value,)
        if not all(math.isfinite(x) for x in elements):
            what = 'a finite number' if not spec.is_vector else 'finite numbers'
            problems.append(f'{spec.name}={value!r}: must be {what} ({spec.rule})')
            continue
        if not all(spec.check(x) for x in elements):
            reason = f'{spec.name}={value!r} violates {spec.rule}'
            problems.append(reason + (f': {spec.why}' if spec.why else ''))
            continue
        checked[spec.name] = value
    if 'delta' in checked and 'beta1' in checked and not _switch_coefficients_finite(
            checked['delta'], checked['beta1']):
        problems.append(f'delta={checked["delta"]!r} with beta1={checked["beta1"]!r} makes the '
                        'switch coefficients delta^(4*beta1-6) of eqs. (10)-(15) overflow; '
                        'use a larger delta')
    if problems:
        raise GainsError(problems)
    return Gains(**checked)


def load_gains_yaml(path: str | Path, node_name: str = 'controller_node') -> Gains:
    """Read the gains from a ROS parameter YAML (``node_name: ros__parameters: {...}``).

    Keys of ``ros__parameters`` that are not gains (the node's other parameters) are ignored;
    missing gains take their defaults.

    Raises:
        GainsError: the file is missing, not such a YAML, or its gains are invalid.
    """
    import yaml

    try:
        document = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as err:
        raise GainsError([f'cannot read gains file {str(path)!r}: {err}']) from err
    try:
        params = document[node_name]['ros__parameters']
    except (TypeError, KeyError) as err:
        raise GainsError([f'{str(path)!r} has no {node_name}.ros__parameters mapping']) from err
    if not isinstance(params, Mapping):
        raise GainsError([f'{str(path)!r}: {node_name}.ros__parameters is not a mapping'])
    try:
        return make_gains({k: v for k, v in params.items() if k in SPECS_BY_NAME})
    except GainsError as err:
        raise GainsError([f'{str(path)!r}: {problem}' for problem in err.problems]) from err


GAIN_NAMES: tuple[str, ...] = tuple(spec.name for spec in GAIN_SPECS)
assert GAIN_NAMES == tuple(f.name for f in fields(Gains)), 'Gains fields must follow GAIN_SPECS'
