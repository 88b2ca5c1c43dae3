"""One run from the command line, into the directory Hydra gives the job."""

import json
import subprocess

import numpy as np
import pandas as pd

from frtv_dart.metrics import SAMPLE_COLUMNS
from frtv_dart.record import TRAJECTORY_COLUMNS
from tests.conftest import ROOT, pipeline_command, run_pipeline


def test_simulate_stage_writes_its_three_files(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        pipeline_command("stage=simulate", "steering=basic", "run.radius_m=30",
                         "run.speed_m_s=0.7", "run.max_heading_deg=10", f"hydra.run.dir={out}"),
        capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result_lines = [line for line in proc.stdout.splitlines() if "error at" in line]
    assert len(result_lines) == 1 and "completed" in result_lines[0]

    traj = pd.read_parquet(out / "trajectory.parquet")
    assert list(traj.columns) == TRAJECTORY_COLUMNS
    assert traj["theta_deg"].iloc[-1] >= 10.0
    samples = pd.read_csv(out / "samples.csv")
    assert list(samples.columns) == SAMPLE_COLUMNS
    assert samples["theta_deg"].tolist() == [0.0, 5.0, 10.0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["steps"] > 0 and summary["wall_s"] > 0
    assert summary["config"]["run"]["radius_m"] == 30.0
    assert summary["config"]["steering"]["law"] == "basic"
    assert np.isclose(summary["sim_time_s"], traj["t_s"].iloc[-1])
    assert summary["files"] == {"trajectory": "trajectory.parquet", "samples": "samples.csv",
                                "mcap": "run.mcap", "rerun": "run.rrd"}
    assert (out / "run.mcap").stat().st_size > 0 and (out / "run.rrd").stat().st_size > 0
    assert not list(out.glob(".*.partial"))


def test_logs_can_be_switched_off_per_format(tmp_path):
    out = tmp_path / "run"
    proc = run_pipeline("stage=simulate", "run.max_heading_deg=5", "log.mcap=false",
                        f"hydra.run.dir={out}", timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (out / "run.rrd").is_file() and not (out / "run.mcap").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert "mcap" not in summary["files"] and summary["files"]["rerun"] == "run.rrd"
