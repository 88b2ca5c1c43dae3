"""Faults with real processes and signals: kills stop all work and leave nothing that looks
complete; concurrent writers do not collide; a full disk fails the run and the sweep by name."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from pipeline.rundir import RunFolder
from tests.conftest import SMALL_STUDY, pipeline_command, run_pipeline, ROOT

SLOW = ["run.max_theta_deg=40", "sim.output_rate_hz=10", "log=off"]


def _stat(pid) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def session_processes(session: int) -> list[int]:
    """Live (not zombie) processes of a session."""
    pids = []
    for entry in Path("/proc").glob("[0-9]*"):
        fields = _stat(entry.name)
        if fields and int(fields[3]) == session and fields[0] != "Z":
            pids.append(int(entry.name))
    return pids


class Command(subprocess.Popen):
    """A command started in its own session, its output going to files (a pipe nobody reads
    would fill up and stop it)."""

    def output(self, which: str = "stderr") -> str:
        return Path(self.logs[which]).read_text()


def _as_from_a_terminal() -> None:
    # A shell without job control starts background commands with SIGINT ignored, and Python
    # then keeps it ignored: the tests' commands get Ctrl-C as a terminal's foreground job,
    # however the test run itself was started.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(*overrides, cwd=ROOT) -> Command:
    logs = {}
    streams = {}
    for which in ("stdout", "stderr"):
        fd, logs[which] = __import__("tempfile").mkstemp(prefix=f"frtv-{which}-")
        streams[which] = os.fdopen(fd, "w")
    proc = Command(pipeline_command(*overrides), cwd=cwd, stdout=streams["stdout"],
                   stderr=streams["stderr"], text=True, start_new_session=True,
                   preexec_fn=_as_from_a_terminal)
    for stream in streams.values():
        stream.close()
    proc.logs = logs
    return proc


def wait_for(predicate, timeout_s: float, every_s: float = 0.1) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(every_s)
    return predicate()


def assert_nothing_left(proc: subprocess.Popen, within_s: float = 10.0) -> None:
    session = proc.pid
    try:
        assert wait_for(lambda: not session_processes(session), within_s), \
            f"processes of the killed command still run: {session_processes(session)}"
    finally:
        for pid in session_processes(session):
            os.kill(pid, signal.SIGKILL)


def completed_folders(folder: Path) -> list[Path]:
    return [p.parent for p in folder.rglob("summary.json") if "report" not in p.parts]


def test_a_killed_sweep_leaves_nothing_that_looks_complete_and_resumes(tmp_path):
    radii = "run.radius_m=30,35,40,45,50,55"
    proc = start("-m", "stage=simulate", *SLOW, radii, f"hydra.sweep.dir={tmp_path}")
    assert wait_for(lambda: len(completed_folders(tmp_path)) >= 2, 120)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(30)
    assert_nothing_left(proc)
    for folder in completed_folders(tmp_path):  # whatever has a summary verifies
        assert RunFolder(folder).verify()["status"] == "completed"
    done = len(completed_folders(tmp_path))
    assert done < 6
    again = run_pipeline("-m", "stage=simulate", *SLOW, radii, f"hydra.sweep.dir={tmp_path}")
    assert again.returncode == 0, again.stderr
    assert again.stdout.count("skipped, complete") == done
    assert len(pd.read_parquet(tmp_path / "runs.parquet")) == 6


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_to_a_study_stops_it_and_its_sweep(tmp_path, sig):
    proc = start(*SMALL_STUDY, "run.max_theta_deg=40", "log=off", f"hydra.run.dir={tmp_path}")
    assert wait_for(lambda: len(completed_folders(tmp_path)) >= 1, 120)
    os.kill(proc.pid, sig)  # the command alone, as a process manager would
    proc.wait(20)
    assert proc.returncode != 0
    assert "error:" in proc.output()
    assert_nothing_left(proc)
    count = len(completed_folders(tmp_path))
    time.sleep(2)
    assert len(completed_folders(tmp_path)) == count  # nothing goes on writing


def test_killing_a_joblib_sweep_stops_its_workers(tmp_path):
    proc = start("-m", "stage=simulate", *SLOW, "run.radius_m=30,35,40,45,50,55,60",
                 "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={tmp_path}")
    assert wait_for(lambda: len(completed_folders(tmp_path)) >= 1, 180)
    os.kill(proc.pid, signal.SIGKILL)  # the launching process only: its workers must follow
    proc.wait(20)
    assert_nothing_left(proc, within_s=15)
    count = len(completed_folders(tmp_path))
    time.sleep(2)
    assert len(completed_folders(tmp_path)) == count
    for folder in completed_folders(tmp_path):
        RunFolder(folder).verify()


def test_two_identical_sweeps_at_once_write_every_run_whole(tmp_path):
    args = ("-m", "stage=simulate", "run.max_theta_deg=10", "run.radius_m=30,40,50",
            f"hydra.sweep.dir={tmp_path}")
    first, second = start(*args), start(*args)
    for proc in (first, second):
        proc.wait(300)
        assert proc.returncode == 0, proc.output()
    runs = pd.read_parquet(tmp_path / "runs.parquet")
    assert len(runs) == 3
    for run in runs["run"]:
        summary = RunFolder(tmp_path / run).verify()
        assert set(summary["files"]) == {"trajectory", "samples", "mcap", "rerun"}
    assert not [p for p in tmp_path.rglob("*.partial-*")]


def _mount_tmpfs(path: Path, size: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    if shutil.which("mount") is None:
        return False
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True)
    return proc.returncode == 0


def test_a_full_disk_fails_the_run_with_the_real_error_and_the_sweep_by_name(tmp_path):
    disk = tmp_path / "small"
    if not _mount_tmpfs(disk, "1200k"):
        pytest.skip("cannot mount a small tmpfs here")
    try:
        proc = run_pipeline("-m", "stage=simulate", "run.max_theta_deg=20",
                            "run.radius_m=30,40,50,60", f"hydra.sweep.dir={disk}/sweep")
        assert proc.returncode == 1, proc.stdout + proc.stderr
        assert "No space left on device" in proc.stderr
        assert "did not complete" in proc.stderr
        for folder in completed_folders(disk):  # what claims to be complete is
            RunFolder(folder).verify()
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)
