"""`hri` as a user runs it: real processes, real ports."""

import json
import os
import subprocess

from tests.support import HRI, free_port


def run_hri(
    *args: str, env: dict[str, str] | None = None, timeout_s: float = 60
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [HRI, *args], capture_output=True, text=True, timeout=timeout_s, env={**os.environ, **(env or {})}
    )


def test_help_is_useful():
    top = run_hri("--help")
    assert top.returncode == 0 and "run" in top.stdout
    sub = run_hri("run", "--help")
    assert sub.returncode == 0
    for flag in ("--backend", "--host", "--port", "--headless", "--duration-s"):
        assert flag in sub.stdout


def test_headless_run_prints_a_json_summary(tmp_path):
    result = run_hri(
        "run",
        "--headless",
        "--duration-s",
        "4",
        "--port",
        str(free_port()),
        env={"HRI_DATA_DIR": str(tmp_path)},
    )
    assert result.returncode == 0, f"stderr:\n{result.stderr}\nstdout:\n{result.stdout[-2000:]}"
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert set(summary) >= {"observations", "frames", "scans", "mean_fps", "mean_latency_ms"}
    # That data flows, not how fast (benchmarks measure speed): 15 Hz for 4 s, less the start-up,
    # gave 35-38 frames on a quiet machine, fewer than 20 on a loaded one, where this once
    # asked for 20 and failed.
    assert summary["frames"] >= 5
    assert summary["scans"] >= 5
    assert summary["observations"] > summary["frames"] + summary["scans"]  # odometry too
    assert 0 < summary["mean_fps"] < 25  # never above the camera's 15 Hz (plus jitter)
    assert summary["mean_latency_ms"] is not None and summary["mean_latency_ms"] < 500
    token_file = tmp_path / "token"
    assert token_file.stat().st_mode & 0o777 == 0o600
    assert token_file.read_text().strip() in result.stdout


def test_binding_elsewhere_without_a_token_is_refused(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "HRI_TOKEN"}
    env["HRI_DATA_DIR"] = str(tmp_path)
    result = subprocess.run(
        [HRI, "run", "--headless", "--host", "0.0.0.0", "--duration-s", "1"],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert result.returncode == 2
    assert "HRI_TOKEN" in result.stderr


def test_unknown_backend_is_a_clear_error(tmp_path):
    result = run_hri(
        "run", "--headless", "--backend", "nope", "--duration-s", "1", env={"HRI_DATA_DIR": str(tmp_path)}
    )
    assert result.returncode == 2 and "unknown backend 'nope'" in result.stderr


def test_busy_port_is_a_clear_error(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        result = run_hri(
            "run", "--headless", "--port", str(port), "--duration-s", "1", env={"HRI_DATA_DIR": str(tmp_path)}
        )
    assert result.returncode == 2 and f"127.0.0.1:{port}" in result.stderr


def test_bad_option_values_are_clear_errors(tmp_path):
    env = {"HRI_DATA_DIR": str(tmp_path)}
    result = run_hri("run", "--headless", "--map", "bogus", "--duration-s", "1", env=env)
    assert result.returncode == 2 and "--map must be" in result.stderr
    result = run_hri("run", "--headless", "--duration-s", "-1", env=env)
    assert result.returncode == 2 and "duration_s must be positive" in result.stderr


def test_bad_speech_options_are_clear_errors(tmp_path):
    env = {"HRI_DATA_DIR": str(tmp_path)}
    result = run_hri("run", "--headless", "--asr-engine", "sphinx3", "--duration-s", "1", env=env)
    assert (
        result.returncode == 2 and "--asr-engine must be one of pocketsphinx, whisper, vosk" in result.stderr
    )
    result = run_hri("run", "--headless", "--asr-engine", "vosk", "--duration-s", "1", env=env)
    assert result.returncode == 2 and "needs --vosk-model DIR" in result.stderr
    result = run_hri("run", "--headless", "--asr-engine", "vosk", "--vosk-model", str(tmp_path), env=env)
    assert result.returncode == 2 and "is not a Vosk model directory (missing am, conf/)" in result.stderr
    result = run_hri("run", "--headless", "--nlu-model", str(tmp_path / "nowhere"), env=env)
    assert result.returncode == 2 and "not a frame-parser model directory" in result.stderr
    result = run_hri("run", "--headless", "--nlu-corpus", str(tmp_path / "nowhere"), env=env)
    assert result.returncode == 2 and "--nlu-corpus: no such HuRIC directory or JSONL file" in result.stderr
