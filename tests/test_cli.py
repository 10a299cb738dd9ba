"""The `srefiner` entry point: a wrong model directory, data root, server address or setting is one line naming it."""

from __future__ import annotations

import pytest
from helpers import SMALL_RECORDING, free_port

from tools.cli import main


def test_a_model_directory_without_models_is_one_line(data_root, tmp_path):
    where = ["--data-root", str(data_root), "--cache-dir", str(tmp_path / "cache")]
    plot = ["plot", "--recording", SMALL_RECORDING, "--window", "0", "--out", str(tmp_path / "p.png"), *where]
    for cmd in (
        [
            "bench",
            "--model-dir",
            str(tmp_path),
            "--iters",
            "1",
            "--scenes",
            "1",
            "--recording",
            SMALL_RECORDING,
            *where,
        ],
        [*plot, "--model-dir", str(tmp_path)],
    ):
        with pytest.raises(SystemExit) as e:
            main(cmd)
        message = str(e.value.code)
        assert message.startswith(f"srefiner {cmd[0]}: baseline: need {tmp_path}/baseline.onnx"), message
        assert "\n" not in message


def test_a_data_root_without_the_map_or_the_recording_is_one_line(data_root, tmp_path):
    with_map = tmp_path / "with_map"
    with_map.mkdir()
    (with_map / "maps").symlink_to(data_root / "maps")
    for root, expected in (
        (tmp_path / "empty", "maps/DR_USA_Intersection_EP0.osm: map not found"),
        (with_map, f"{SMALL_RECORDING}.csv[.gz]: track file not found"),
    ):
        argv = ["--data-root", str(root), "--recording", SMALL_RECORDING, "--cache-dir", str(tmp_path / "cache")]
        with pytest.raises(SystemExit) as e:
            main(["bench", "--iters", "1", *argv])
        message = str(e.value.code)
        assert message.startswith("srefiner bench: ") and expected in message and "\n" not in message, message


def test_the_traceback_is_there_when_asked_for(data_root, tmp_path, monkeypatch):
    from service.errors import ContractError

    monkeypatch.setenv("SREFINER_TRACEBACK", "1")
    argv = ["--recording", SMALL_RECORDING, "--data-root", str(data_root), "--cache-dir", str(tmp_path / "cache")]
    with pytest.raises(ContractError, match="need .*baseline.onnx"):
        main(["bench", "--model-dir", str(tmp_path), "--iters", "1", "--scenes", "1", *argv])


@pytest.mark.timeout(60)
def test_a_server_that_is_not_there_is_one_line(monkeypatch):
    import tools.loadtest

    port = free_port()  # nothing listens there
    target, metrics = f"127.0.0.1:{port}", f"http://127.0.0.1:{port}/metrics"
    monkeypatch.setattr(tools.loadtest, "READY_TIMEOUT_S", 0.5)
    load = ["loadtest", "--synthetic", "--duration", "1"]
    for cmd, expected in (
        (load, f"no server ready at {target} within 0.5 s"),
        ([*load, "--channels", "3"], f"no server ready at {target} within 0.5 s"),
        ([*load, "--metrics-url", metrics], f"no metrics at {metrics}: "),
        (["fuzz", "--requests", "1"], "RPC failed: UNAVAILABLE: "),
    ):
        with pytest.raises(SystemExit) as e:
            main([*cmd, "--target", target])
        message = str(e.value.code)
        assert message.startswith(f"srefiner {cmd[0]}: ") and expected in message and "\n" not in message, message


def test_an_rpc_error_without_details_is_still_one_line():
    import grpc

    from tools.cli import _one_line

    assert _one_line(grpc.RpcError()) == "RpcError"
    assert _one_line(ValueError("two\nlines")) == "two lines"

    class Failed(grpc.RpcError):
        def code(self) -> grpc.StatusCode:
            return grpc.StatusCode.RESOURCE_EXHAUSTED

        def details(self) -> None:
            return None

    assert _one_line(Failed()) == "RPC failed: RESOURCE_EXHAUSTED:"


@pytest.mark.parametrize(
    ("flag", "value", "expected"),
    [
        ("--channels", "0", "must be >= 1, got 0"),
        ("--concurrency", "-2", "must be >= 1"),
        ("--concurrency", "abc", "not a whole number: 'abc'"),
        ("--duration", "0", "must be a finite number > 0, got 0"),
        ("--duration", "inf", "must be a finite number > 0, got inf"),
        ("--rate", "nan", "must be a finite number > 0, got nan"),
    ],
)
def test_load_test_settings_are_checked(flag, value, expected, capsys):
    with pytest.raises(SystemExit) as e:
        main(["loadtest", flag, value])
    assert e.value.code == 2
    assert f"argument {flag}: {expected}" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--channels", "9"], "--channels 9 exceeds --concurrency 8"),
        (["--rate", "5", "--channels", "2"], "--channels is for the closed loop"),
    ],
)
def test_load_test_settings_that_contradict_each_other_are_one_line(argv, expected):
    with pytest.raises(SystemExit) as e:
        main(["loadtest", "--synthetic", *argv])
    assert str(e.value.code).startswith(f"srefiner loadtest: {expected}"), e.value.code


def test_every_metrics_url_given_is_kept():
    from tools.cli import build_parser

    argv = ["loadtest", "--metrics-url", "http://a/metrics", "--metrics-url", "http://b/metrics"]
    assert build_parser(argv).parse_args(argv).metrics_url == ["http://a/metrics", "http://b/metrics"]
