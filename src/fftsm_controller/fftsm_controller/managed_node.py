"""The rclpy side of the controller's managed lifecycle (docs/interfaces.md, Lifecycle).

As ros2_control's ``controller_interface::ControllerInterface`` holds the lifecycle node of
every controller, :class:`ManagedNode` holds the lifecycle plumbing of the controller node, and
the node gives the work of each transition (``_configure``, ``_activate``, ``_deactivate``,
``_release``, ``_send_zero``). Every decision is
:class:`~fftsm_controller.lifecycle.ControllerLifecycle`'s: a transition callback runs
``ControllerLifecycle.run`` with the node's work and answers rclpy with its outcome (a refusal:
FAILURE, the state as it was, the reason logged and kept for /diagnostics; a defect: ERROR, to
error processing, which sends one zero-torque command if the node was commanding, releases
everything and ends unconfigured). A callback wrapped by :meth:`ManagedNode._guarded` sends its
unexpected errors to error processing, through the transition that reports them from the
current state. With ``autostart`` the node configures and activates itself
(:meth:`ManagedNode._autostart`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ParamSpec

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from fftsm_controller.lifecycle import ControllerLifecycle, Outcome

_SUCCESS, _FAILURE, _ERROR = (TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE,
                              TransitionCallbackReturn.ERROR)
_P = ParamSpec('_P')


class ManagedNode(LifecycleNode):  # type: ignore[misc]  # (rclpy is read as Any: pyproject)
    """A lifecycle node whose transitions :attr:`_lifecycle` decides (set by the subclass
    before any transition)."""

    _lifecycle: ControllerLifecycle

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._refusal = ''  # why the last configure was refused
        self._autostarting = False

    def destroy_node(self) -> None:
        """rclpy's ``destroy_node``, then the lifecycle state machine's.

        rclpy 7.1.6's ``LifecycleNode`` leaves its state machine (the lifecycle services and
        the transition publisher) to the garbage collector, and the state machine holds the
        rcl node, so the node and its DDS participant outlived ``destroy_node``. The node's
        objects form reference cycles that ``gc.freeze`` (at configure) puts out of the
        collector's reach, so the participant's threads were still receiving while the
        process exited and its libraries' static objects were freed: glibc then found its
        heap corrupted now and again (docs/testing.md, "Heap corruption at the
        controller's exit")."""
        super().destroy_node()
        machine = getattr(self, '_state_machine', None)  # (rclpy's, private: no public way)
        if machine is not None:
            machine.destroy_when_not_in_use()

    @property
    def refusal(self) -> str:
        """Why the last configure was refused ('' when none was, or the work cleared it)."""
        return self._refusal

    # --- the work of the transitions: the subclass's -----------------------------------------

    def _configure(self) -> None:
        raise NotImplementedError

    def _activate(self) -> None:
        raise NotImplementedError

    def _deactivate(self) -> None:
        raise NotImplementedError

    def _release(self, inputs: bool = False) -> None:
        """Forget what configure made (with ``inputs``: the node's inputs too)."""
        raise NotImplementedError

    def _send_zero(self) -> None:
        """One zero-torque command (the node stops commanding)."""
        raise NotImplementedError

    # --- rclpy's transition callbacks ----------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('configure', self._configure)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('activate', self._activate)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('deactivate', self._deactivate)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('cleanup', self._release)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self._transition('shutdown', lambda: self._release(inputs=True))

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        reason = self._lifecycle.error or 'a transition failed'
        try:
            if self._lifecycle.error_processed():
                self._send_zero()
            self._release()
        except Exception as err:  # (rclpy would swallow it: say it, and finalize)
            self.get_logger().error(f'error processing failed ({type(err).__name__}: {err})')
            return _ERROR
        self.get_logger().error(f'error processing after {reason}: model and law released, '
                                'unconfigured (configure to start again)')
        return _SUCCESS

    def _transition(self, name: str, work: Callable[[], None]) -> TransitionCallbackReturn:
        """One transition (``ControllerLifecycle.run``): a refusal leaves the state as it was
        (a refused configure releases what it made), a defect goes to error processing; both
        are logged with their reason (rclpy would swallow the exception)."""
        outcome, why = self._lifecycle.run(name, work, self._send_zero)
        if outcome is Outcome.REFUSED:
            if name == 'configure':
                self._release()
            self._refusal = why
            if not self._autostarting:
                self.get_logger().error(f'{name} refused, still {self._lifecycle.phase.value}: '
                                        f'{why}')
            return _FAILURE
        if outcome is Outcome.ERROR:
            if why:
                self.get_logger().error(f'{why}: to error processing')
            return _ERROR
        self.get_logger().info(f'{name}: {self._lifecycle.phase.value}')
        return _SUCCESS

    def _autostart(self) -> str:
        """Configure and activate; '' or why configure refused."""
        self._autostarting = True
        try:
            if self.trigger_configure() != _SUCCESS:
                return self._refusal or self._lifecycle.error or 'configure failed'
        finally:
            self._autostarting = False
        if self.trigger_activate() != _SUCCESS:
            return self._lifecycle.error or 'activate failed'
        return ''

    def _guarded(self, callback: Callable[_P, None]) -> Callable[_P, None]:
        """``callback`` whose unexpected errors go to error processing (:meth:`_fail`)."""
        def guarded(*args: _P.args, **kwargs: _P.kwargs) -> None:
            try:
                callback(*args, **kwargs)
            except Exception as err:
                if not self.context.ok():
                    raise  # (the process is stopping: run_node's business)
                self._fail(getattr(callback, '__name__', 'a callback'), err)
        return guarded

    def _fail(self, where: str, err: Exception) -> None:
        reason = f'an error in {where} ({type(err).__name__}: {err})'
        self.get_logger().error(f'{reason}: to error processing')
        transition = self._lifecycle.fail(reason)
        if transition is not None:
            {'deactivate': self.trigger_deactivate, 'cleanup': self.trigger_cleanup,
             'configure': self.trigger_configure}[transition]()
