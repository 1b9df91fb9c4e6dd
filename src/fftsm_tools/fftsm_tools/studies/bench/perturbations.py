"""The six perturbation types of ``fftsm bench`` (docs/benchmark.md "The perturbations").

Each type sets one key path of the scenario document (the ``plant.actuator``,
``plant.sensor``, ``plant.uncertainty`` and ``plant.disturbance`` sections of
docs/plant.md) from a level fraction ``f`` in [0, 1] (0: none, 1: the documented severe
value) and a run seed. ``f = 0`` gives the same value for every seed, and the deterministic
types ignore the seed, so that :mod:`~fftsm_tools.studies.bench.plan` computes such runs once.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fftsm_tools.errors import ToolsError

Value = Callable[[float, int, Mapping[str, Any]], Any]

#: Severe values (f = 1), with their units; docs/benchmark.md says why each.
SEVERE_POSITION_NOISE = 5.0e-3  # rad: five times the settling tolerance
SEVERE_VELOCITY_NOISE = 5.0e-2  # rad/s: five times the velocity tolerance
SEVERE_DELAY = 0.010  # s: ten steps of the paper's 1 ms
SEVERE_LAG = 0.020  # s: a first-order actuator of 8 Hz bandwidth
SEVERE_SPREAD = 0.9  # each link's mass and inertia within +-90 %
SEVERE_AMPLITUDE = 10.0  # N*m: twenty times the paper's 0.5 N*m
SEVERE_FORCE_IMPULSE = 50.0  # N*s on the arm's tip
PUSH_AT = 0.5  # of the run's duration


@dataclass(frozen=True)
class Perturbation:
    """One perturbation type: the key path it sets and its value at a level."""

    name: str
    path: str  #: the key path of the scenario document it sets (one section or key)
    unit: str  #: of :attr:`axis` (the physical level shown on the robustness curves)
    axis: str  #: what the level is, for an axis label
    severe: float  #: the physical level at f = 1, in :attr:`unit`
    seeded: bool  #: whether its runs differ from seed to seed
    value: Value  #: (f, seed, base document) -> the value set at :attr:`path`
    about: str  #: one line for docs and DIR/bench.md

    def level(self, f: float, doc: Mapping[str, Any]) -> float:
        """The physical level (in :attr:`unit`) of fraction ``f`` on the scenario ``doc``
        (the delay: the whole steps it rounds to, times the step)."""
        if self.name == 'delay':
            return float(_delay(f, 0, doc)) * float(doc['dt'])
        return self.severe * f


def _sensor(f: float, seed: int, _doc: Mapping[str, Any]) -> Any:
    if f == 0.0:
        return {'position_noise': 0.0, 'velocity_noise': 0.0, 'seed': 0}
    return {'position_noise': f * SEVERE_POSITION_NOISE,
            'velocity_noise': f * SEVERE_VELOCITY_NOISE, 'seed': seed}


def _delay(f: float, _seed: int, doc: Mapping[str, Any]) -> Any:
    return int(round(f * SEVERE_DELAY / float(doc['dt'])))


def _lag(f: float, _seed: int, _doc: Mapping[str, Any]) -> Any:
    return f * SEVERE_LAG


def _model(f: float, seed: int, _doc: Mapping[str, Any]) -> Any:
    if f == 0.0:
        return {'mass_spread': 0.0, 'inertia_spread': 0.0, 'seed': 0}
    return {'mass_spread': f * SEVERE_SPREAD, 'inertia_spread': f * SEVERE_SPREAD,
            'seed': seed}


def _disturbance(f: float, _seed: int, doc: Mapping[str, Any]) -> Any:
    """The base's sinusoid (its omega and phase step) at amplitude ``f * severe``; any
    other base disturbance is replaced by the paper's form ``omega = 1 rad/s``,
    ``phase_step = 1 rad``. The base's pushes, if any, are kept."""
    base = dict(doc['plant'].get('disturbance') or {})
    sinusoid = base.get('type') == 'sinusoid'
    section: dict[str, Any] = {
        'type': 'sinusoid', 'amplitude': f * SEVERE_AMPLITUDE,
        'omega': float(base.get('omega', 1.0)) if sinusoid else 1.0,
        'phase_step': float(base.get('phase_step', 1.0)) if sinusoid else 1.0}
    if base.get('pushes'):
        section['pushes'] = base['pushes']
    return section


