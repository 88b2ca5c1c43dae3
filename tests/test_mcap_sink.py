"""The MCAP sink, read back with mcap's own reader and protobuf decoder (and rerun's converter)."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from frtv_dart.params import GroundParams, RunParams, SimParams, VehicleParams
from frtv_dart.simulate import simulate
from frtv_dart.steering import BasicSteering
from pipeline.sinks import common, mcap_sink
from pipeline.sinks.mcap_sink import write_mcap

ROW_TOPICS = [f"/world/vehicle/row_{i}" for i in range(1, 5)]
EXPECTED_TOPICS = {"/world/vehicle", *ROW_TOPICS, "/world/vehicle/boxes", "/world/paths/ideal",
                   "/world/paths/actual", "/world/samples", "/plots/state", "/plots/samples"}


@pytest.fixture(scope="module")
def record():
    v, g = VehicleParams(), GroundParams()
    r = RunParams(max_heading_deg=10.0)
    return simulate(v, g, SimParams(), r, BasicSteering(v, r))


def _write(record, rate_hz=None):
    buf = io.BytesIO()
    counts = write_mcap(record, buf, rate_hz=rate_hz)
    return buf, counts


def _reader(stream):
    stream.seek(0)
    return make_reader(stream, decoder_factories=[DecoderFactory()])


def _decoded(stream, topic):
    """(message record, decoded protobuf) on one topic, in file order."""
    messages = _reader(stream).iter_decoded_messages(topics=[topic])
    return [(msg, proto) for _, _, msg, proto in messages]


def _json(stream, topic):
    """(message record, decoded JSON) on one topic."""
    messages = _reader(stream).iter_messages(topics=[topic])
    return [(msg, json.loads(msg.data)) for _, _, msg in messages]


def _ns(t_s):
    return np.rint(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64).tolist()


def test_topics_counts_and_encodings(record):
    buf, counts = _write(record)
    summary = _reader(buf).get_summary()
    assert summary is not None
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == EXPECTED_TOPICS == set(counts)
    # The returned counts are what the file's own statistics say.
    assert {topic: summary.statistics.channel_message_counts.get(c.id, 0)
            for topic, c in channels.items()} == counts
    n = len(record.trajectory)
    assert counts["/world/vehicle"] == counts["/plots/state"] == n
    assert all(counts[t] == 1 for t in ROW_TOPICS)
    assert counts["/plots/samples"] == len(record.samples)
    for topic in ("/world/vehicle", *ROW_TOPICS):
        assert summary.schemas[channels[topic].schema_id].name == "foxglove.FrameTransform"
        assert channels[topic].message_encoding == "protobuf"
    for topic in ("/world/vehicle/boxes", "/world/paths/ideal", "/world/paths/actual",
                  "/world/samples"):
        assert summary.schemas[channels[topic].schema_id].name == "foxglove.SceneUpdate"
    for topic in ("/plots/state", "/plots/samples"):
        assert channels[topic].message_encoding == "json"
        assert summary.schemas[channels[topic].schema_id].encoding == "jsonschema"


def test_rate_hz_decimates(record):
    _, full = _write(record)
    _, slow = _write(record, rate_hz=5.0)
    expected = len(common.log_rows(record.trajectory, 5.0))
    assert slow["/world/vehicle"] == slow["/plots/state"] == expected < full["/world/vehicle"]
    assert slow["/plots/samples"] == full["/plots/samples"] == len(record.samples)


def test_vehicle_transforms_follow_the_trajectory(record):
    rows = common.log_rows(record.trajectory, 5.0)
    buf, _ = _write(record, rate_hz=5.0)
    messages = _decoded(buf, "/world/vehicle")
    assert [m.log_time for m, _ in messages] == _ns(rows["t_s"])
    assert [m.publish_time for m, _ in messages] == _ns(rows["t_s"])
    got = np.array([[p.translation.x, p.translation.y, p.translation.z,
                     p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w] for _, p in messages])
    np.testing.assert_allclose(got, rows[["x_m", "y_m", "z_m", "qx", "qy", "qz", "qw"]].to_numpy())
    _, first = messages[0]
    assert (first.parent_frame_id, first.child_frame_id) == ("world", "vehicle")
    assert [p.timestamp.ToNanoseconds() for _, p in messages] == _ns(rows["t_s"])


def test_rows_mounted_once_at_start(record):
    buf, _ = _write(record)
    for i, topic in enumerate(ROW_TOPICS, start=1):
        [(msg, p)] = _decoded(buf, topic)
        assert msg.log_time == 0
        assert (p.parent_frame_id, p.child_frame_id) == ("vehicle", f"row_{i}")
        np.testing.assert_allclose([p.translation.x, p.translation.y, p.translation.z],
                                   common.row_origin_m(record.config, i))
        assert (p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w) == (0, 0, 0, 1)


def test_scene_boxes_and_paths(record):
    buf, _ = _write(record)
    [(_, boxes)] = _decoded(buf, "/world/vehicle/boxes")
    frames = {e.id: e.frame_id for e in boxes.entities}
    assert frames == {"body": "vehicle", **{f"row_{i}": f"row_{i}" for i in range(1, 5)}}
    body = next(e for e in boxes.entities if e.id == "body").cubes[0]
    assert (body.size.x, body.size.y, body.size.z) == pytest.approx(
        common.body_box(record.config).size_m)
    [(_, actual)] = _decoded(buf, "/world/paths/actual")
    line = actual.entities[0].lines[0]
    assert actual.entities[0].frame_id == "world"
    np.testing.assert_allclose([[p.x, p.y, p.z] for p in line.points],
                               common.actual_path_m(record.trajectory))
    [(_, ideal)] = _decoded(buf, "/world/paths/ideal")
    assert len(ideal.entities[0].lines[0].points) == len(common.ideal_path_m(record.config))
    [(_, samples)] = _decoded(buf, "/world/samples")
    assert len(samples.entities[0].spheres) == len(record.samples)


def test_state_matches_trajectory(record):
    traj = record.trajectory
    buf, _ = _write(record)
    messages = _json(buf, "/plots/state")
    assert [m.log_time for m, _ in messages] == _ns(traj["t_s"])
    states = [s for _, s in messages]
    for column in ["t_s", "speed_m_s", "yaw_rate_deg_s", "heading_deg", "theta_deg",
                   "row_1_cmd_rad_s", "row_3_actual_rad_s", "row_4_torque_n_m"]:
        np.testing.assert_allclose([s[column] for s in states], traj[column], err_msg=column)
    np.testing.assert_allclose([s["error_mm"] for s in states],
                               common.error_series_mm(record, traj))
    # The JSON schema names exactly the fields the messages carry.
    summary = _reader(buf).get_summary()
    channel = next(c for c in summary.channels.values() if c.topic == "/plots/state")
    schema = json.loads(summary.schemas[channel.schema_id].data)
    assert set(schema["properties"]) == set(states[0])


def test_samples_at_their_crossing_times(record):
    traj = record.trajectory
    buf, _ = _write(record)
    messages = _json(buf, "/plots/samples")
    assert len(messages) == len(record.samples)
    samples = [s for _, s in messages]
    np.testing.assert_allclose([s["theta_deg"] for s in samples], record.samples["theta_deg"])
    np.testing.assert_allclose([s["error_mm"] for s in samples], record.samples["error_mm"])
    t_s = np.array([s["t_s"] for s in samples])
    assert [m.log_time for m, _ in messages] == _ns(t_s)
    assert t_s[0] == 0.0 and np.all(np.diff(t_s) > 0) and t_s[-1] <= traj["t_s"].iloc[-1]
    # At that time the trajectory's theta is the sample's theta (within one output step).
    theta_then = np.interp(t_s, traj["t_s"], traj["theta_deg"])
    np.testing.assert_allclose(theta_then, record.samples["theta_deg"], atol=0.05)


def test_metadata_holds_config_and_status(record):
    buf, _ = _write(record)
    [meta] = [m for m in _reader(buf).iter_metadata() if m.name == "config"]
    assert all(isinstance(v, str) for v in meta.metadata.values())
    assert float(meta.metadata["run.radius_m"]) == record.config["run"]["radius_m"]
    assert meta.metadata["run.direction"] == record.config["run"]["direction"]
    assert json.loads(meta.metadata["vehicle.row_offsets_m"]) == \
        record.config["vehicle"]["row_offsets_m"]
    assert meta.metadata["status"] == record.status
    assert meta.metadata == mcap_sink.config_metadata(record)


def test_file_is_indexed_and_zstd(record, tmp_path):
    path = tmp_path / "run.mcap"
    with open(path, "wb") as stream:
        counts = write_mcap(record, stream)
        assert not stream.closed  # the caller owns the stream
    with open(path, "rb") as stream:
        reader = _reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        assert summary.statistics.message_count == sum(counts.values())
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    assert times == sorted(times)  # written in time order
    assert times[-1] == _ns([record.trajectory["t_s"].iloc[-1]])[0]


def test_rerun_converts_it(record, tmp_path):
    rerun = Path(sys.executable).parent / "rerun"
    if not rerun.exists():
        pytest.skip("no rerun executable next to this interpreter")
    mcap, rrd = tmp_path / "run.mcap", tmp_path / "run.rrd"
    with open(mcap, "wb") as stream:
        write_mcap(record, stream)
    subprocess.run([str(rerun), "mcap", "convert", str(mcap), "-o", str(rrd)], check=True,
                   capture_output=True, timeout=120)
    subprocess.run([str(rerun), "rrd", "verify", str(rrd)], check=True, capture_output=True,
                   timeout=120)
    printed = subprocess.run([str(rerun), "rrd", "print", str(rrd)], check=True,
                             capture_output=True, text=True, timeout=120).stdout
    # rerun turned the Foxglove transforms into its own transforms on the same entity tree.
    assert "/world/vehicle" in printed and "Transform3D" in printed
