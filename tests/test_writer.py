"""The log writer: a helper process that writes logs and summaries, and its fallback."""

import json

import pytest

from frtv_dart.params import GroundParams, RunParams, SimParams, VehicleParams
from frtv_dart.simulate import simulate
from frtv_dart.steering import BasicSteering
from pipeline import runs
from pipeline.config import LogConfig
from pipeline.sinks import writer

FILES = {"trajectory": runs.TRAJECTORY_FILE, "samples": runs.SAMPLES_FILE}


@pytest.fixture(scope="module")
def record():
    vehicle, run = VehicleParams(), RunParams(max_heading_deg=10.0)
    return simulate(vehicle, GroundParams(), SimParams(), run, BasicSteering(vehicle, run))


@pytest.fixture
def helper():
    writer.start()
    yield writer._helper
    writer.drain()
    writer._give_up()


def _assert_whole(folder, record):
    summary = json.loads((folder / runs.SUMMARY_FILE).read_text())
    assert summary["files"] == {**FILES, "mcap": runs.MCAP_FILE, "rerun": runs.RRD_FILE}
    assert summary["config_hash"] == runs.config_hash(record.config)
    assert summary["log_wall_s"] > 0
    for name in (runs.MCAP_FILE, runs.RRD_FILE):
        assert (folder / name).stat().st_size > 0
    assert not list(folder.glob(".*.partial"))


def test_the_helper_writes_logs_then_the_summary_and_drain_waits_for_it(tmp_path, record, helper):
    folders = [tmp_path / f"run{k}" for k in range(3)]
    for folder in folders:
        folder.mkdir()
        writer.finish(record, folder, LogConfig(), FILES)
    assert helper.pending  # handed over, not written by this process
    writer.drain()
    assert not helper.pending
    for folder in folders:
        _assert_whole(folder, record)


def test_runs_are_written_here_when_the_helper_dies(tmp_path, record, helper):
    helper._process.kill()
    helper._process.join()
    folder = tmp_path / "run"
    folder.mkdir()
    writer.finish(record, folder, LogConfig(), FILES)
    writer.drain()
    _assert_whole(folder, record)


def test_without_a_helper_finish_writes_at_once(tmp_path, record):
    assert writer._helper is None
    writer.finish(record, tmp_path, LogConfig(mcap=False, rerun=False), FILES)
    summary = json.loads((tmp_path / runs.SUMMARY_FILE).read_text())
    assert summary["files"] == FILES and summary["status"] == record.status
