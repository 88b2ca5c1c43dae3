"""MCAP sink: one run as an .mcap file that Foxglove and `rerun run.mcap` both open.

The 3D content uses Foxglove's well-known schemas in protobuf encoding: Foxglove reads them,
and rerun's MCAP loader decodes protobuf (it turns ``foxglove.FrameTransform`` into transforms;
the rest it keeps as decoded protobuf fields). Rerun has no JSON decoder, so the plain-number
channels (vehicle state, theta samples) are JSON with a JSON schema, which Foxglove plots
directly and rerun keeps as raw messages. Topics mirror the Rerun sink's entity tree with a
leading slash. Message times are simulation time in nanoseconds. The only module that imports
mcap and the Foxglove schemas.
"""

from __future__ import annotations

import json
import math
import typing

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import register_schema

from frtv_dart.record import RunRecord
from pipeline.sinks import common

WORLD_FRAME = "world"
VEHICLE_FRAME = "vehicle"
ROW_FRAME = "row_{i}"

VEHICLE_TOPIC = "/" + common.VEHICLE
ROW_TOPIC = "/" + common.ROW
BOXES_TOPIC = f"/{common.VEHICLE}/boxes"
IDEAL_PATH_TOPIC = "/" + common.IDEAL_PATH
ACTUAL_PATH_TOPIC = "/" + common.ACTUAL_PATH
SAMPLES_TOPIC = "/" + common.SAMPLES
STATE_TOPIC = f"/{common.PLOTS}/state"
SAMPLES_TABLE_TOPIC = f"/{common.PLOTS}/samples"

CONFIG_METADATA = "config"

STATE_COLUMNS = ["t_s", "speed_m_s", "yaw_rate_deg_s", "heading_deg", "theta_deg", "roll_deg",
                 "pitch_deg"]
ERROR_FIELD = "error_mm"

_BODY_RGBA = (0.78, 0.78, 0.78, 0.5)
_ROW_RGBA = [(0.12, 0.47, 0.71, 1.0), (0.17, 0.63, 0.17, 1.0), (0.84, 0.15, 0.16, 1.0),
             (0.58, 0.40, 0.74, 1.0)]
_IDEAL_RGBA = (0.0, 0.63, 0.0, 1.0)
_ACTUAL_RGBA = (0.86, 0.24, 0.0, 1.0)
_SAMPLE_RGBA = (0.0, 0.35, 0.78, 1.0)
_LINE_PX = 3.0
_SAMPLE_DIAMETER_M = 0.3


def write_mcap(record: RunRecord, stream: typing.BinaryIO,
               rate_hz: float | None = None) -> dict[str, int]:
    """Write one run as MCAP into an open binary stream; return message count per topic."""
    config = record.config
    rows = common.log_rows(record.trajectory, rate_hz)
    n_rows = len(common.row_boxes(config))
    row_cols = [f"row_{i}_{what}" for i in range(1, n_rows + 1)
                for what in ("cmd_rad_s", "actual_rad_s", "torque_n_m")]
    state_fields = STATE_COLUMNS + row_cols + [ERROR_FIELD]
    sample_fields = ["t_s"] + list(record.samples.columns)

    # Messages are collected as (time_ns, topic, bytes) and written in time order, so that
    # every chunk covers a contiguous time span (rerun's `mcap check` flags disorder).
    messages: list[tuple[int, str, bytes]] = []
    messages += _static_messages(record, n_rows)
    messages += _vehicle_transforms(rows)
    state = np.column_stack([rows[STATE_COLUMNS + row_cols].to_numpy(dtype=float),
                             np.asarray(common.error_series_mm(record, rows), dtype=float)])
    messages += _json_rows(STATE_TOPIC, rows["t_s"].to_numpy(dtype=float), state_fields, state)
    sample_t_s = _crossing_times_s(record)
    samples = np.column_stack([sample_t_s, record.samples.to_numpy(dtype=float)])
    messages += _json_rows(SAMPLES_TABLE_TOPIC, sample_t_s, sample_fields, samples)
    messages.sort(key=lambda m: m[0])  # stable: same-time messages keep their order

    writer = Writer(stream, compression=CompressionType.ZSTD)
    writer.start(profile="", library="frtv-dart mcap_sink")
    channels = _register_channels(writer, n_rows, state_fields, sample_fields)
    counts = dict.fromkeys(channels, 0)
    for time_ns, topic, data in messages:
        writer.add_message(channels[topic], log_time=time_ns, data=data, publish_time=time_ns)
        counts[topic] += 1
    writer.add_metadata(CONFIG_METADATA, config_metadata(record))
    # Leaves the stream open: the caller owns it.
    writer.finish()
    return counts


