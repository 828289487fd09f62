"""``--rerun serve`` listens on loopback only unless ``--rerun-bind`` says otherwise."""

from __future__ import annotations

import ipaddress
import socket

import psutil
import pytest

from knotenv.viz import serve


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(pid: int) -> list[tuple[str, int]]:
    conns = psutil.Process(pid).net_connections(kind="inet")
    return sorted((c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN)


def test_serve_binds_to_loopback_only_by_default(capsys):
    from knotenv.viz import EpisodeRecorder

    grpc, web = _free_port(), _free_port()
    rec = EpisodeRecorder("serve", "bind-test", port=grpc, web_port=web, block_on_close=False)
    try:
        pid = rec.server.pid
        listening = _listening(pid)
        assert {p for _, p in listening} >= {grpc, web}, listening  # the gRPC proxy and the web viewer
        assert all(ipaddress.ip_address(ip).is_loopback for ip, _ in listening), listening
        assert rec.url == f"rerun+http://127.0.0.1:{grpc}/proxy"
        assert "warning" not in capsys.readouterr().err
    finally:
        rec.close()
        rec.server.stop()
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def test_non_loopback_bind_warns_and_bad_address_names_the_option():
    assert serve.bind_warning("127.0.0.1") is None and serve.bind_warning("::1") is None
    assert "not loopback" in serve.bind_warning("0.0.0.0")
    assert serve.check_bind("localhost") == "127.0.0.1"
    with pytest.raises(ValueError, match="--rerun-bind 'my-host'"):
        serve.check_bind("my-host")


def test_every_rerun_cli_takes_rerun_bind(monkeypatch):
    import train
    from knotenv.cli import evaluate, weave

    assert evaluate.build_parser().parse_args(["--rerun-bind", "0.0.0.0"]).rerun_bind == "0.0.0.0"
    assert weave.parse_args(["--rerun-bind", "::"]).rerun_bind == "::"
    assert train.build_parser().parse_args(["--rerun-bind", "127.0.0.1"]).rerun_bind == "127.0.0.1"
    assert train.build_parser().parse_args([]).rerun_bind is None
    monkeypatch.setattr(serve, "_default_bind", serve.LOOPBACK)
    from knotenv.cli import demo

    with pytest.raises(SystemExit):  # argparse error naming the option, before any episode
        demo.main(["--rerun-bind", "nowhere", "--rerun", "x.rrd"])
    assert serve.default_bind() == serve.LOOPBACK
    serve.set_default_bind("0.0.0.0")
    assert serve.default_bind() == "0.0.0.0"
