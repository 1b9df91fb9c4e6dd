"""The tools' calls into a running stack when an answer does not come
(live.local_node.await_answer, LifecycleClient.change): requests that may be repeated are
sent again, a transition only after the node's state shows that it has not been taken. Fakes
stand for the executor and the services, and their clock is the real one: the waits are the
ones the tools use."""

from __future__ import annotations

import time
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import pytest

from fftsm_tools.errors import ToolsError
from fftsm_tools.live import local_node as ros_local
from fftsm_tools.live.lifecycle import GOAL_STATES, LifecycleClient
from fftsm_tools.live.local_node import NO_ANSWER, await_answer


class FakeFuture:
    def __init__(self) -> None:
        self._result: Any = None
        self._done = False

    def done(self) -> bool:
        return self._done

    def result(self) -> Any:
        return self._result

    def set_result(self, value: Any) -> None:
        self._result, self._done = value, True


class FakeExecutor:
    """Runs what is due at each spin (the answers a server sends), then sleeps the slice."""

    def __init__(self) -> None:
        self.due: list[tuple[float, Callable[[], None]]] = []

    def later(self, delay: float, action: Callable[[], None]) -> None:
        self.due.append((time.monotonic() + delay, action))

    def spin_once(self, timeout_sec: float) -> None:
        now = time.monotonic()
        ready = [a for t, a in self.due if t <= now]
        self.due = [(t, a) for t, a in self.due if t > now]
        for action in ready:
            action()
        time.sleep(max(0.0, min(timeout_sec, 0.01)))


@pytest.fixture(autouse=True)
def _short_silences(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ros_local, 'RESEND_AFTER_S', 0.1)


def test_a_request_that_goes_unanswered_is_sent_again_and_the_copy_answers() -> None:
    executor = FakeExecutor()
    sent: list[FakeFuture] = []

    def send() -> FakeFuture:  # the first request is lost; later copies are answered
        sent.append(FakeFuture())
        if len(sent) > 1:
            future = sent[-1]
            executor.later(0.02, lambda: future.set_result(f'answer to copy {len(sent)}'))
        return sent[-1]

    assert await_answer(executor, send, time.monotonic() + 5.0) == 'answer to copy 2'
    assert len(sent) == 2


def test_a_late_answer_to_the_first_request_still_counts() -> None:
    executor = FakeExecutor()
    sent: list[FakeFuture] = []

    def send() -> FakeFuture:
        sent.append(FakeFuture())
        if len(sent) == 1:  # answered after the first silence (0.1 s), before the second
            first = sent[0]
            executor.later(0.15, lambda: first.set_result('first'))
        return sent[-1]

    assert await_answer(executor, send, time.monotonic() + 5.0) == 'first'
    assert len(sent) == 2  # one copy had gone out meanwhile


def test_the_silences_double_and_nothing_comes_back_after_the_deadline() -> None:
    executor = FakeExecutor()
    times: list[float] = []

    def send() -> FakeFuture:
        times.append(time.monotonic())
        return FakeFuture()

    start = time.monotonic()
    assert await_answer(executor, send, start + 1.0) is NO_ANSWER
    assert time.monotonic() >= start + 1.0
    # Sent at 0, 0.1, 0.3 and 0.7 s; a loaded machine can only make the silences longer.
    gaps = [b - a for a, b in zip(times[:-1], times[1:], strict=True)]
    assert 2 <= len(times) <= 4
    assert all(gap >= 0.1 * 2 ** i - 1e-3 for i, gap in enumerate(gaps)), gaps


class FakeLifecycleNode:
    """A managed node's three services; ``lose`` drops the replies to that many change
    requests after acting on them (the reply lost, the transition taken)."""

    def __init__(self, executor: FakeExecutor, state: str, lose: int = 0,
                 ignore: int = 0) -> None:
        self.executor, self.state, self.lose, self.ignore = executor, state, lose, ignore
        self.changes = 0

    def client(self, srv_type: Any, name: str) -> Any:
        kind = name.rsplit('/', 1)[1]
        return SimpleNamespace(srv_name=name, service_is_ready=lambda: True,
                               call_async=lambda request: self._serve(kind, request))

    def _serve(self, kind: str, request: Any) -> FakeFuture:
        future = FakeFuture()
        if kind == 'get_state':
            answer: Any = SimpleNamespace(current_state=SimpleNamespace(label=self.state, id=0))
        elif kind == 'get_available_transitions':
            labels = [t for t, (src, _) in _TABLE.items() if src == self.state]
            answer = SimpleNamespace(available_transitions=[
                SimpleNamespace(transition=SimpleNamespace(label=t)) for t in labels])
        else:
            if self.ignore:  # the request never reached the node
                self.ignore -= 1
                return future
            self.changes += 1
            src, dst = _TABLE[request.transition.label]
            ok = self.state == src
            if ok:
                self.state = dst
            if self.lose:
                self.lose -= 1
                return future
            answer = SimpleNamespace(success=ok)
        self.executor.later(0.01, lambda: future.set_result(answer))
        return future


_TABLE = {'configure': ('unconfigured', 'inactive'), 'activate': ('inactive', 'active'),
          'deactivate': ('active', 'inactive'), 'cleanup': ('inactive', 'unconfigured'),
          'shutdown': ('inactive', 'finalized')}


def _client(node: FakeLifecycleNode) -> LifecycleClient:
    local = SimpleNamespace(create_client=node.client)
    return LifecycleClient(local, node.executor, '/controller_node')


