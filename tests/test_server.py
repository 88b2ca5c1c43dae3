"""The warm server: served commands behave as cold ones, and a server serves only its code."""

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import ROOT, live_processes, pipeline_command, running

TURN = ["stage=simulate", "run.max_heading_deg=5", "sim.output_rate_hz=10"]


def _server_command(action, *extra):
    return [sys.executable, "-m", "pipeline.server", action, *extra]


@pytest.fixture
def served():
    """The environment of commands that find a warm server (started here, stopped after)."""
    folder = tempfile.mkdtemp(prefix="frtv-srv-")  # short: a socket path has ~100 bytes
    env = dict(os.environ, FRTV_SERVER_DIR=folder)
    env.pop("FRTV_SERVER", None)
    started = subprocess.run(_server_command("start", "--idle-min", "10"), env=env, cwd=ROOT,
                             capture_output=True, text=True, timeout=180)
    assert started.returncode == 0, started.stdout + started.stderr
    assert "ready" in started.stdout
    yield env
    subprocess.run(_server_command("stop"), env=env, cwd=ROOT, capture_output=True, timeout=60)
    deadline = time.monotonic() + 20
    while _processes_of(folder) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _processes_of(folder)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    shutil.rmtree(folder, ignore_errors=True)
    assert not left, "processes forked by the server outlived it and its commands"


def _processes_of(folder: str) -> list[int]:
    """Live processes forked from the server of ``folder`` (they share its start environment:
    a supervisor, a command or its workers, or a server loop that should not exist)."""
    marker = f"FRTV_SERVER_DIR={folder}".encode()
    pids = []
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            if marker in environ.read_bytes().split(b"\0") and running(int(environ.parent.name)):
                pids.append(int(environ.parent.name))
        except OSError:
            continue
    return pids


def _log(env) -> str:
    return "".join(p.read_text() for p in Path(env["FRTV_SERVER_DIR"]).glob("*.log"))


def _served_pids(env) -> list[int]:
    return [int(pid) for pid in re.findall(r"command (\d+) in", _log(env))]


def _run(env, *overrides, cold=False):
    env = dict(env, FRTV_SERVER="off") if cold else env
    return subprocess.run(pipeline_command(*overrides), env=env, cwd=ROOT, capture_output=True,
                          text=True, timeout=600)


def _without_timings(text: str) -> str:
    return re.sub(r"in [0-9.]+ s wall", "in - s wall", text)


def test_a_served_command_prints_writes_and_exits_as_a_cold_one(served, tmp_path):
    warm = _run(served, *TURN, f"hydra.run.dir={tmp_path / 'warm'}")
    cold = _run(served, *TURN, f"hydra.run.dir={tmp_path / 'cold'}", cold=True)
    assert warm.returncode == cold.returncode == 0, warm.stderr + cold.stderr
    assert len(_served_pids(served)) == 1  # the first went to the server, the second did not
    assert _without_timings(warm.stdout).replace("warm:", "cold:") == _without_timings(cold.stdout)
    for table in ("trajectory.parquet", "samples.csv"):
        read = pd.read_parquet if table.endswith("parquet") else pd.read_csv
        pd.testing.assert_frame_equal(read(tmp_path / "warm" / table),
                                      read(tmp_path / "cold" / table), check_exact=True)
    assert {p.name for p in (tmp_path / "warm").iterdir()} == {
        p.name for p in (tmp_path / "cold").iterdir()}
    assert ((tmp_path / "warm" / ".hydra" / "config.yaml").read_text()
            == (tmp_path / "cold" / ".hydra" / "config.yaml").read_text())


def test_a_served_refusal_is_the_same_one_line_and_status(served, tmp_path):
    bad = ["stage=simulate", "run.radius_m=-3"]
    warm = _run(served, *bad, f"hydra.run.dir={tmp_path / 'warm'}")
    cold = _run(served, *bad, f"hydra.run.dir={tmp_path / 'cold'}", cold=True)
    assert warm.returncode == cold.returncode == 2
    assert warm.stderr == cold.stderr and "run.radius_m" in warm.stderr
    assert not (tmp_path / "warm").exists()
    assert len(_served_pids(served)) == 1


def test_a_served_fork_pool_sweep_gives_the_runs_of_a_cold_one(served, tmp_path):
    sweep = ["-m", *TURN, "log=off", "run.radius_m=30,40,50", "hydra/launcher=forkpool",
             "hydra.launcher.n_jobs=2"]
    warm = _run(served, *sweep, f"hydra.sweep.dir={tmp_path / 'warm'}")
    cold = _run(served, *sweep, f"hydra.sweep.dir={tmp_path / 'cold'}", cold=True)
    assert warm.returncode == cold.returncode == 0, warm.stderr + cold.stderr
    index = {k: pd.read_parquet(tmp_path / k / "runs.parquet").sort_values("radius_m")
             for k in ("warm", "cold")}
    assert list(index["warm"]["error_mm_5"]) == list(index["cold"]["error_mm_5"])
    assert sorted(re.findall(r"^\[\d/3\]", warm.stdout, re.M)) == ["[1/3]", "[2/3]", "[3/3]"]


