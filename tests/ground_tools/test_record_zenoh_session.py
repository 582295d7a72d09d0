"""The Zenoh session helper: endpoints, JSON5 files, peer and client mode, scouting off, one-line errors."""

from __future__ import annotations

import json
import queue

import pytest

from ground_tools.zenoh_session import ZenohOptions, ZenohSessionError, build_config, open_session
from tests.ground_tools.zenoh_support import free_tcp_port, open_peer, wait_matching

zenoh = pytest.importorskip("zenoh")


def _roundtrip(sub_session, pub_session, key: str = "skelnav/t1/events") -> bytes:
    got: queue.Queue = queue.Queue()
    sub = sub_session.declare_subscriber(key, lambda s: got.put(s.payload.to_bytes()))
    pub = pub_session.declare_publisher(key)
    try:
        wait_matching(pub)
        pub.put(b'{"hello": 1}')
        return got.get(timeout=10)
    finally:
        pub.undeclare()
        sub.undeclare()


def test_defaults_peer_and_multicast_scouting_off() -> None:
    conf = build_config(ZenohOptions(connect=("tcp/127.0.0.1:7447",), listen=("tcp/127.0.0.1:7448",)))
    assert json.loads(conf.get_json("mode")) == "peer"
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7448"]


def test_command_line_defaults_to_the_bundled_daemon_endpoint() -> None:
    import argparse

    from ground_tools.zenoh_session import DEFAULT_CONNECT, add_zenoh_arguments, options_from_args

    parser = argparse.ArgumentParser()
    add_zenoh_arguments(parser)
    assert options_from_args(parser.parse_args([])).connect == (DEFAULT_CONNECT,) == ("tcp/127.0.0.1:7447",)
    given = options_from_args(parser.parse_args(["--zenoh-listen", "tcp/127.0.0.1:9"]))
    assert given.connect == () and given.listen == ("tcp/127.0.0.1:9",)
    both = parser.parse_args(["--zenoh-connect", "tcp/127.0.0.1:1", "--zenoh-connect", "tcp/127.0.0.1:2"])
    assert options_from_args(both).connect == ("tcp/127.0.0.1:1", "tcp/127.0.0.1:2")


def test_json5_file_is_the_base_and_its_scouting_choice_is_kept(tmp_path) -> None:
    port = free_tcp_port()
    f = tmp_path / "z.json5"
    f.write_text(
        "// a Zenoh config with comments\n"
        f'{{ mode: "peer", listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }},\n'
        "  scouting: { multicast: { enabled: false } }, }\n"
    )
    session = open_session(ZenohOptions(config_file=f))
    other = open_peer(connect=(f"tcp/127.0.0.1:{port}",))
    try:
        assert _roundtrip(session, other) == b'{"hello": 1}'
    finally:
        other.close()
        session.close()
    on = tmp_path / "on.json5"
    on.write_text('{ mode: "client", scouting: { multicast: { enabled: true } } }')
    conf = build_config(ZenohOptions(config_file=on))
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is True  # the file said so
    assert json.loads(conf.get_json("mode")) == "client"  # the file's mode when --zenoh-mode is not given
    assert json.loads(build_config(ZenohOptions(config_file=on, mode="peer")).get_json("mode")) == "peer"


def test_client_mode_through_a_router() -> None:
    port = free_tcp_port()
    rconf = zenoh.Config()
    rconf.insert_json5("mode", '"router"')
    rconf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    rconf.insert_json5("scouting/multicast/enabled", "false")
    router = zenoh.open(rconf)
    try:
        a = open_session(ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",), mode="client"))
        b = open_session(ZenohOptions(connect=(f"tcp/127.0.0.1:{port}",), mode="client"))
        try:
            assert _roundtrip(a, b) == b'{"hello": 1}'
        finally:
            a.close()
            b.close()
    finally:
        router.close()


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        (
            {"connect": ("127.0.0.1:7447",)},
            "bad Zenoh endpoint '127.0.0.1:7447': expected <protocol>/<address>",
        ),
        ({"listen": ("",)}, "bad Zenoh endpoint ''"),
        ({"mode": "router"}, "--zenoh-mode must be one of peer, client"),
        ({"mode": "client"}, "needs a --zenoh-connect"),
        ({"config_file": "/no/such.json5"}, "config file not found"),
    ],
)
def test_bad_options_are_one_line(kw, needle) -> None:
    with pytest.raises(ZenohSessionError, match=needle.replace("(", r"\(")) as err:
        ZenohOptions(**kw)
    assert "\n" not in str(err.value)


def test_bad_config_file_and_unknown_protocol_are_one_line(tmp_path) -> None:
    broken = tmp_path / "broken.json5"
    broken.write_text("{ mode: peer ")
    bad_ep = tmp_path / "bad_ep.json5"
    bad_ep.write_text('{ listen: { endpoints: ["nonsense"] } }')
    for f in (broken, bad_ep):
        with pytest.raises(ZenohSessionError, match="cannot read Zenoh config") as err:
            build_config(ZenohOptions(config_file=f))
        assert "\n" not in str(err.value) and ".rs:" not in str(err.value)
    with pytest.raises(ZenohSessionError, match="cannot open the Zenoh session") as err:
        open_session(ZenohOptions(listen=("bogus/127.0.0.1:1",)))
    assert "\n" not in str(err.value)
