"""Rerun sink: one run as an .rrd file that `rerun run.rrd` replays on a "sim_time" timeline.

Every run uses the same application id, so the runs of a sweep opened together
(`rerun a.rrd b.rrd`) land in one application and can be compared; the recording name tells
them apart. The only module that imports rerun.
"""

from __future__ import annotations

import json
import pathlib
import uuid

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from frtv_dart.record import RunRecord
from pipeline.sinks import common

APPLICATION_ID = "frtv-dart"
TIMELINE = "sim_time"

ERROR_PLOT = f"{common.PLOTS}/error_mm"
HEADING_PLOT = f"{common.PLOTS}/heading_deg"
YAW_RATE_PLOT = f"{common.PLOTS}/yaw_rate_deg_s"
ROW_SPEED_PLOTS = f"{common.PLOTS}/row_speed_rad_s"

# A fixed namespace so that the same run always gets the same recording id.
_ID_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_OID, "frtv-dart.rerun-recording")

_ROW_COLOURS = [(31, 119, 180), (44, 160, 44), (214, 39, 40), (148, 103, 189)]


def default_recording_name(config: dict) -> str:
    """The run's short name from its config, e.g. ``basic_right_r30_v0.7``."""
    run = config["run"]
    return (f"{config['steering']['law']}_{run['direction']}"
            f"_r{run['radius_m']:g}_v{run['speed_m_s']:g}")


def recording_id(config: dict, recording_name: str) -> str:
    """A recording id that depends only on the config and name (same run, same id)."""
    key = json.dumps({"name": recording_name, "config": config}, sort_keys=True, default=str)
    return str(uuid.uuid5(_ID_NAMESPACE, key))


def blueprint() -> rrb.Blueprint:
    """The layout: the 3D world on the left, error / heading and yaw rate / row speeds on the right."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="world", origin=common.WORLD),
            rrb.Vertical(
                rrb.TimeSeriesView(name="error (mm)", origin=ERROR_PLOT),
                rrb.TimeSeriesView(name="heading (deg), yaw rate (deg/s)",
                                   origin=common.PLOTS, contents=[HEADING_PLOT, YAW_RATE_PLOT]),
                rrb.TimeSeriesView(name="row speeds (rad/s)", origin=ROW_SPEED_PLOTS),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def write_rrd(record: RunRecord, path: pathlib.Path, rate_hz: float | None = None,
              recording_name: str | None = None) -> None:
    """Write one run as a Rerun recording file that `rerun path` replays."""
    name = recording_name or default_recording_name(record.config)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(record.config, name))
    # The file sink goes first so that nothing logged below is buffered elsewhere.
    rec.save(pathlib.Path(path))
    try:
        rec.send_recording_name(name)
        rec.send_blueprint(blueprint(), make_active=True, make_default=True)
        _log_static(rec, record)
        _log_series(rec, record, common.log_rows(record.trajectory, rate_hz))
        rec.flush()
    finally:
        # Dropping the file sink writes the footer and closes the file.
        rec.disconnect()


def _log_static(rec: rr.RecordingStream, record: RunRecord) -> None:
    """What does not change in time: the boxes, the rows' mounts, the paths, the samples."""
    config = record.config
    # The start frame is x right, y forward, z up; tells the 3D view which way is up.
    rec.log(common.WORLD, rr.ViewCoordinates.RFU, static=True)
    body = common.body_box(config)
    rec.log(common.VEHICLE, rr.Boxes3D(centers=[body.centre_m], sizes=[body.size_m],
                                       colors=[(200, 200, 200, 120)], fill_mode="solid",
                                       labels=[body.name]), static=True)
    for i, box in enumerate(common.row_boxes(config), start=1):
        entity = common.ROW.format(i=i)
        rec.log(entity, rr.Transform3D(translation=common.row_origin_m(config, i)), static=True)
        rec.log(entity, rr.Boxes3D(centers=[box.centre_m], sizes=[box.size_m],
                                   colors=[_ROW_COLOURS[(i - 1) % len(_ROW_COLOURS)]],
                                   fill_mode="solid", labels=[box.name]), static=True)
    rec.log(common.IDEAL_PATH, rr.LineStrips3D([common.ideal_path_m(config)], colors=[(0, 160, 0)],
                                               labels=["ideal"]), static=True)
    # The whole path at once: one strip, not one per time step (a growing strip is O(n^2)).
    rec.log(common.ACTUAL_PATH, rr.LineStrips3D([common.actual_path_m(record.trajectory)],
                                                colors=[(220, 60, 0)], labels=["actual"]),
            static=True)
    labels = [f"{theta:g}°" for theta in record.samples["theta_deg"]]
    rec.log(common.SAMPLES, rr.Points3D(common.sample_points_m(record), labels=labels,
                                        radii=0.15, colors=[(0, 90, 200)]), static=True)
    # Series names and units shown in the plot legends.
    for entity, label in [(ERROR_PLOT, "error (mm)"), (HEADING_PLOT, "heading (deg)"),
                          (YAW_RATE_PLOT, "yaw rate (deg/s)")]:
        rec.log(entity, rr.SeriesLines(names=label), static=True)
    for i in range(1, len(config["vehicle"]["row_offsets_m"]) + 1):
        for what in ("cmd", "actual"):
            rec.log(f"{ROW_SPEED_PLOTS}/row_{i}_{what}",
                    rr.SeriesLines(names=f"row {i} {what}",
                                   colors=_ROW_COLOURS[(i - 1) % len(_ROW_COLOURS)],
                                   widths=1.0 if what == "cmd" else 2.0), static=True)


def _log_series(rec: rr.RecordingStream, record: RunRecord, rows) -> None:
    """What changes in time, one column per entity (one call each, not one per row)."""
    if len(rows) == 0:
        return
    times = [rr.TimeColumn(TIMELINE, duration=rows["t_s"].to_numpy(dtype=float))]
    rec.send_columns(common.VEHICLE, indexes=times, columns=rr.Transform3D.columns(
        translation=rows[["x_m", "y_m", "z_m"]].to_numpy(dtype=float),
        quaternion=rows[["qx", "qy", "qz", "qw"]].to_numpy(dtype=float)))  # rerun is xyzw too

    def scalars(entity: str, values) -> None:
        rec.send_columns(entity, indexes=times,
                         columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))

    scalars(ERROR_PLOT, common.error_series_mm(record, rows))
    scalars(HEADING_PLOT, rows["heading_deg"])
    scalars(YAW_RATE_PLOT, rows["yaw_rate_deg_s"])
    for i in range(1, len(record.config["vehicle"]["row_offsets_m"]) + 1):
        scalars(f"{ROW_SPEED_PLOTS}/row_{i}_cmd", rows[f"row_{i}_cmd_rad_s"])
        scalars(f"{ROW_SPEED_PLOTS}/row_{i}_actual", rows[f"row_{i}_actual_rad_s"])
