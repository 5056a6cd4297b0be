"""The zenoh adapter (agent/bus/config.py, agent/bus/node.py) on real loopback sessions."""

from __future__ import annotations

import argparse
import json
import threading

import pytest
import zenoh

from agent.bus import messages as m
from agent.bus.config import ConfigError, add_zenoh_options, config_from_args, loopback_config
from agent.bus.keys import Keys
from agent.bus.node import Caller, Inbox, Node, RemoteError, alive_peers, publish, request, serve_queryable, wait_until

KEY = "showme/v1/test/echo"


def test_bus_loopback_config_keeps_traffic_local():
    conf = loopback_config()
    listen = json.loads(conf.get_json("listen/endpoints"))
    assert len(listen) == 1 and listen[0].startswith("tcp/127.0.0.1:")
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("scouting/gossip/enabled")) is False
    assert json.loads(conf.get_json("mode")) == "peer"
    client = loopback_config(connect=["tcp/127.0.0.1:7447"], mode="client")
    assert json.loads(client.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(client.get_json("listen/endpoints")) == []


def test_bus_free_port_is_one_the_kernel_does_not_hand_out_itself():
    """free_port() draws below the ephemeral range, so between the draw and a child's bind no
    outgoing connection (its source port) and no bind to port 0 can take it; the port is free."""
    import socket

    from agent.bus.config import _ephemeral_range, free_port

    lo, hi = _ephemeral_range()
    with socket.socket() as kernels:  # the kernel's own picks are in the range read
        kernels.bind(("127.0.0.1", 0))
        assert lo <= kernels.getsockname()[1] <= hi
    drawn = {free_port() for _ in range(20)}
    assert all(10000 <= p < lo for p in drawn) and len(drawn) > 10  # at random, never from that range
    for port in list(drawn)[:3]:
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", port))


def test_bus_config_file_cannot_turn_scouting_on(tmp_path):
    path = tmp_path / "z.json5"
    path.write_text('{ scouting: { multicast: { enabled: true } }, listen: { endpoints: ["tcp/127.0.0.1:0"] } }')
    conf = loopback_config(config_file=path)
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]


@pytest.mark.parametrize("kwargs", [{"mode": "satellite"}, {"listen": ["7447"]}, {"config_file": "/nonexistent.json5"}])
def test_bus_config_bad_options_raise(kwargs):
    with pytest.raises(ConfigError):
        loopback_config(**kwargs)


def test_bus_cli_options_make_a_config():
    parser = argparse.ArgumentParser()
    add_zenoh_options(parser)
    args = parser.parse_args(["--connect", "tcp/127.0.0.1:7000", "--key-root", "acme/showme", "--mode", "client"])
    assert args.key_root == "acme/showme"
    conf = config_from_args(args)
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7000"]
    assert json.loads(conf.get_json("mode")) == "client"


def _echo(req):
    env = req.message(m.DialogueInput)
    if env.data.text == "boom":
        raise RuntimeError("our bug")
    if env.data.text == "refuse":
        raise m.MessageError("refused", "not today", {"why": "test"})
    if env.data.text == "many":
        return iter([m.DialogueState(state=str(i)) for i in range(3)])
    return m.DialogueTurn(text=env.data.text.upper(), act=m.Act.INFORM)


def test_bus_serve_replies_with_envelope_linked_to_the_request(zenoh_pair):
    server_session, client = zenoh_pair
    with serve_queryable(server_session, KEY, _echo, source="agent/t"):
        with Caller(client, KEY) as caller:
            (env,) = caller.call(m.DialogueInput(text="hi"), session_id="s1", turn=2)
    assert env.data == m.DialogueTurn(text="HI", act=m.Act.INFORM)
    assert (env.session_id, env.turn, env.source) == ("s1", 2, "agent/t")
    assert env.reply_to is not None


def test_bus_serve_streams_several_replies_in_order(zenoh_pair):
    server_session, client = zenoh_pair
    with serve_queryable(server_session, KEY, _echo):
        envs = request(client, KEY, m.DialogueInput(text="many"))
    assert [e.data.state for e in envs] == ["0", "1", "2"]


@pytest.mark.parametrize("payload,code", [
    (b"\x00garbage", "bad_json"),
    (m.encode(m.SimReset(scene={})), "wrong_type"),
    (m.encode(m.DialogueInput(text="refuse")), "refused"),
    (m.encode(m.DialogueInput(text="boom")), "internal"),
    (b"{" * (m.MAX_BYTES + 10), "too_large"),
])
def test_bus_serve_errors_are_replies_and_the_loop_survives(zenoh_pair, payload, code):
    server_session, client = zenoh_pair
    with serve_queryable(server_session, KEY, _echo) as server:
        with Caller(client, KEY) as caller:
            with pytest.raises(RemoteError) as info:
                caller.call(payload=payload)
            assert info.value.code == code
            assert info.value.context["key"] == KEY
            (env,) = caller.call(m.DialogueInput(text="still there"))
    assert env.data.text == "STILL THERE"
    assert server.n_handled == 2