def _unit(rng: np.random.Generator) -> list[float]:
    v = rng.standard_normal(3)
    return [float(x) for x in v / np.linalg.norm(v)]


def _pushes(f: float, seed: int, doc: Mapping[str, Any]) -> Any:
    """One push on the arm's tip (the body of the last controlled joint) at half the run: a
    force impulse ``f * 50 N*s`` in a direction drawn from the seed (the same direction at
    every level of a seed)."""
    if f == 0.0:
        return []
    rng = np.random.default_rng([seed, zlib.crc32(b'pushes')])
    force = [f * SEVERE_FORCE_IMPULSE * x for x in _unit(rng)]
    return [{'time': PUSH_AT * float(doc['duration']), 'link': 'tip', 'impulse': force}]


PERTURBATIONS: dict[str, Perturbation] = {p.name: p for p in (
    Perturbation('sensor_noise', 'plant.sensor', 'rad', 'position noise std',
                 SEVERE_POSITION_NOISE, True, _sensor,
                 'Gaussian noise on measured q (and on qdot, ten times the rad value in '
                 'rad/s)'),
    Perturbation('delay', 'plant.actuator.delay_steps', 's', 'transport delay',
                 SEVERE_DELAY, False, _delay,
                 'transport delay of the applied torque, whole steps'),
    Perturbation('lag', 'plant.actuator.lag_s', 's', 'actuator time constant', SEVERE_LAG,
                 False, _lag, 'first-order lag of the applied torque'),
    Perturbation('model_error', 'plant.uncertainty.random', '-', 'mass and inertia spread',
                 SEVERE_SPREAD, True, _model,
                 "each link's mass and inertia factor drawn in [1 - spread, 1 + spread], "
                 "times the scenario's scales"),
    Perturbation('disturbance', 'plant.disturbance', 'N*m', 'disturbance amplitude',
                 SEVERE_AMPLITUDE, False, _disturbance,
                 'sinusoidal joint torque disturbance d_i = A sin(omega t + i phase_step)'),
    Perturbation('pushes', 'plant.disturbance.pushes', 'N*s', "force impulse on the arm's tip",
                 SEVERE_FORCE_IMPULSE, True, _pushes,
                 "one push on the arm's tip (the last controlled joint's body) at half the "
                 'run, a seeded direction'),
)}


def fractions(levels: int) -> list[float]:
    """The level fractions ``0, 1/(levels-1), ..., 1`` (``levels`` >= 2)."""
    if levels < 2:
        raise ToolsError(f'--levels: expected an integer >= 2 (none and severe), got {levels!r}')
    return [float(x) for x in np.linspace(0.0, 1.0, levels)]


def run_seed(bench_seed: int, perturbation: str, index: int) -> int:
    """The seed of a perturbation's ``index``-th seed column: drawn from the bench seed and
    the perturbation's name (the same seeds at every level and for every law: common random
    numbers, so curves differ by the law and the level, not by the draws)."""
    rng = np.random.default_rng([bench_seed, zlib.crc32(perturbation.encode('utf-8')), index])
    return int(rng.integers(0, 2**31 - 1))


def parse_names(text: str | None) -> list[str]:
    """``--perturbations`` (a comma list; None: all six, in their order)."""
    if text is None:
        return list(PERTURBATIONS)
    names = [x.strip() for x in text.split(',') if x.strip()]
    unknown = [x for x in names if x not in PERTURBATIONS]
    if not names or unknown:
        raise ToolsError(f'--perturbations {text!r}: unknown {unknown or "(empty)"}; known: '
                         f'{", ".join(PERTURBATIONS)}')
    if len(set(names)) != len(names):
        raise ToolsError(f'--perturbations {text!r}: a name is given twice')
    return names
