"""The controller's managed lifecycle, ROS-free: which transition it may take, what a joint
state does in each state, when a zero-torque command is due (docs/interfaces.md, Lifecycle).

:class:`ControllerLifecycle` holds every lifecycle decision of the controller node, as
``fftsm_sim.stepping.StepProtocol`` holds the simulator's stepping decisions; the node wires it
to ``rclpy.lifecycle`` and does what it says:

- :meth:`~ControllerLifecycle.begin` / :meth:`~ControllerLifecycle.finish`: a transition of
  the standard state machine (configure, activate, deactivate, cleanup, shutdown); ``begin``
  says whether one zero-torque command is due first (the node was commanding).
  :meth:`~ControllerLifecycle.run` takes a transition whole with the node's work in it: a
  refusal (``FftsmControllerError``) leaves the state as it was, any other error is a defect
  that goes to error processing.
- :meth:`~ControllerLifecycle.on_state`: a joint state measured at ``t``: no command
  (unconfigured, inactive), a command, or, for the first state measured since an activation,
  a restart of the law from that state (bumpless: ``ControllerCore.reset``, so ``dt = 0`` and
  the adaptive estimates from ``c_hat0``) and then a command. A lockstep simulator re-sends
  the state it waits for; a re-send of the state the inactive node last saw was measured
  before the activation and gets no command (the simulator may be giving that step up at that
  moment, and an answer to it would be applied to the next: the run would depend on timing).
- :meth:`~ControllerLifecycle.fail` / :meth:`~ControllerLifecycle.error_processed`: an error
  in a callback outside a transition leaves the current state through the transition that
  reports it (deactivate from active, cleanup from inactive, configure from unconfigured),
  whose callback answers ERROR: error processing releases everything and ends unconfigured.
- :meth:`~ControllerLifecycle.autostart`: with ``autostart`` the node configures and
  activates itself, as soon as it has a robot description it can build the model from.
"""

from __future__ import annotations

import enum
from collections.abc import Callable

from fftsm_controller.errors import FftsmControllerError


class Phase(enum.Enum):
    """The primary states of the standard lifecycle (``lifecycle_msgs/State``)."""

    UNCONFIGURED = 'unconfigured'
    INACTIVE = 'inactive'
    ACTIVE = 'active'
    FINALIZED = 'finalized'


class StateAction(enum.Enum):
    """What the node does with a joint state."""

    NOT_READY = 'not_ready'  #: no model (unconfigured): counted, no command
    INACTIVE = 'inactive'  #: configured but not active: counted, no command
    #: active, but a repeat of the state last seen before the activation: counted, no command
    STALE = 'stale'
    RESTART = 'restart'  #: reset the law (ControllerCore.reset) at this state, then command
    COMMAND = 'command'  #: step the law and command


class Outcome(enum.Enum):
    """How a transition the node ran ended (:meth:`ControllerLifecycle.run`)."""

    SUCCESS = 'success'  #: its goal state is the current one
    REFUSED = 'refused'  #: refused with a reason: the state is as it was
    ERROR = 'error'  #: a defect, or an error being processed: to error processing


#: Transition label -> (the states it leaves, the state it reaches).
TRANSITIONS: dict[str, tuple[frozenset[Phase], Phase]] = {
    'configure': (frozenset({Phase.UNCONFIGURED}), Phase.INACTIVE),
    'activate': (frozenset({Phase.INACTIVE}), Phase.ACTIVE),
    'deactivate': (frozenset({Phase.ACTIVE}), Phase.INACTIVE),
    'cleanup': (frozenset({Phase.INACTIVE}), Phase.UNCONFIGURED),
    'shutdown': (frozenset({Phase.UNCONFIGURED, Phase.INACTIVE, Phase.ACTIVE}),
                 Phase.FINALIZED),
}

#: The transition through which an error from each primary state is reported.
_ERROR_TRANSITION = {Phase.ACTIVE: 'deactivate', Phase.INACTIVE: 'cleanup',
                     Phase.UNCONFIGURED: 'configure'}