def test_bus_caller_without_queryable_times_out_naming_the_key(zenoh_pair):
    _, client = zenoh_pair
    with Caller(client, "showme/v1/test/nobody", match_timeout_s=0.2) as caller:
        with pytest.raises(TimeoutError, match="showme/v1/test/nobody"):
            caller.call(m.DialogueInput(text="hi"))


def test_bus_query_timeout_is_a_remote_timeout(zenoh_pair):
    server_session, client = zenoh_pair
    release = threading.Event()

    def slow(req):
        release.wait(5)
        return m.DialogueState(state="late")

    with serve_queryable(server_session, KEY, slow):
        with Caller(client, KEY, timeout_s=0.3) as caller:
            with pytest.raises(RemoteError) as info:
                caller.call()
        release.set()
    assert info.value.code == "timeout"


def test_bus_inbox_receives_publications_with_attachments(zenoh_pair):
    server_session, client = zenoh_pair
    keys = Keys()
    with Inbox(client, keys.audio("mic")) as inbox:
        pub = server_session.declare_publisher(keys.audio("mic"))
        wait_until(lambda: pub.matching_status.matching, what="audio subscriber")
        meta = m.encode(m.AudioChunk(kind=m.AudioKind.CHUNK, seq=0, sample_offset=0))
        pub.put(b"\x00\x01" * 160, attachment=meta)
        got = inbox.wait_for(lambda r: True, timeout_s=5)
        pub.undeclare()
    assert got.payload == b"\x00\x01" * 160
    assert m.decode(got.attachment).data.kind is m.AudioKind.CHUNK


def test_bus_node_liveliness_info_and_errors(zenoh_pair):
    server_session, client = zenoh_pair
    keys = Keys("acme/showme")
    with Inbox(client, keys.error("asr", "s9")) as errors:
        with Node(server_session, keys, "asr", "box-1", capabilities=("asr_transcribe",),
                  models={"asr": "vosk-small"}) as node:
            node.declare_alive()
            wait_until(lambda: ("asr", "box-1") in alive_peers(client, keys), what="the asr token")
            (info,) = request(client, keys.info("asr", "box-1"))
            assert info.data == m.Info(version=node.info.version, role="asr", capabilities=("asr_transcribe",),
                                       models={"asr": "vosk-small"})
            wait_until(lambda: client.liveliness().get(keys.alive_all()), what="liveliness query")
            node.publish_error("s9", "bad_audio", "not 16 kHz", {"rate": 8000})
            got = errors.wait_for(lambda r: True, timeout_s=5)
        wait_until(lambda: ("asr", "box-1") not in alive_peers(client, keys), what="the token to go")
    err = got.message(m.Error)
    assert err.data == m.Error(code="bad_audio", message="not 16 kHz", context={"rate": 8000})
    assert err.source == "asr/box-1" and err.session_id == "s9"


def test_bus_publish_sets_the_encoding(zenoh_pair):
    server_session, client = zenoh_pair
    got = []
    done = threading.Event()

    def on_sample(sample):
        got.append(str(sample.encoding))
        done.set()

    sub = client.declare_subscriber("showme/v1/scene/poses", on_sample)
    wait_until(lambda: server_session.declare_publisher("showme/v1/scene/poses").matching_status.matching,
               what="subscriber")
    publish(server_session, "showme/v1/scene/poses", m.ScenePoses(t=0.0))
    assert done.wait(5)
    sub.undeclare()
    assert got == ["application/json;showme.scene.poses/1"]


def test_bus_session_stays_open_after_server_close(zenoh_pair):
    server_session, client = zenoh_pair
    server = serve_queryable(server_session, KEY, _echo)
    server.close()
    server.close()  # idempotent
    assert not server_session.is_closed()
    with Caller(client, KEY, match_timeout_s=0.2) as caller:
        # the undeclaration reaches the client a moment later: wait for it, with a deadline
        wait_until(lambda: not caller._querier.matching_status.matching, 10, "the queryable to be gone")
        with pytest.raises(TimeoutError):
            caller.call(m.DialogueInput(text="hi"))
    assert isinstance(zenoh.Config(), zenoh.Config)


def test_bus_server_idle_task_may_ask_for_its_next_wait(zenoh_pair):
    """on_idle returning seconds sets the next idle wait (the GUI sim's 30 Hz tick); None keeps idle_s."""
    import time

    from agent.bus.node import Server

    server, _ = zenoh_pair
    calls = []

    def tick():
        calls.append(time.monotonic())
        return 0.01 if len(calls) < 20 else None

    with Server(server, idle_s=0.05, on_idle=tick, name="ticker"):
        wait_until(lambda: len(calls) >= 20, timeout_s=5, what="20 ticks 10 ms apart")
        time.sleep(0.3)
        assert len(calls) <= 30  # back to idle_s (0.05 s) after None: a handful more, not one every 10 ms
    assert calls[19] - calls[1] < 1.0
