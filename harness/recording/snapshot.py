"""A PNG of a recording's 3-D view at one time, through Rerun's headless viewer."""

import warnings
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from harness.recording.recording import APP_ID


class UnreadableRecording(Exception):
    """The file is not a complete recording (truncated, or not an .rrd at all)."""


def snapshot_blueprint(path: Path, look_at=None, extent_m: float | None = None):
    """Write a blueprint (.rbl): the 3-D view alone, panels collapsed, the camera
    looking at ``look_at`` from the south-south-west and above, ``extent_m`` away."""
    eye = None
    if look_at is not None and extent_m:
        target = np.asarray(look_at, dtype=float)
        eye = rrb.EyeControls3D(
            position=(target + extent_m * np.array([-0.35, -1.1, 0.9])).tolist(), look_target=target.tolist(), eye_up=[0.0, 0.0, 1.0]
        )
    rrb.Blueprint(
        rrb.Spatial3DView(origin="/world", name="airspace (ENU)", eye_controls=eye),
        rrb.TimePanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TopPanel(state="collapsed"),
    ).save(APP_ID, str(path))


def static_scene(source: Path, target: Path, time_s: float | None):
    """A small recording of the 3-D scene at ``time_s`` (default: the end), all static.

    The headless viewer takes its screenshot before a large recording has
    streamed in, so the snapshot gets the scene alone: every static entity of
    ``/world`` plus the latest value at or before ``time_s`` of every temporal
    one, re-logged as static; trails (whose points the viewer accumulates over
    a time range) get every point of their range. Whole-flight paths are left
    out when a time is given. Returns the aircraft's centre and a viewing
    distance for the camera.
    """
    from rerun.chunk import RrdReader

    limit_ns = None if time_s is None else round(time_s * 1e9)
    static, latest = [], {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the reader's note on files without a footer: the error below says it
            chunks = list(RrdReader(str(source)).stream().to_chunks())
    except Exception as exc:  # noqa: BLE001 - the reader raises its own errors for damaged files
        raise UnreadableRecording(f"{source}: not a complete recording ({type(exc).__name__}: {exc})") from None
    trail_ns, trails = None, {}
    for chunk in chunks:
        if chunk.entity_path == "/__properties/recording" and "trail_s" in chunk.to_record_batch().schema.names:
            trail_ns = round(chunk.to_record_batch().column("trail_s").to_pylist()[0][0] * 1e9)
    if limit_ns is None and trail_ns is not None:  # the end: the last time anything was drawn
        limit_ns = max((max(c.to_record_batch().column("sim_time").cast("int64").to_pylist(), default=0) for c in chunks
                        if c.entity_path.startswith("/world") and not c.is_static and "sim_time" in c.to_record_batch().schema.names), default=0)
    for chunk in chunks:
        path = chunk.entity_path
        if not path.startswith("/world"):
            continue
        if chunk.is_static:
            if not (limit_ns is not None and path.startswith("/world/paths")):
                static.append(chunk)
            continue
        batch = chunk.to_record_batch()
        if "sim_time" not in batch.schema.names:
            continue
        times = np.array(batch.column("sim_time").cast("int64").to_pylist(), dtype=np.int64)
        if trail_ns is not None and "/trails" in path:
            shown = np.flatnonzero((times <= limit_ns) & (times >= limit_ns - trail_ns))
            for name in ("LineStrips3D:strips", "Points3D:positions"):
                if name in batch.schema.names:
                    values = batch.column(name)
                    trails.setdefault((path, name), []).extend(v for row in shown if values[int(row)].is_valid for v in values[int(row)].as_py())
            continue
        for name in batch.schema.names:
            if ":" not in name:
                continue
            values = batch.column(name)
            for row in range(len(times) - 1, -1, -1):
                if (limit_ns is None or times[row] <= limit_ns) and values[row].is_valid:
                    previous = latest.get((path, name))
                    if previous is None or previous[0] <= times[row]:
                        latest[(path, name)] = (times[row], values[row].as_py())
                    break
    by_entity: dict[str, dict] = {}
    for (path, name), (_, value) in latest.items():
        by_entity.setdefault(path, {})[name.split(":", 1)[1]] = value
    rec = rr.RecordingStream(APP_ID, recording_id="snapshot")
    rec.set_log_time_enabled(False)
    rec.save(str(target))
    rec.send_chunks(static)
    for (path, name), values in trails.items():
        if values:
            rec.log(path, rr.LineStrips3D(values) if name.startswith("LineStrips3D") else rr.Points3D(values), static=True)
    for path, fields in by_entity.items():
        if "translation" in fields:
            rec.log(path, rr.Transform3D(translation=fields["translation"][0], quaternion=rr.Quaternion(xyzw=fields["quaternion"][0])), static=True)
        elif "centers" in fields:
            rec.log(path, rr.Cylinders3D(**{k: v for k, v in fields.items() if k in ("centers", "colors", "lengths", "radii")}), static=True)
        elif "strips" in fields:
            rec.log(path, rr.LineStrips3D(fields["strips"]), static=True)
        elif "positions" in fields:  # a large fleet's agents
            rec.log(path, rr.Points3D(**{k: v for k, v in fields.items() if k in ("positions", "colors", "radii")}), static=True)
    rec.flush()
    rec.disconnect()
    centres = [f["translation"][0] for p, f in by_entity.items() if p.startswith("/world/aircraft/") and "translation" in f]
    centres = np.array(centres + [q for p, f in by_entity.items() if p == "/world/fleet" and "positions" in f for q in f["positions"]])
    if len(centres) == 0:
        return None, None
    look_at = centres.mean(axis=0)
    return look_at, max(float(np.linalg.norm(centres - look_at, axis=1).max()) * 2.5, 1.0)
