"""Joint disturbance torques d(t), N*m: deterministic functions of the simulation time.

Each model is called once per plant step, ``d = model(t)`` or ``model(t, out=buffer)``; with
``out`` the call allocates nothing. The paper scenario (docs/design.md) is ``Sinusoid()``:

.. math:: d_i(t) = 0.5 \\sin(t + i), \\quad i = 0, \\dots, 6.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.contract import N_JOINTS
from fftsm_msgs_py.jit import kernel
from fftsm_sim._parsing import as_float, as_int, as_mapping, as_vector, check_keys
from fftsm_sim.errors import SimError

_TYPE_KEYS: dict[str, tuple[str, ...]] = {
    'none': ('type',),
    'sinusoid': ('type', 'amplitude', 'omega', 'phase_step'),
    'constant': ('type', 'values'),
    'noise': ('type', 'std', 'cutoff_hz', 'seed', 'n_components'),
    'sum': ('type', 'terms'),
}


@kernel
def _sinusoid(phases: NDArray[np.float64], omega_t: float, amplitude: float,
              out: NDArray[np.float64]) -> None:
    """``out_i = amplitude sin(omega t + phase_i)`` (:class:`Sinusoid`), compiled."""
    for i in range(out.shape[0]):
        out[i] = math.sin(phases[i] + omega_t) * amplitude


class Disturbance(ABC):
    """A joint disturbance torque model d(t) (N*m, one entry per joint: ``n`` of them)."""

    n: int

    @abstractmethod
    def _evaluate(self, t: float, out: NDArray[np.float64]) -> None:
        """Write d(t) into ``out`` (shape (n,)); ``t`` is finite."""

    def __call__(self, t: float, out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Return d(t), N*m, shape (n,), for the simulation time ``t`` (s).

        With ``out`` (a float64 array of shape (n,)) the result is written there and returned.

        Raises:
            SimError: if ``t`` is not finite or ``out`` has the wrong shape.
        """
        if not math.isfinite(t):
            raise SimError(f'disturbance time t must be finite, got {t!r}')
        if out is None:
            out = np.empty(self.n, dtype=np.float64)
        elif out.shape != (self.n,) or out.dtype != np.float64:
            raise SimError(
                f'disturbance out must be a float64 array of shape ({self.n},), '
                f'got {out.dtype} {out.shape!r}'
            )
        self._evaluate(float(t), out)
        return out


@dataclass(frozen=True)
class Zero(Disturbance):
    """No disturbance: d(t) = 0."""

    n: int = N_JOINTS

    def _evaluate(self, t: float, out: NDArray[np.float64]) -> None:
        out.fill(0.0)


@dataclass(frozen=True)
class Sinusoid(Disturbance):
    """d_i(t) = amplitude * sin(omega * t + phase_step * i), i = 0..n-1.

    Attributes:
        amplitude: N*m (>= 0).
        omega: angular frequency, rad/s.
        phase_step: phase added per joint index, rad.
    """

    amplitude: float = 0.5
    omega: float = 1.0
    phase_step: float = 1.0
    n: int = N_JOINTS
    _phases: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'amplitude',
                           as_float(self.amplitude, 'Sinusoid.amplitude', minimum=0.0))
        object.__setattr__(self, 'omega', as_float(self.omega, 'Sinusoid.omega'))
        object.__setattr__(self, 'phase_step', as_float(self.phase_step, 'Sinusoid.phase_step'))
        object.__setattr__(self, 'n', as_int(self.n, 'Sinusoid.n', minimum=1))
        object.__setattr__(self, '_phases', self.phase_step * np.arange(self.n, dtype=float))

    def _evaluate(self, t: float, out: NDArray[np.float64]) -> None:
        _sinusoid(self._phases, self.omega * t, self.amplitude, out)


@dataclass(frozen=True)
class Constant(Disturbance):
    """d(t) = values (N*m), a constant vector of n entries (``n`` defaults to its length)."""

    values: tuple[float, ...]
    n: int = -1
    _values: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.n == -1:
            object.__setattr__(self, 'n', len(tuple(self.values)))
        vector = as_vector(self.values, 'Constant.values', self.n)
        object.__setattr__(self, 'values', tuple(float(v) for v in vector))
        object.__setattr__(self, '_values', vector)

    def _evaluate(self, t: float, out: NDArray[np.float64]) -> None:
        out[:] = self._values


