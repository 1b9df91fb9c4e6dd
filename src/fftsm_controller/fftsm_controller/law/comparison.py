"""Comparison laws for the NFSMS controller, by name: the baselines of ``fftsm compare``
(docs/comparison.md, which derives each surface and says why it is built so), each a one-line
description and a builder ``(gains, n, options)`` in :data:`COMPARISON_LAWS`.

Every law has :class:`~fftsm_controller.law.control.NfsmsController`'s interface (``gains``,
``step(q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt) -> LawOutput``, ``reset()``) and is built
by name (a scenario's ``controller.law``) with
:func:`~fftsm_controller.law.plugins.make_comparison_law`, or
:func:`~fftsm_controller.law.plugins.make_law`, which builds every law:

- surface laws: Remark 2's classic, Ni and Cao fixed-time systems as sliding surfaces
  (:mod:`~fftsm_controller.law.comparison_surfaces`), with the paper's reaching and adaptive
  laws (22)-(24);
- model-based baselines with gains of their own (:mod:`~fftsm_controller.law.baselines`):
  ``linear_boundary_layer`` and ``computed_torque_pd``.

The proposed law without its adaptive term is ``NfsmsController(gains, adaptive=False)``. SI
units (N*m, rad, rad/s, s).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple, TypeAlias

from fftsm_controller.law.baselines import (
    ComputedTorquePdController,
    ComputedTorquePdGains,
    LinearBoundaryLayerController,
    LinearBoundaryLayerGains,
    checked_options,
)
from fftsm_controller.law.comparison_surfaces import (
    PowerSumSurface,
    cao_surface,
    classic_fixed_time_surface,
    ni_surface,
)
from fftsm_controller.law.control import AdaptiveSlidingModeController, NfsmsController
from fftsm_controller.law.gains import Gains

__all__ = ['COMPARISON_LAWS', 'ComparisonLaw']


#: A law built by :data:`COMPARISON_LAWS` (and so by
#: :func:`~fftsm_controller.law.plugins.make_comparison_law`).
ComparisonLaw: TypeAlias = (AdaptiveSlidingModeController | LinearBoundaryLayerController
                 | ComputedTorquePdController)


def _surface_law(surface: Callable[[Gains], PowerSumSurface]
                 ) -> Callable[[Gains, int, Mapping[str, object]], ComparisonLaw]:
    def build(gains: Gains, n: int, options: Mapping[str, object]) -> ComparisonLaw:
        values = checked_options(surface.__name__.removesuffix('_surface'), options,
                                 ('adaptive',))
        return AdaptiveSlidingModeController(gains, surface, n,
                                             adaptive=bool(values.get('adaptive', True)))
    return build


def _no_adaptive(gains: Gains, n: int, options: Mapping[str, object]) -> ComparisonLaw:
    checked_options('nfsms_no_adaptive', options, ())
    return NfsmsController(gains, n, adaptive=False)


def _boundary_layer(gains: Gains, n: int, options: Mapping[str, object]) -> ComparisonLaw:
    return LinearBoundaryLayerController(LinearBoundaryLayerGains().replace(options), n,
                                         gains.k_joint, gains.gamma_joint)


def _computed_torque(gains: Gains, n: int, options: Mapping[str, object]) -> ComparisonLaw:
    return ComputedTorquePdController(ComputedTorquePdGains().replace(options), n,
                                      gains.k_joint)


class _LawEntry(NamedTuple):
    description: str
    build: Callable[[Gains, int, Mapping[str, object]], ComparisonLaw]


#: The comparison laws by name: one-line description and builder ``(gains, n, options)``.
COMPARISON_LAWS: dict[str, _LawEntry] = {
    'nfsms_no_adaptive': _LawEntry('the proposed law without its adaptive term (u_ad = 0)',
                                   _no_adaptive),
    'classic_fixed_time': _LawEntry('classic fixed-time surface (Zuo/Polyakov) with the '
                                    "paper's reaching and adaptive laws",
                                    _surface_law(classic_fixed_time_surface)),
    'ni': _LawEntry("Ni-type fixed-time surface with the paper's reaching and adaptive laws",
                    _surface_law(ni_surface)),
    'cao': _LawEntry("Cao-type fixed-time surface with the paper's reaching and adaptive "
                     'laws', _surface_law(cao_surface)),
    'linear_boundary_layer': _LawEntry('linear surface, saturated switching term (options '
                                       'lam, K, phi; per joint: k_joint, gamma_joint)',
                                       _boundary_layer),
    'computed_torque_pd': _LawEntry('computed torque with PD (options kp, kd, or omega; per '
                                    'joint: k_joint)', _computed_torque),
}