class ControllerLifecycle:
    """The lifecycle state of one controller and the rules between its states.

    Args:
        autostart: configure and activate once, as soon as a model source is there.
    """

    def __init__(self, autostart: bool) -> None:
        self.phase = Phase.UNCONFIGURED
        self.autostart_pending = autostart
        self.activations = 0  #: successful activations so far
        #: The time (s) of the state the law last restarted from; None before the first.
        self.restart_time: float | None = None
        #: The reason of the error being processed ('' when none is).
        self.error = ''
        self._restart_due = False
        self._seen: float | None = None  # the time (s) of the newest state before activating

    @property
    def configured(self) -> bool:
        """A model and a law exist (inactive or active)."""
        return self.phase in (Phase.INACTIVE, Phase.ACTIVE)

    def autostart(self, model_source: bool) -> bool:
        """Whether to configure and activate now. ``model_source``: a robot description (file
        or topic) is there to build from. The autostart is pending until a configure succeeds
        (a refused one waits for the next description, as the node always has)."""
        return self.autostart_pending and model_source and self.phase is Phase.UNCONFIGURED

    def begin(self, transition: str) -> bool:
        """Check that ``transition`` may leave the current state; True when one zero-torque
        command is due before anything else (the node was commanding and stops).

        Raises:
            FftsmControllerError: an unknown transition, or one the current state has not.
        """
        if transition not in TRANSITIONS:
            raise FftsmControllerError(f'unknown transition {transition!r}; expected one of '
                                       f'{sorted(TRANSITIONS)}')
        sources, _ = TRANSITIONS[transition]
        if self.phase not in sources:
            raise FftsmControllerError(f'no transition {transition!r} from '
                                       f'{self.phase.value!r}')
        return self.phase is Phase.ACTIVE

    def finish(self, transition: str) -> None:
        """``transition`` succeeded: its goal state is the current one. After an activation
        the next state restarts the law."""
        self.begin(transition)  # (the same check: a finish without its begin is a defect)
        self.phase = TRANSITIONS[transition][1]
        self.autostart_pending = self.autostart_pending and self.phase is Phase.UNCONFIGURED
        if transition == 'activate':
            self.activations += 1
            self._restart_due = True

    def run(self, transition: str, work: Callable[[], None], zero: Callable[[], None]
            ) -> tuple[Outcome, str]:
        """``transition`` with the node's ``work`` in it: :meth:`begin` (``zero()`` first when
        a zero-torque command is due), ``work()``, :meth:`finish`. The outcome and its reason:
        refused (an ``FftsmControllerError`` of any of them: the state is as it was), error
        (any other exception, now :attr:`error`; '' when an error was already being
        processed: the transition reports it), or success ('').
        """
        if self.error:
            return Outcome.ERROR, ''  # (the transition reports an error from a callback)
        try:
            if self.begin(transition):
                zero()
            work()
            self.finish(transition)
        except FftsmControllerError as err:
            return Outcome.REFUSED, str(err)
        except Exception as err:  # a defect: error processing releases everything
            self.error = f'{transition} failed ({type(err).__name__}: {err})'
            return Outcome.ERROR, self.error
        return Outcome.SUCCESS, ''

    def on_state(self, t: float) -> StateAction:
        """What to do with a valid joint state measured at ``t`` (s)."""
        if not self.configured:
            return StateAction.NOT_READY
        if self.phase is Phase.INACTIVE:
            self._seen = t
            return StateAction.INACTIVE
        if self._restart_due:
            if t == self._seen:  # (a re-send repeats its state's time exactly)
                return StateAction.STALE
            self._restart_due = False
            self.restart_time = t
            return StateAction.RESTART
        return StateAction.COMMAND

    def fail(self, reason: str) -> str | None:
        """An error outside a transition: the transition that reports it from the current
        state (its callback then answers ERROR), or None when there is none (finalized) or an
        error is already being processed."""
        if self.error or self.phase is Phase.FINALIZED:
            return None
        self.error = reason
        return _ERROR_TRANSITION[self.phase]

    def error_processed(self) -> bool:
        """Error processing released everything: unconfigured, no error pending. True when
        one zero-torque command is due (the node was commanding)."""
        was_active = self.phase is Phase.ACTIVE
        self.phase = Phase.UNCONFIGURED
        self.error = ''
        self._restart_due = False
        return was_active