def test_the_goal_states_are_those_of_the_transition_table() -> None:
    assert GOAL_STATES == {t: dst for t, (_, dst) in _TABLE.items()}


def test_a_transition_whose_reply_is_lost_is_not_taken_twice_and_counts_as_done() -> None:
    node = FakeLifecycleNode(FakeExecutor(), 'active', lose=1)
    assert _client(node).change('deactivate', time.monotonic() + 5.0) is True
    assert node.changes == 1 and node.state == 'inactive'


def test_a_transition_that_never_reached_the_node_is_sent_again() -> None:
    node = FakeLifecycleNode(FakeExecutor(), 'inactive', ignore=1)
    assert _client(node).change('activate', time.monotonic() + 5.0) is True
    assert node.changes == 1 and node.state == 'active'


def _change_service(call_async: Callable[[Any], Any]) -> Any:
    return SimpleNamespace(srv_name='/controller_node/change_state',
                           service_is_ready=lambda: True, call_async=call_async)


def _answered(executor: FakeExecutor, answer: Any, delay: float = 0.01) -> FakeFuture:
    future = FakeFuture()
    executor.later(delay, lambda: future.set_result(answer))
    return future


def test_a_refused_copy_after_the_first_was_taken_is_still_a_success() -> None:
    # The first request reaches the node late, after its silence: the state then still says
    # inactive, so a copy goes out. The node takes the first (its answer lost) as the copy
    # goes out, and refuses the copy, whose answer is the one that comes back. (The node
    # takes the first when the copy is sent, not at a fixed time: on a loaded machine a
    # silence can come late, and the state would then already say active.)
    executor = FakeExecutor()
    node = FakeLifecycleNode(executor, 'inactive')
    client = _client(node)
    sent: list[Any] = []

    def late_first(request: Any) -> Any:
        sent.append(request)
        if len(sent) == 1:
            return FakeFuture()
        node.state = 'active'
        return _answered(executor, SimpleNamespace(success=False))

    client._change = _change_service(late_first)
    assert client.change('activate', time.monotonic() + 5.0) is True
    assert node.state == 'active' and len(sent) == 2


def test_a_transition_the_node_refuses_is_a_failure_and_silence_is_an_error() -> None:
    node = FakeLifecycleNode(FakeExecutor(), 'unconfigured')
    client = _client(node)
    client._change = _change_service(  # configure refused (no model): success False
        lambda request: _answered(node.executor, SimpleNamespace(success=False)))
    assert client.change('configure', time.monotonic() + 5.0) is False
    sent: list[Any] = []
    client._change = _change_service(lambda request: sent.append(request) or FakeFuture())
    with pytest.raises(ToolsError, match='did not answer /controller_node/change_state'):
        client.change('configure', time.monotonic() + 0.5)
    assert 2 <= len(sent) <= 3  # sent, then again at each silence (0.1, 0.3 s) the state left
    # unchanged


class FakeParameterClient:
    """Keeps each list_parameters callback; answers get_parameters at once."""

    def __init__(self) -> None:
        self.listings: list[Callable[[Any], None]] = []

    def services_are_ready(self) -> bool:
        return True

    def list_parameters(self, callback: Callable[[Any], None]) -> None:
        self.listings.append(callback)

    def get_parameters(self, names: list[str], callback: Callable[[Any], None]) -> None:
        from rcl_interfaces.msg import ParameterValue

        future = FakeFuture()
        future.set_result(SimpleNamespace(values=[
            ParameterValue(type=3, double_value=float(i)) for i, _ in enumerate(names)]))
        callback(_Finished(future))


class _Finished:
    """An rclpy future as a done-callback sees it."""

    def __init__(self, future: FakeFuture) -> None:
        self._future = future

    def exception(self) -> None:
        return None

    def result(self) -> Any:
        return self._future.result()


def _listing(names: list[str]) -> _Finished:
    future = FakeFuture()
    future.set_result(SimpleNamespace(result=SimpleNamespace(names=names)))
    return _Finished(future)


def test_the_recorder_asks_a_node_for_its_parameters_again_until_one_answer_comes() -> None:
    from fftsm_tools.recording.recorder import Recorder

    recorder = Recorder.__new__(Recorder)  # the asking alone: no node, no bag
    client = FakeParameterClient()
    recorder._parameters = {'controller_node': 'not seen by the recorder'}
    recorder._parameter_clients = {'controller_node': client}
    recorder._ask_again = {}
    recorder._scenario_known = True
    recorder.get_node_names_and_namespaces = lambda: [('controller_node', '/')]
    recorder._ask_parameters()
    recorder._ask_parameters()
    assert len(client.listings) == 1  # not again before the silence
    time.sleep(0.12)
    recorder._ask_parameters()
    assert len(client.listings) == 2
    time.sleep(0.12)
    recorder._ask_parameters()
    assert len(client.listings) == 2  # the second wait is twice the first
    time.sleep(0.1)
    recorder._ask_parameters()
    assert len(client.listings) == 3
    assert recorder._parameters['controller_node'] == 'asked, no answer before the bag was closed'
    client.listings[1](_listing(['a', 'b']))  # a copy answers
    assert recorder._parameters['controller_node'] == {'a': 0.0, 'b': 1.0}
    client.listings[0](_listing(['c']))  # the first answers late: the answer stands
    assert recorder._parameters['controller_node'] == {'a': 0.0, 'b': 1.0}
    time.sleep(0.5)
    recorder._ask_parameters()
    assert len(client.listings) == 3  # answered: never asked again