def test_an_edited_source_file_sends_commands_cold_and_the_server_away(served, tmp_path):
    source = ROOT / "pipeline" / "progress.py"
    before = source.stat()
    try:
        os.utime(source, ns=(before.st_atime_ns, before.st_mtime_ns + 1_000_000_000))
        edited = _run(served, *TURN, "log=off", f"hydra.run.dir={tmp_path / 'run'}")
        assert edited.returncode == 0, edited.stderr
        assert _served_pids(served) == []  # it did not find the server of the old code
        deadline = time.monotonic() + 30
        while list(Path(served["FRTV_SERVER_DIR"]).glob("*.sock")) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not list(Path(served["FRTV_SERVER_DIR"]).glob("*.sock"))
        assert "the code changed" in _log(served)
    finally:
        os.utime(source, ns=(before.st_atime_ns, before.st_mtime_ns))


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGINT])
def test_a_killed_or_interrupted_caller_stops_its_served_sweep(served, tmp_path, signum):
    """SIGKILL: the command and its workers are killed with the caller. SIGINT (Ctrl-C): the
    command is interrupted as in a terminal, and the caller ends as it did, by the signal."""
    caller = subprocess.Popen(
        pipeline_command("-m", "stage=simulate", "run.radius_m=range(30,110,10)",
                         "hydra/launcher=forkpool", "hydra.launcher.n_jobs=2",
                         f"hydra.sweep.dir={tmp_path}"),
        env=served, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob("*/summary.json")) and time.monotonic() < deadline:
        time.sleep(0.02)
    caller.send_signal(signum)
    assert caller.wait(timeout=60) == -signum
    (command,) = _served_pids(served)
    deadline = time.monotonic() + 30
    while live_processes(group=command) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not live_processes(group=command), "processes of the stopped command live on"
    assert 1 <= len(list(tmp_path.glob("*/summary.json"))) < 8


def test_start_is_idempotent_and_stop_stops_it(served):
    again = subprocess.run(_server_command("start"), env=served, cwd=ROOT, capture_output=True,
                           text=True, timeout=60)
    assert again.returncode == 0 and "already running" in again.stdout
    status = subprocess.run(_server_command("status"), env=served, cwd=ROOT,
                            capture_output=True, text=True, timeout=60)
    assert status.stdout.count("serves this code") == 1
    (pid,) = (int(p) for p in re.findall(r"^pid (\d+):", status.stdout, re.M))
    stop = subprocess.run(_server_command("stop"), env=served, cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    assert "stopped 1 warm server" in stop.stdout
    assert not list(Path(served["FRTV_SERVER_DIR"]).glob("*.sock"))
    assert not running(pid)


def test_two_starts_at_once_give_one_server():
    folder = tempfile.mkdtemp(prefix="frtv-srv-")
    env = dict(os.environ, FRTV_SERVER_DIR=folder)
    try:
        starters = [subprocess.Popen(_server_command("start"), env=env, cwd=ROOT,
                                     stdout=subprocess.PIPE, text=True) for _ in range(2)]
        outputs = sorted(p.communicate(timeout=180)[0] for p in starters)
        assert "already running" in outputs[0] and "ready" in outputs[1]
        status = subprocess.run(_server_command("status"), env=env, cwd=ROOT,
                                capture_output=True, text=True, timeout=60)
        assert status.stdout.count("serves this code") == 1
    finally:
        subprocess.run(_server_command("stop"), env=env, cwd=ROOT, capture_output=True,
                       timeout=60)
        deadline = time.monotonic() + 20
        while _processes_of(folder) and time.monotonic() < deadline:
            time.sleep(0.1)
        shutil.rmtree(folder, ignore_errors=True)
    assert not _processes_of(folder)


def test_a_bad_idle_time_is_refused_before_anything_starts(tmp_path):
    env = dict(os.environ, FRTV_SERVER_DIR=str(tmp_path / "srv"))
    proc = subprocess.run(_server_command("start", "--idle-min", "0"), env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--idle-min must be > 0, got 0" in proc.stderr
    assert not (tmp_path / "srv").exists()


def test_a_command_that_cannot_start_fails_alone_and_the_server_goes_on(served, monkeypatch,
                                                                        capfd, tmp_path):
    """A command that fails before it runs (here: its folder is gone) exits 1 with the
    reason; its process never falls back into the server's loop (the fixture checks that no
    process of the server outlives it), and the server serves the next command."""
    from pipeline import client
    monkeypatch.setenv("FRTV_SERVER_DIR", served["FRTV_SERVER_DIR"])
    monkeypatch.delenv("FRTV_SERVER")
    monkeypatch.setattr(os, "getcwd", lambda: str(tmp_path / "gone"))
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    assert client.run_on_server(["pipeline", "stage=simulate"]) == 1
    monkeypatch.undo()
    # The caller's own signal handlers are back (a process forked later must not inherit
    # handlers that forward to a closed connection: it could no longer be terminated).
    assert {signum: signal.getsignal(signum) for signum in handlers} == handlers
    assert "FileNotFoundError" in capfd.readouterr().err
    after = _run(served, *TURN, "log=off", f"hydra.run.dir={tmp_path / 'run'}")
    assert after.returncode == 0, after.stderr
    assert len(_served_pids(served)) == 2


def test_the_installed_script_finds_the_server_too(served, tmp_path):
    script = Path(sys.executable).parent / "frtv-pipeline"
    if not script.exists():
        pytest.skip("the project is not installed in this interpreter's environment")
    proc = subprocess.run([str(script), *TURN, "log=off", f"hydra.run.dir={tmp_path / 'run'}"],
                          env=served, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert len(_served_pids(served)) == 1
