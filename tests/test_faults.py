"""Faults and repeatability: physics gone wrong, a real SIGKILL mid-sweep, corrupt folders,
and the same answer twice."""

import json
import os
import re
import signal
import subprocess
import time

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from rerun.chunk import RrdReader

from frtv_dart.params import GroundParams, RunParams, SimParams, VehicleParams
from frtv_dart.simulate import _Watchdog, simulate
from frtv_dart.steering import BasicSteering
from pipeline import runs
from tests.conftest import ROOT, live_processes, pipeline_command, run_pipeline


def _turn(vehicle=VehicleParams(), ground=GroundParams(), sim=SimParams(), **run):
    params = RunParams(**run)
    return simulate(vehicle, ground, sim, params, BasicSteering(vehicle, params))


def test_the_same_config_gives_bit_identical_results_twice():
    a = _turn(max_heading_deg=15.0)
    b = _turn(max_heading_deg=15.0)
    pd.testing.assert_frame_equal(a.trajectory, b.trajectory, check_exact=True)
    pd.testing.assert_frame_equal(a.samples, b.samples, check_exact=True)


def test_a_vehicle_that_cannot_drive_fails_for_lack_of_progress():
    record = _turn(vehicle=VehicleParams(max_motor_torque_n_m=1.0), max_heading_deg=10.0)
    assert record.status == "failed" and record.reason.startswith("no progress")


def test_a_vehicle_sinking_through_soft_ground_fails():
    record = _turn(ground=GroundParams(stiffness_n_per_m_n=2e3), max_heading_deg=10.0)
    assert record.status == "failed" and record.reason.startswith("sank")


def test_tipping_and_runaway_speed_are_caught():
    record = _turn(sim=SimParams(max_tilt_deg=0.001), max_heading_deg=10.0)
    assert record.status == "failed" and record.reason.startswith("tipped")
    watch = _Watchdog(SimParams(), RunParams(), 0.005)
    q, dq = np.zeros(10), np.zeros(10)
    assert watch.check(0.0, q, dq, np.eye(3)) == ""
    dq[3] = 10.0
    assert "ran away" in watch.check(0.1, q, dq, np.eye(3))
    q[0] = np.nan
    assert "non-finite" in watch.check(0.2, q, dq, np.eye(3))


def _assert_complete_and_readable(folder):
    for path in folder.iterdir():
        if path.name.startswith("."):
            continue  # Hydra's own folder and temporary files are never taken for results
        if path.name == "summary.json":
            assert json.loads(path.read_text())["status"]
        elif path.suffix == ".parquet":
            pd.read_parquet(path)
        elif path.suffix == ".csv":
            pd.read_csv(path)
        elif path.suffix == ".mcap":
            with open(path, "rb") as stream:
                assert make_reader(stream).get_summary() is not None
        elif path.suffix == ".rrd":
            assert len(RrdReader(path).recordings()) == 1


def test_a_sweep_killed_with_sigkill_resumes_with_only_complete_files(tmp_path):
    command = pipeline_command("-m", "stage=simulate", "run.radius_m=30,40,50,60",
                               "run.max_heading_deg=20", f"hydra.sweep.dir={tmp_path}")
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob("*/summary.json")) and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    folders = [p for p in tmp_path.iterdir() if p.is_dir() and not p.name.startswith(".")]
    done = [f for f in folders if (f / "summary.json").exists()]
    assert 1 <= len(done) < 4, "the kill should land mid-sweep"
    for folder in folders:
        _assert_complete_and_readable(folder)

    again = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    lines = [ln for ln in again.stdout.splitlines() if re.match(r"\[\d+/\d+\] ", ln)]
    skipped = [ln for ln in lines if "skipped" in ln]
    assert len(skipped) == len(done) and len(lines) == 4
    index = pd.read_parquet(tmp_path / "runs.parquet")
    assert list(index["status"]) == ["completed"] * 4
    for folder in tmp_path.iterdir():
        if folder.is_dir() and not folder.name.startswith("."):
            _assert_complete_and_readable(folder)
            assert not list(folder.glob(".*.partial"))


def test_killing_a_fork_pool_command_stops_its_sweep(tmp_path):
    """SIGKILL to the command's process alone (not its group): the warm pool dies with it and
    its workers stop after their current run, rather than running the sweep to its end."""
    command = pipeline_command("-m", "stage=simulate", "run.radius_m=range(30,110,10)",
                               "hydra/launcher=forkpool", "hydra.launcher.n_jobs=2",
                               f"hydra.sweep.dir={tmp_path}")
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob("*/summary.json")) and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.kill()
    proc.wait()
    _assert_session_ends(proc.pid, "processes of the killed command live on")
    done = list(tmp_path.glob("*/summary.json"))
    assert 1 <= len(done) < 8, "the sweep went on without its command"
    for folder in tmp_path.iterdir():
        if folder.is_dir() and not folder.name.startswith("."):
            _assert_complete_and_readable(folder)