def config_metadata(record: RunRecord) -> dict[str, str]:
    """The resolved config flattened to ``section.key`` -> string, plus the run's outcome."""
    flat: dict[str, str] = {}

    def walk(prefix: str, value) -> None:
        if isinstance(value, dict):
            for key, sub in value.items():
                walk(f"{prefix}.{key}" if prefix else str(key), sub)
        else:
            # MCAP metadata is string to string: strings as they are, the rest as JSON.
            flat[prefix] = value if isinstance(value, str) else json.dumps(value)

    walk("", record.config)
    flat.update(status=record.status, reason=record.reason,
                sim_time_s=json.dumps(record.sim_time_s), steps=json.dumps(record.steps),
                wall_s=json.dumps(record.wall_s))
    return flat


def _register_channels(writer: Writer, n_rows: int, state_fields: list[str],
                       sample_fields: list[str]) -> dict[str, int]:
    """One channel per topic; each protobuf schema registered once and shared."""
    transform_schema = register_schema(writer, FrameTransform)
    scene_schema = register_schema(writer, SceneUpdate)
    state_schema = _register_json_schema(writer, "frtv.VehicleState", state_fields)
    sample_schema = _register_json_schema(writer, "frtv.ThetaSample", sample_fields)
    plan = ([(VEHICLE_TOPIC, transform_schema)]
            + [(ROW_TOPIC.format(i=i), transform_schema) for i in range(1, n_rows + 1)]
            + [(BOXES_TOPIC, scene_schema), (IDEAL_PATH_TOPIC, scene_schema),
               (ACTUAL_PATH_TOPIC, scene_schema), (SAMPLES_TOPIC, scene_schema)])
    channels = {topic: writer.register_channel(topic, MessageEncoding.Protobuf, schema)
                for topic, schema in plan}
    channels[STATE_TOPIC] = writer.register_channel(STATE_TOPIC, MessageEncoding.JSON,
                                                    state_schema)
    channels[SAMPLES_TABLE_TOPIC] = writer.register_channel(SAMPLES_TABLE_TOPIC,
                                                            MessageEncoding.JSON, sample_schema)
    return channels


def _register_json_schema(writer: Writer, name: str, fields: list[str]) -> int:
    """A flat object of numbers (null where not finite); the field names carry the units."""
    schema = {"$schema": "http://json-schema.org/draft-07/schema#", "title": name,
              "type": "object", "required": fields,
              "properties": {f: {"type": ["number", "null"]} for f in fields}}
    return writer.register_schema(name, SchemaEncoding.JSONSchema, json.dumps(schema).encode())


def _static_messages(record: RunRecord, n_rows: int) -> list[tuple[int, str, bytes]]:
    """What does not change in time, once at t=0.

    Both viewers hold the latest message per topic (Foxglove backfills it on seek, rerun
    queries latest-at), so one message at t=0 holds for the whole run; repeating the constant
    row mounts every tick would only grow the file.
    """
    config = record.config
    out = []
    for i in range(1, n_rows + 1):
        mount = FrameTransform(parent_frame_id=VEHICLE_FRAME, child_frame_id=ROW_FRAME.format(i=i))
        mount.timestamp.FromNanoseconds(0)
        _set_xyz(mount.translation, common.row_origin_m(config, i))
        mount.rotation.w = 1.0
        out.append((0, ROW_TOPIC.format(i=i), mount.SerializeToString()))

    # frame_locked: the boxes move with their frames instead of staying where first drawn.
    body = common.body_box(config)
    entities = [_box_entity(body, VEHICLE_FRAME, _BODY_RGBA)]
    for i, box in enumerate(common.row_boxes(config), start=1):
        rgba = _ROW_RGBA[(i - 1) % len(_ROW_RGBA)]
        entities.append(_box_entity(box, ROW_FRAME.format(i=i), rgba))
    out.append((0, BOXES_TOPIC, SceneUpdate(entities=entities).SerializeToString()))

    # The whole actual path at once, as the Rerun sink does: a strip growing every tick would
    # cost O(n^2) points.
    for topic, name, points, rgba in [
            (IDEAL_PATH_TOPIC, "ideal", common.ideal_path_m(config), _IDEAL_RGBA),
            (ACTUAL_PATH_TOPIC, "actual", common.actual_path_m(record.trajectory), _ACTUAL_RGBA)]:
        entity = _entity(name, WORLD_FRAME)
        line = entity.lines.add(type=LinePrimitive.LINE_STRIP, thickness=_LINE_PX,
                                scale_invariant=True, color=_color(rgba))
        line.pose.orientation.w = 1.0
        for x, y, z in points.tolist():
            line.points.add(x=x, y=y, z=z)
        out.append((0, topic, SceneUpdate(entities=[entity]).SerializeToString()))

    samples = _entity("samples", WORLD_FRAME)
    for x, y, z in common.sample_points_m(record).tolist():
        sphere = samples.spheres.add(color=_color(_SAMPLE_RGBA))
        _set_xyz(sphere.pose.position, (x, y, z))
        sphere.pose.orientation.w = 1.0
        _set_xyz(sphere.size, (_SAMPLE_DIAMETER_M,) * 3)
    out.append((0, SAMPLES_TOPIC, SceneUpdate(entities=[samples]).SerializeToString()))
    return out


