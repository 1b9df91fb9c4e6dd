"""``fftsm run --foxglove``: the running stack and its parameters over the Foxglove WebSocket
protocol.

A plain WebSocket client (``websockets``) speaks the protocol as the Foxglove app does: it
reads the advertised channels and their schemas, subscribes, and decodes the CDR payloads with
rosbags. The test also checks in the ROS graph that a topic is read only while it is watched.
"""

from __future__ import annotations

import asyncio
import json
import signal
import socket
import struct
import time
from pathlib import Path
from typing import Any

import pytest
from ros_helpers import Spinner, finish, launch, ros_context, wait_for

from fftsm_msgs_py import contract
from fftsm_tools.recording.bag import typestore

pytestmark = pytest.mark.ros
SUBPROTOCOL = 'foxglove.sdk.v1'  # the one foxglove-sdk 0.30 speaks
MESSAGE_DATA = 0x01  # binary opcode of a message on a subscription


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


async def _session(port: int, on_advertised: Any, on_received: Any
                   ) -> tuple[dict[str, Any], dict[int, Any]]:
    import websockets

    deadline = time.monotonic() + 60.0
    while True:  # the launcher starts the server once its own node is up
        try:
            ws = await websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                          open_timeout=5)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.3)
    async with ws:
        channels: dict[str, Any] = {}
        expected = {contract.JOINT_STATES, '/tf', contract.COMMANDS, '/controller_node/e1',
                    contract.ROBOT_DESCRIPTION}
        while not expected <= set(channels):  # (channels come as the graph shows the topics)
            message = await asyncio.wait_for(ws.recv(), timeout=30)
            if isinstance(message, str) and json.loads(message).get('op') == 'advertise':
                channels.update({c['topic']: c for c in json.loads(message)['channels']})
        await asyncio.to_thread(on_advertised)  # (no subscription yet)
        wanted = {1: contract.JOINT_STATES, 2: '/tf'}
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': sid, 'channelId': channels[topic]['id']} for sid, topic in wanted.items()]}))
        store = typestore()
        got: dict[int, Any] = {}
        while len(got) < len(wanted):
            message = await asyncio.wait_for(ws.recv(), timeout=30)
            if isinstance(message, bytes) and message[0] == MESSAGE_DATA:
                sid, _log_time = struct.unpack_from('<IQ', message, 1)
                schema = channels[wanted[sid]]['schemaName']
                got[sid] = store.deserialize_cdr(message[13:], schema)
        await asyncio.to_thread(on_received)  # (still subscribed)
        got[0] = await _parameters(ws)
        return channels, got


async def _reply(ws: Any, op: str, request: str | None = None) -> dict[str, Any]:
    """The next JSON message ``op`` (with the request's ``id``), skipping the data."""
    while True:
        message = await asyncio.wait_for(ws.recv(), timeout=30)
        if isinstance(message, str):
            doc = json.loads(message)
            if doc.get('op') == op and (request is None or doc.get('id') == request):
                return doc  # type: ignore[no-any-return]


async def _parameters(ws: Any) -> dict[str, Any]:
    """Foxglove's Parameters panel: list, set k_a, try an inadmissible k_a."""
    await ws.send(json.dumps({'op': 'getParameters', 'parameterNames': [], 'id': 'all'}))
    listed = {p['name']: p.get('value') for p in (await _reply(ws, 'parameterValues',
                                                               'all'))['parameters']}
    await ws.send(json.dumps({'op': 'setParameters', 'id': 'set', 'parameters': [
        {'name': '/controller_node.k_a', 'value': 1.5, 'type': 'float64'}]}))
    accepted = (await _reply(ws, 'parameterValues', 'set'))['parameters']
    await ws.send(json.dumps({'op': 'setParameters', 'id': 'bad', 'parameters': [
        {'name': '/controller_node.k_a', 'value': -1.0, 'type': 'float64'}]}))
    status = await _reply(ws, 'status')
    kept = (await _reply(ws, 'parameterValues', 'bad'))['parameters']
    return {'listed': listed, 'accepted': accepted, 'status': status, 'kept': kept}


def test_the_live_view_serves_topics_tf_and_parameters_and_reads_only_what_is_watched(
        tmp_path: Path) -> None:
    port = _free_port()
    # (A lockstep run goes at 5x real time or more: 60 simulated s once ended before the test
    # did, and took the controller's reader with it. The test stops the run itself.)
    proc = launch(tmp_path, '--scenario', 'paper_case1', '--duration', '3600', '--no-record',
                  '--foxglove', str(port))
    try:
        with ros_context() as context:
            import rclpy

            node = rclpy.create_node('live_view_probe', context=context)
            spinner = Spinner(node, context)
            try:
                def readers() -> int:
                    return int(spinner.call(lambda: node.count_subscribers(
                        contract.JOINT_STATES)))

                def unwatched() -> None:  # only the controller reads the states
                    wait_for(lambda: readers() >= 1, 30.0, 'the controller subscribed')
                    time.sleep(1.0)
                    assert readers() == 1

                def watched() -> None:  # the view's own reader, for the subscribed channels
                    wait_for(lambda: readers() == 2, 10.0, "the view's reader")

                channels, got = asyncio.run(_session(port, unwatched, watched))
                # The client has gone: the view has dropped its reader again.
                wait_for(lambda: readers() == 1, 10.0, "the view's reader gone")
            finally:
                spinner.close()
    finally:
        proc.send_signal(signal.SIGINT)
        code, out = finish(proc)
    assert 'live view for the Foxglove app on ws://127.0.0.1:' in out, out
    states = channels[contract.JOINT_STATES]
    assert (states['encoding'], states['schemaName'], states['schemaEncoding']) == \
        ('cdr', 'sensor_msgs/msg/JointState', 'ros2msg')
    assert 'float64[] position' in states['schema']
    assert channels['/tf']['schemaName'] == 'tf2_msgs/msg/TFMessage'
    for topic in (contract.COMMANDS, '/controller_node/e1', contract.ROBOT_DESCRIPTION):
        assert topic in channels, sorted(channels)
    assert tuple(got[1].name) == contract.JOINT_NAMES and len(got[1].position) == 7
    edges = {tr.child_frame_id: tr.header.frame_id for tr in got[2].transforms}
    link = 'link_7'
    chain = [link]
    while chain[-1] in edges:
        chain.append(edges[chain[-1]])
    assert chain[-2:] == ['base_link', contract.WORLD_FRAME] or chain[-1] == 'base_link', chain
    params = got[0]
    assert params['listed']['/controller_node.k_a'] == pytest.approx(0.8)  # the paper's
    assert '/sim_node.command_timeout' in params['listed']
    assert [(p['name'], p['value']) for p in params['accepted']] == \
        [('/controller_node.k_a', 1.5)]
    assert params['status']['level'] == 2 and 'k_a=-1.0' in params['status']['message'], \
        params['status']  # (error) the node's own reason
    assert [(p['name'], p['value']) for p in params['kept']] == [('/controller_node.k_a', 1.5)]
    assert code == 130, out  # (stopped by SIGINT)
