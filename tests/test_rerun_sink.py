"""The Rerun sink, read back with rerun's own .rrd reader (no viewer, no mocks)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest
from rerun.chunk import RrdReader

from frtv_dart.params import GroundParams, RunParams, SimParams, VehicleParams
from frtv_dart.simulate import simulate
from frtv_dart.steering import BasicSteering
from pipeline.sinks import common
from pipeline.sinks.rerun_sink import APPLICATION_ID, write_rrd


@pytest.fixture(scope="module")
def record():
    """A real, short run (10 deg of heading, about 0.3 s to simulate)."""
    v, g = VehicleParams(), GroundParams()
    r = RunParams(max_heading_deg=10.0)
    return simulate(v, g, SimParams(), r, BasicSteering(v, r))


def read_chunks(path) -> dict[str, list]:
    """The recording's chunks by entity path (without the leading slash)."""
    chunks = defaultdict(list)
    for chunk in RrdReader(path).stream().to_chunks():
        chunks[chunk.entity_path.lstrip("/")].append(chunk)
    return chunks


def column(chunks, entity: str, component: str, static: bool = False) -> list:
    """One component's values over all of an entity's (static or timed) chunks."""
    values = []
    for chunk in chunks[entity]:
        batch = chunk.to_record_batch()
        if chunk.is_static == static and component in batch.schema.names:
            values += batch.column(component).to_pylist()
    return values


def test_entities_and_stores(record, tmp_path):
    path = tmp_path / "run.rrd"
    write_rrd(record, path)
    chunks = read_chunks(path)
    expected = [common.VEHICLE, common.ACTUAL_PATH, common.IDEAL_PATH, common.SAMPLES,
                "plots/error_mm", "plots/heading_deg", "plots/yaw_rate_deg_s"]
    expected += [common.ROW.format(i=i) for i in range(1, 5)]
    expected += [f"plots/row_speed_rad_s/row_{i}_{w}" for i in range(1, 5) for w in ("cmd", "actual")]
    assert set(expected) <= set(chunks)
    reader = RrdReader(path)
    (rec,) = reader.recordings()
    assert rec.application_id == APPLICATION_ID
    # The layout travels with the file, in the same application.
    assert [b.application_id for b in reader.blueprints()] == [APPLICATION_ID]
    assert column(chunks, "__properties", "RecordingInfo:name", static=True) == [["basic_right_r30_v0.7"]]


def test_time_series_match_the_trajectory(record, tmp_path):
    path = tmp_path / "run.rrd"
    write_rrd(record, path)
    chunks = read_chunks(path)
    rows = common.log_rows(record.trajectory, None)
    heading = [v[0] for v in column(chunks, "plots/heading_deg", "Scalars:scalars")]
    assert len(heading) == len(rows) == len(record.trajectory)
    np.testing.assert_allclose(heading, rows["heading_deg"])
    times_s = [t.total_seconds() for t in column(chunks, "plots/heading_deg", "sim_time")]
    np.testing.assert_allclose(times_s, rows["t_s"], atol=1e-9)
    error = [v[0] for v in column(chunks, "plots/error_mm", "Scalars:scalars")]
    np.testing.assert_allclose(error, common.error_series_mm(record, rows))
    speed = [v[0] for v in column(chunks, "plots/row_speed_rad_s/row_3_actual", "Scalars:scalars")]
    np.testing.assert_allclose(speed, rows["row_3_actual_rad_s"])
    translation = np.array([v[0] for v in column(chunks, common.VEHICLE, "Transform3D:translation")])
    np.testing.assert_allclose(translation[:, 0], rows["x_m"], rtol=1e-6, atol=1e-6)  # float32
    quaternion = np.array([v[0] for v in column(chunks, common.VEHICLE, "Transform3D:quaternion")])
    np.testing.assert_allclose(quaternion, rows[["qx", "qy", "qz", "qw"]], atol=1e-6)


def test_rate_hz_thins_the_rows(record, tmp_path):
    path = tmp_path / "run_5hz.rrd"
    write_rrd(record, path, rate_hz=5.0)
    chunks = read_chunks(path)
    rows = common.log_rows(record.trajectory, 5.0)
    heading = [v[0] for v in column(chunks, "plots/heading_deg", "Scalars:scalars")]
    assert len(heading) == len(rows) < len(record.trajectory)
    np.testing.assert_allclose(heading, rows["heading_deg"])
    assert len(column(chunks, common.VEHICLE, "Transform3D:translation")) == len(rows)


def test_static_scene(record, tmp_path):
    path = tmp_path / "run.rrd"
    write_rrd(record, path)
    chunks = read_chunks(path)
    (points,) = column(chunks, common.SAMPLES, "Points3D:positions", static=True)
    assert len(points) == len(record.samples)
    (labels,) = column(chunks, common.SAMPLES, "Points3D:labels", static=True)
    assert labels == [f"{t:g}°" for t in record.samples["theta_deg"]]
    ((actual,),) = column(chunks, common.ACTUAL_PATH, "LineStrips3D:strips", static=True)
    assert len(actual) == len(record.trajectory)
    ((origin,),) = column(chunks, common.ROW.format(i=1), "Transform3D:translation", static=True)
    np.testing.assert_allclose(origin, common.row_origin_m(record.config, 1))


def test_same_run_same_recording_id_and_name_override(record, tmp_path):
    ids = []
    for name in ("a.rrd", "b.rrd"):
        write_rrd(record, tmp_path / name)
        ids.append(RrdReader(tmp_path / name).recordings()[0].recording_id)
    assert ids[0] == ids[1]
    write_rrd(record, tmp_path / "c.rrd", recording_name="sweep_point_3")
    chunks = read_chunks(tmp_path / "c.rrd")
    assert column(chunks, "__properties", "RecordingInfo:name", static=True) == [["sweep_point_3"]]
    assert RrdReader(tmp_path / "c.rrd").recordings()[0].recording_id != ids[0]