@dataclass(frozen=True)
class BandLimitedNoise(Disturbance):
    """Seeded band-limited noise: per joint, a sum of ``n_components`` random sinusoids.

    .. math:: d_i(t) = A \\sum_k \\sin(2 \\pi f_{ik} t + \\phi_{ik}), \\quad
              A = \\mathrm{std} \\sqrt{2 / n_\\mathrm{components}}

    with f_ik uniform in (0, cutoff_hz) Hz and phi_ik uniform in [0, 2*pi), both drawn once from
    ``np.random.default_rng(seed)``. It is a deterministic function of t whose long-run RMS per
    joint is ``std`` and whose spectrum lies below ``cutoff_hz``.

    Attributes:
        std: RMS value per joint, N*m (>= 0).
        cutoff_hz: highest frequency, Hz (> 0).
        seed: seed of the frequencies and phases (>= 0).
        n_components: sinusoids per joint (>= 1).
    """

    std: float
    cutoff_hz: float
    seed: int = 0
    n_components: int = 32
    n: int = N_JOINTS
    _omegas: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _phases: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _work: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'std', as_float(self.std, 'BandLimitedNoise.std', minimum=0.0))
        object.__setattr__(self, 'cutoff_hz', as_float(
            self.cutoff_hz, 'BandLimitedNoise.cutoff_hz', strictly_positive=True))
        object.__setattr__(self, 'seed', as_int(self.seed, 'BandLimitedNoise.seed', minimum=0))
        object.__setattr__(self, 'n_components', as_int(
            self.n_components, 'BandLimitedNoise.n_components', minimum=1))
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, 'n', as_int(self.n, 'BandLimitedNoise.n', minimum=1))
        shape = (self.n, self.n_components)
        omegas = 2.0 * np.pi * rng.uniform(0.0, self.cutoff_hz, size=shape)  # rad/s
        phases = rng.uniform(0.0, 2.0 * np.pi, size=shape)  # rad
        object.__setattr__(self, '_omegas', omegas)
        object.__setattr__(self, '_phases', phases)
        object.__setattr__(self, '_work', np.empty(shape))

    def _evaluate(self, t: float, out: NDArray[np.float64]) -> None:
        # Not re-entrant: the (n, n_components) work buffer is shared by all calls.
        work = self._work
        np.multiply(self._omegas, t, out=work)
        work += self._phases
        np.sin(work, out=work)
        work.sum(axis=1, out=out)
        out *= self.std * math.sqrt(2.0 / self.n_components)


@dataclass(frozen=True)
class Sum(Disturbance):
    """d(t) = sum of the terms' d(t)."""

    terms: tuple[Disturbance, ...]
    n: int = N_JOINTS
    _work: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        terms = tuple(self.terms)
        for i, term in enumerate(terms):
            if not isinstance(term, Disturbance):
                raise SimError(f'Sum.terms[{i}]: expected a Disturbance, got {term!r}')
            if term.n != self.n:
                raise SimError(f'Sum.terms[{i}]: {term.n} joints, the sum has {self.n}')
        object.__setattr__(self, 'terms', terms)
        object.__setattr__(self, '_work', np.empty(self.n))

    def _evaluate(self, t: float, out: NDArray[np.float64]) -> None:
        out.fill(0.0)
        for term in self.terms:
            term._evaluate(t, self._work)
            out += self._work


def parse_disturbance(mapping: Mapping[str, object] | None,
                      path: str = 'disturbance', n: int = N_JOINTS) -> Disturbance:
    """Build a :class:`Disturbance` from a configuration mapping (e.g. a YAML section).

    ``None`` means no disturbance (:class:`Zero`). Forms (omitted keys take the defaults)::

        {type: none}
        {type: sinusoid, amplitude: 0.5, omega: 1.0, phase_step: 1.0}
        {type: constant, values: [n numbers]}
        {type: noise, std: 0.5, cutoff_hz: 5.0, seed: 0, n_components: 32}
        {type: sum, terms: [mapping, ...]}

    Raises:
        SimError: on a missing or unknown type, an unknown key or a bad value, naming its key
            path under ``path``.
    """
    if mapping is None:
        return Zero(n)
    section = as_mapping(mapping, path)
    kind = section.get('type')
    if kind not in _TYPE_KEYS:
        raise SimError(
            f'{path}.type: expected one of {sorted(_TYPE_KEYS)!r}, got {kind!r}'
        )
    check_keys(section, _TYPE_KEYS[kind], path)
    if kind == 'none':
        return Zero(n)
    if kind == 'sinusoid':
        return Sinusoid(
            amplitude=as_float(section.get('amplitude', 0.5), f'{path}.amplitude', minimum=0.0),
            omega=as_float(section.get('omega', 1.0), f'{path}.omega'),
            phase_step=as_float(section.get('phase_step', 1.0), f'{path}.phase_step'),
            n=n,
        )
    if kind == 'constant':
        if 'values' not in section:
            raise SimError(f'{path}.values: required key missing ({n} torques, N*m)')
        values = as_vector(section['values'], f'{path}.values', n)
        return Constant(values=tuple(float(v) for v in values), n=n)
    if kind == 'noise':
        for key in ('std', 'cutoff_hz'):
            if key not in section:
                raise SimError(f'{path}.{key}: required key missing for type noise')
        return BandLimitedNoise(
            std=as_float(section['std'], f'{path}.std', minimum=0.0),
            cutoff_hz=as_float(section['cutoff_hz'], f'{path}.cutoff_hz',
                               strictly_positive=True),
            seed=as_int(section.get('seed', 0), f'{path}.seed', minimum=0),
            n_components=as_int(section.get('n_components', 32), f'{path}.n_components',
                                minimum=1),
            n=n,
        )
    terms = section.get('terms')
    if isinstance(terms, (str, bytes)) or not isinstance(terms, Sequence):
        raise SimError(f'{path}.terms: expected a list of disturbance mappings, got {terms!r}')
    return Sum(terms=tuple(
        parse_disturbance(as_mapping(term, f'{path}.terms[{i}]'), f'{path}.terms[{i}]', n)
        for i, term in enumerate(terms)
    ), n=n)
