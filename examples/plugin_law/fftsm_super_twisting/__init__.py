"""An example plug-in law for fftsm: a super-twisting sliding-mode controller.

Copy this directory to start a law of your own (docs/benchmark.md, "Adding your own law
(plug-ins)"). The law is :class:`~fftsm_super_twisting.law.SuperTwistingController`; its gains
record :class:`~fftsm_super_twisting.law.SuperTwistingGains` carries the ranges ``fftsm tune``
searches. Use it by

- ``pip install -e examples/plugin_law``: the ``fftsm.laws`` entry point of pyproject.toml names
  it ``super_twisting`` (``controller.law: super_twisting``, ``--law super_twisting``);
- or with this directory on ``PYTHONPATH``: ``fftsm_super_twisting.law:SuperTwistingController``.

ROS-free: it needs numpy and the ``fftsm_controller.law`` core only.
"""

from fftsm_super_twisting.law import SuperTwistingController, SuperTwistingGains

__all__ = ['SuperTwistingController', 'SuperTwistingGains']