def _vehicle_transforms(rows) -> list[tuple[int, str, bytes]]:
    """world -> vehicle at every logged row; one message object reused (cheap per row)."""
    msg = FrameTransform(parent_frame_id=WORLD_FRAME, child_frame_id=VEHICLE_FRAME)
    t, r, q = msg.timestamp, msg.translation, msg.rotation
    out = []
    for time_ns, x, y, z, qx, qy, qz, qw in zip(
            _to_ns(rows["t_s"].to_numpy(dtype=float)),
            *rows[["x_m", "y_m", "z_m", "qx", "qy", "qz", "qw"]].to_numpy(dtype=float).T.tolist()):
        t.FromNanoseconds(time_ns)
        r.x, r.y, r.z = x, y, z
        q.x, q.y, q.z, q.w = qx, qy, qz, qw
        out.append((time_ns, VEHICLE_TOPIC, msg.SerializeToString()))
    return out


def _json_rows(topic: str, t_s: np.ndarray, fields: list[str],
               values: np.ndarray) -> list[tuple[int, str, bytes]]:
    """One JSON object per row of values; NaN/inf become null, as JSON has no such numbers."""
    table = values.tolist()
    if not np.isfinite(values).all():
        table = [[v if math.isfinite(v) else None for v in row] for row in table]
    dumps = json.JSONEncoder(allow_nan=False, separators=(",", ":")).encode
    return [(time_ns, topic, dumps(dict(zip(fields, row))).encode())
            for time_ns, row in zip(_to_ns(t_s), table)]


def _crossing_times_s(record: RunRecord) -> np.ndarray:
    """When the vehicle first reached each sampled theta, interpolated on the full trajectory."""
    traj = record.trajectory
    theta_deg = record.samples["theta_deg"].to_numpy(dtype=float)
    if len(traj) == 0:
        return np.zeros(len(theta_deg))
    # Running maximum: theta as a non-decreasing function of time, so interp finds the first
    # crossing even if theta wobbles back.
    reached_deg = np.maximum.accumulate(traj["theta_deg"].to_numpy(dtype=float))
    return np.interp(theta_deg, reached_deg, traj["t_s"].to_numpy(dtype=float))


def _to_ns(t_s: np.ndarray) -> list[int]:
    """Seconds to integer nanoseconds, rounded (not truncated: 0.05 s is 50_000_000 ns)."""
    return np.rint(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64).tolist()


def _entity(entity_id: str, frame_id: str) -> SceneEntity:
    entity = SceneEntity(id=entity_id, frame_id=frame_id, frame_locked=True)
    entity.timestamp.FromNanoseconds(0)
    return entity


def _box_entity(box: common.Box, frame_id: str, rgba) -> SceneEntity:
    entity = _entity(box.name, frame_id)
    cube = entity.cubes.add(color=_color(rgba))
    _set_xyz(cube.pose.position, box.centre_m)
    cube.pose.orientation.w = 1.0
    _set_xyz(cube.size, box.size_m)
    return entity


def _color(rgba) -> Color:
    r, g, b, a = rgba
    return Color(r=r, g=g, b=b, a=a)


def _set_xyz(target, xyz) -> None:
    target.x, target.y, target.z = (float(v) for v in xyz)