def test_killing_a_command_alone_ends_its_log_writer(tmp_path):
    """SIGKILL to a logging command's process alone: its log writer (forked at the entry)
    sees the pipe end and exits, rather than waiting for runs that will never come."""
    proc = subprocess.Popen(
        pipeline_command("-m", "stage=simulate", "run.radius_m=range(30,110,10)",
                         f"hydra.sweep.dir={tmp_path}"),
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while len(live_processes(session=proc.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert len(live_processes(session=proc.pid)) >= 2, "no log writer started"
    proc.kill()
    proc.wait()
    _assert_session_ends(proc.pid, "the log writer outlived its command")


def _assert_session_ends(session_id: int, message: str) -> None:
    """Wait up to 30 s for a session's processes to end; kill what is left before failing."""
    deadline = time.monotonic() + 30
    while live_processes(session=session_id) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = live_processes(session=session_id)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, message


def test_fit_and_index_skip_a_corrupt_run_folder_naming_the_file(tmp_path):
    sweep = run_pipeline("-m", "stage=simulate", "log=off",
                         "run.radius_m=30,40,50", "run.max_heading_deg=15",
                         f"hydra.sweep.dir={tmp_path / 'sweep'}")
    assert sweep.returncode == 0, sweep.stderr
    victim = next((tmp_path / "sweep").glob("basic_right_r50*"))
    (victim / "summary.json").write_text('{"status": "completed", "conf')  # truncated
    with pytest.warns(UserWarning, match="summary.json"):
        records, problems = runs.load_runs(tmp_path / "sweep")
    assert len(records) == 2 and len(problems) == 1 and "summary.json" in problems[0]

    fit = run_pipeline("stage=fit", f"fit.source={tmp_path / 'sweep'}",
                       f"hydra.run.dir={tmp_path / 'fit'}", timeout=300)
    assert fit.returncode == 0, fit.stderr
    assert "left out" in fit.stdout and str(victim / "summary.json") in fit.stdout
    doc = json.loads((tmp_path / "fit" / "coefficients.json").read_text())
    assert sorted(r["radius_m"] for r in doc["sources"]["ab"]["runs"]) == [30.0, 40.0]

    index = run_pipeline("stage=index", f"index.source={tmp_path / 'sweep'}",
                         f"hydra.run.dir={tmp_path / 'idx'}", timeout=300)
    assert index.returncode == 0
    table = pd.read_parquet(tmp_path / "sweep" / "runs.parquet")
    assert sorted(table["status"]) == ["completed", "completed", "incomplete"]


def test_summary_records_what_reproduces_a_run(tmp_path):
    out = tmp_path / "run"
    proc = run_pipeline("stage=simulate", "log=off", "run.max_heading_deg=5",
                        f"hydra.run.dir={out}", timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["versions"]) >= {"frtv-dart", "dartpy", "numpy"}
    assert summary["config_hash"] == runs.config_hash(summary["config"])


@pytest.mark.parametrize("overrides,needle", [
    (["vehicle=foo"], "vehicle must be one of frtv, got 'foo'"),
    (["steering=nope"], "steering must be one of basic, compensated, got 'nope'"),
    (["hydra/launcher=nope"], "hydra/launcher must be one of"),
    (["stage=fly"], "stage must be"),
    (["run.speed_m_s=fast"], "run.speed_m_s must be a float, got 'fast'"),
    (["run.bogus=1"], "run.bogus is not a setting"),
    (["sim.dt_s=0.015"], "sim.dt_s must be <="),
    (["run.max_heading_deg=400"], "run.max_heading_deg must be in (0, 360)"),
    (["vehicle.row_mass_kg=-3"], "vehicle.row_mass_kg must be"),
    (["vehicle.row_offsets_m=[-2.1,-1.5,1.1,2.1]"], "vehicle.row_offsets_m must be spaced"),
    (["run.radius_m=30,40"], "add -m"),
    (["hydra.run.dir=/etc/hostname/x"], "hydra.run.dir must be a folder this user can write"),
    (["stage=report", "report.source=/nonexistent"], "report.source must be an existing"),
    (["stage=index", "index.source=/nonexistent"], "index.source must be an existing"),
    (["stage=fit", "fit.source=/nonexistent"], "fit.source must be an existing"),
])
def test_user_errors_are_one_line_before_anything_runs(tmp_path, overrides, needle):
    run_dir = [] if any(o.startswith("hydra.run.dir") for o in overrides) else [
        f"hydra.run.dir={tmp_path / 'job'}"]
    proc = run_pipeline(*overrides, *run_dir, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [f"error: {proc.stderr.strip()[7:]}"]
    assert needle in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "job").exists()


def test_a_bad_job_in_a_sweep_refuses_the_whole_sweep_before_it_starts(tmp_path):
    proc = run_pipeline("-m", "stage=simulate", "run.radius_m=30,-5",
                        f"hydra.sweep.dir={tmp_path / 'sweep'}", timeout=120)
    assert proc.returncode == 2 and "run.radius_m must be in [1, 10000] m, got -5" in proc.stderr
    assert not (tmp_path / "sweep").exists()


@pytest.mark.parametrize("stage", ["fit", "report"])
def test_a_source_without_usable_runs_is_refused_in_one_line(tmp_path, stage):
    empty = tmp_path / "empty_sweep"
    (empty / "basic_right_r30_v0.7").mkdir(parents=True)  # a run folder that never finished
    out = tmp_path / "job"
    proc = run_pipeline(f"stage={stage}", f"{stage}.source={empty}",
                        f"hydra.run.dir={out}", timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1 and f"{stage}.source" in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_a_study_whose_runs_fail_exits_non_zero_naming_them(tmp_path):
    proc = run_pipeline("study.radii_m=[30,40]", "log=off",
                        "sim.max_tilt_deg=0.001", f"hydra.run.dir={tmp_path}",
                        timeout=300)
    assert proc.returncode != 0
    assert "these runs did not complete" in proc.stderr
    assert "basic_right_r30_v0.7" in proc.stderr and "tipped" in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("error: fit.source")
