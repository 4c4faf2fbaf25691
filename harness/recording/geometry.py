"""What the recordings draw with: timelines, attitude quaternions, planforms, sensor wedges."""

import numpy as np
import rerun as rr


def sim_time(tick, tick_rate_hz: int):
    """Integer ticks to the nearest nanosecond (1/120 s is not a whole number of them)."""
    return np.rint(np.asarray(tick, dtype=np.float64) * 1e9 / tick_rate_hz).astype("timedelta64[ns]")


def time_columns(ticks, tick_rate_hz: int):
    """The two timelines of every sent column: sim_time and tick."""
    return [rr.TimeColumn("sim_time", duration=sim_time(ticks, tick_rate_hz)), rr.TimeColumn("tick", sequence=ticks)]


def quaternion_xyzw(yaw_rad, pitch_rad, roll_rad):
    """Body (x forward, y left, z up) to ENU: R = Rz(yaw) Ry(-pitch) Rx(roll).

    ``yaw`` is counter-clockwise from east (the paper's theta for the heading),
    ``pitch`` nose up and ``roll`` right wing down positive, as JSBSim reports them.
    """
    hy, hp, hr = 0.5 * np.asarray(yaw_rad), -0.5 * np.asarray(pitch_rad), 0.5 * np.asarray(roll_rad)
    cy, sy, cp, sp, cr, sr = np.cos(hy), np.sin(hy), np.cos(hp), np.sin(hp), np.cos(hr), np.sin(hr)
    w = cy * cp * cr + sy * sp * sr
    x = cy * cp * sr - sy * sp * cr
    y = cy * sp * cr + sy * cp * sr
    z = sy * cp * cr - cy * sp * sr
    return np.stack((x, y, z, w), axis=-1)


def planform(size_m: float):
    """A simple aircraft outline in body axes, ``size_m`` from nose to tail."""
    s = size_m
    return [
        [[0.5 * s, 0, 0], [-0.5 * s, 0, 0]],  # fuselage
        [[0.05 * s, 0.6 * s, 0], [0.15 * s, 0, 0], [0.05 * s, -0.6 * s, 0]],  # wing
        [[-0.45 * s, 0.22 * s, 0], [-0.4 * s, 0, 0], [-0.45 * s, -0.22 * s, 0]],  # tailplane
        [[-0.4 * s, 0, 0], [-0.5 * s, 0, 0.2 * s]],  # fin
    ]


def wedge(range_m: float, half_fov_rad: float, steps: int = 48):
    """A sensor's footprint in body axes: outline, and a triangle fan to fill it."""
    angles = np.linspace(-half_fov_rad, half_fov_rad, steps)
    arc = np.stack((range_m * np.cos(angles), range_m * np.sin(angles), np.zeros(steps)), axis=1)
    outline = np.vstack(([0.0, 0.0, 0.0], arc, [0.0, 0.0, 0.0]))
    vertices = np.vstack(([0.0, 0.0, 0.0], arc))
    triangles = np.array([[0, k, k + 1] for k in range(1, steps)], dtype=np.uint32)
    return outline, vertices, triangles


def strips_array(strips):
    """Line strips (a list of (K_i, 3) arrays) as the Arrow array of Rerun's LineStrip3D component,
    built in one pass: Rerun converts a list of arrays strip by strip (milliseconds per thousand)."""
    import pyarrow as pa

    lengths = np.array([len(p) for p in strips], dtype=np.int32)
    offsets = np.concatenate(([0], np.cumsum(lengths))).astype(np.int32)
    points = np.concatenate(strips).astype(np.float32) if strips else np.zeros((0, 3), dtype=np.float32)
    inner = rr.components.LineStrip3DBatch._ARROW_DATATYPE.value_type  # fixed-size lists of three float32
    values = pa.FixedSizeListArray.from_arrays(pa.array(points.reshape(-1), type=pa.float32()), type=inner)
    return pa.ListArray.from_arrays(pa.array(offsets, type=pa.int32()), values, type=rr.components.LineStrip3DBatch._ARROW_DATATYPE)

