"""Writes a truck-loading recording with third-party tools only, plus its truth from this script's geometry.

    write_loading_bag.py OUT_DIR [SEED]   (SEED: of the noise and ray directions, default 20261218)

Three fixed mast LiDARs look at a truck stand; two trucks of this file's own design arrive, stop off the
stand at different poses, are filled by a bucket in passes and leave. Nothing here comes from sitetwin:
the trucks, the heaps, the bucket, the ray casting and the truth are this file's.

OUT_DIR/bag/                       rosbag2 folder (MCAP) written with `rosbags` (ROS2_HUMBLE typestore):
                                   /mastN/points (sensor_msgs/PointCloud2, float32 x y z intensity, 0.5 Hz,
                                   the masts' scans staggered) and /tf_static (site -> mastN/base_link ->
                                   mastN/lidar).
OUT_DIR/designs/truck_template.ply the empty truck sampled from eight viewpoints around it (binary PLY
                                   written with numpy), truck frame: x forward, z up from the ground.
OUT_DIR/site.toml                  the site file `sitetwin replay --site` reads, with [trucks].
OUT_DIR/truth.json                 per truck: arrival, completion and departure times, parked pose, passes
                                   and the load, integrated from this file's heap surface.

The truck (truck frame, metres): a chassis box x -3.6..2.6, y ±1.2, z 0.55..1.25 on four wheel boxes;
a cab x 1.3..2.6, z 1.25..3.1; a vessel with 0.08 m walls, outside x -3.6..1.1, y ±1.25, z 1.25..2.35,
inside x -3.52..1.02, y ±1.17, floor z 1.33, rim z 2.35 (4.54 × 2.34 × 1.02 m, rated 9.0 m³). The load
is a height field over the inside, a 4 cm grid read bilinearly: each pass drops a smooth bump (a raised
cosine of radius 1.4–1.65 m, 1.0–1.15 m³, cut by the walls) onto the pile at its own spot, and the pile
then slumps to soil's angle of repose, 34° (a sandpile relaxation that keeps the volume; the walls hold
it), capped 0.35 m above the rim. Without the slump, bumps dropped on one another summed to faces of
45–60° that no soil stands at. The truth integrates the field on a 1 cm grid. A bucket (a 1.2 × 1.0 ×
0.7 m box) hovers over the vessel for 3 s before each drop.

Truck A stops 0.35 m ahead and 0.25 m right of the stand turned +6°, is filled in six passes spread
along the vessel; truck B stops 0.4 m behind and 0.3 m left turned −8°, six passes onto two spots.
Both drive 4 s in along their heading and 4 s out. The masts: 7.5, 8.5 and 6.5 m up, south-west,
south-east and north of the stand, each pitched down at it, ±22° × ±15° field of view, 15 000 random
rays a scan, 1.5 cm (1σ) range noise.
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
from rotations import quaternion, rot_y, rot_z
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

T0_NS = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z
SCAN_HZ = 0.5
DURATION_S = 250.0
RAYS = 15_000
RANGE_SIGMA_M = 0.015
FOV_AZ, FOV_EL = math.radians(22.0), math.radians(15.0)
STAND = np.array([2.0, -3.0])
HEADING = math.radians(20.0)
RATED_M3 = 9.0
COMPLETE_AT = 0.65

# The truck, truck frame: boxes (lo, hi).
WHEELS = [((x - 0.5, s * 1.2 - 0.3, 0.0), (x + 0.5, s * 1.2 + 0.05, 1.0))
          for x in (-2.7, -1.5, 1.9) for s in (-1.0, 1.0)]
BOXES = [((-3.6, -1.2, 0.55), (2.6, 1.2, 1.25)),  # chassis
         ((1.3, -1.2, 1.25), (2.6, 1.2, 3.1)),  # cab
         ((-3.6, -1.25, 1.25), (1.1, 1.25, 1.33)),  # vessel floor slab
         ((-3.6, -1.25, 1.25), (-3.52, 1.25, 2.35)),  # tailgate
         ((1.02, -1.25, 1.25), (1.1, 1.25, 2.35)),  # front wall
         ((-3.6, -1.25, 1.25), (1.1, -1.17, 2.35)),  # right wall
         ((-3.6, 1.17, 1.25), (1.1, 1.25, 2.35)),  # left wall
         ] + [((a[0], a[1], a[2]), (b[0], b[1], b[2])) for a, b in WHEELS]
INNER = (-3.52, 1.02, -1.17, 1.17)  # x0, x1, y0, y1
FLOOR_Z, RIM_Z = 1.33, 2.35
MAX_FILL_M = RIM_Z - FLOOR_Z + 0.35
BUCKET_HALF = np.array([0.6, 0.5, 0.35])

# (id, parked offset ahead, left, turn; passes: (time s, x, y in the vessel, volume m³, radius m))
TRUCKS = [
    ("truckA", 0.35, -0.25, math.radians(6.0), 12.0, 116.0,
     [(28.0, -2.6, 0.3, 1.05, 1.45), (43.0, -1.2, -0.4, 1.1, 1.5), (58.0, 0.1, 0.3, 1.0, 1.4),
      (73.0, -2.1, -0.3, 1.1, 1.55), (88.0, -0.6, 0.4, 1.15, 1.5), (103.0, -1.6, 0.0, 1.05, 1.6)]),
    ("truckB", -0.4, 0.3, math.radians(-8.0), 136.0, 238.0,
     [(152.0, -1.7, 0.0, 1.1, 1.6), (166.0, -1.6, 0.1, 1.05, 1.6), (180.0, -1.5, -0.1, 1.1, 1.65),
      (194.0, -0.3, 0.0, 1.0, 1.5), (208.0, -0.4, 0.2, 1.1, 1.55), (222.0, -0.3, -0.2, 1.05, 1.6)]),
]
DRIVE_S = 4.0
HOVER_S = 3.0

# Masts: (name, x, y, height) in the site frame; each looks at the stand.
MASTS = [("mast1", STAND[0] - 7.0, STAND[1] - 6.0, 7.5),
         ("mast2", STAND[0] + 6.5, STAND[1] - 6.5, 8.5),
         ("mast3", STAND[0] - 1.0, STAND[1] + 8.0, 6.5)]
LIDAR_IN_MAST = np.array([0.1, 0.0, 0.0])  # the LiDAR sits on the mast's top (base_link at its top)

TS = get_typestore(Stores.ROS2_HUMBLE)
M = TS.types


def parked_pose(truck):
    """Site position (x, y) and heading of a truck at its stop."""
    _, ahead, left, turn = truck[:4]
    f = np.array([math.cos(HEADING), math.sin(HEADING)])
    l_ = np.array([-math.sin(HEADING), math.cos(HEADING)])
    return STAND + ahead * f + left * l_, HEADING + turn


def truck_pose(truck, t_s):
    """(xy, yaw) of the truck at t_s, or None when it is away: it drives in along its heading over
    DRIVE_S before its arrival and out over DRIVE_S after its departure, 2 m/s."""
    arrive, leave = truck[4], truck[5]
    if t_s < arrive - DRIVE_S or t_s > leave + DRIVE_S:
        return None
    xy, yaw = parked_pose(truck)
    f = np.array([math.cos(yaw), math.sin(yaw)])
    if t_s < arrive:
        return xy - 2.0 * (arrive - t_s) * f, yaw
    if t_s > leave:
        return xy + 2.0 * (t_s - leave) * f, yaw
    return xy, yaw


def bump(x, y, cx, cy, volume, radius):
    """A raised-cosine heap of `volume` m³ and `radius` m at (cx, cy): h (1 + cos(π r / R)) / 2."""
    # ∫ (1 + cos(π r/R))/2 · 2π r dr over 0..R = π R² (1/2 − 2/π²).
    peak = volume / (math.pi * radius * radius * (0.5 - 2.0 / math.pi ** 2))
    r = np.hypot(x - cx, y - cy)
    return np.where(r < radius, 0.5 * peak * (1.0 + np.cos(np.pi * r / radius)), 0.0)


# The load's height field: a grid over the inside, cell centres INNER[0] + (i + ½)·LOAD_CELL_M.
LOAD_CELL_M = 0.04
LOAD_NX = round((INNER[1] - INNER[0]) / LOAD_CELL_M)
LOAD_NY = round((INNER[3] - INNER[2]) / LOAD_CELL_M)
REPOSE_RAD = math.radians(34.0)


def slump(h, repose=REPOSE_RAD, tol_m=5e-4, max_rounds=20000):
    """The pile `h` (LOAD_NY × LOAD_NX heights) after it slumps to the angle of repose: wherever the drop
    to one of the 8 neighbours is steeper than `repose`, a quarter of the excess moves down it (the
    sandpile's thermal-erosion rule); the walls hold the soil, so the volume is kept."""
    h = h.copy()
    steps = [(dy, dx, LOAD_CELL_M * math.hypot(dy, dx)) for dy in (-1, 0, 1) for dx in (-1, 0, 1)
             if (dy, dx) != (0, 0)]
    for _ in range(max_rounds):
        moved = np.zeros_like(h)
        worst = 0.0
        for dy, dx, d in steps:
            # excess of each cell over its neighbour at (+dy, +dx); only cells with that neighbour inside
            src = h[max(0, -dy):LOAD_NY - max(0, dy), max(0, -dx):LOAD_NX - max(0, dx)]
            dst = h[max(0, dy):LOAD_NY + min(0, dy), max(0, dx):LOAD_NX + min(0, dx)]
            excess = np.maximum(src - dst - math.tan(repose) * d, 0.0)
            worst = max(worst, float(excess.max()))
            flow = excess / 8.0
            moved[max(0, -dy):LOAD_NY - max(0, dy), max(0, -dx):LOAD_NX - max(0, dx)] -= flow
            moved[max(0, dy):LOAD_NY + min(0, dy), max(0, dx):LOAD_NX + min(0, dx)] += flow
        if worst < tol_m:
            break
        h += moved
    return h


_PILES = {}


def pile(truck, passes_done):
    """The load's height grid after the first `passes_done` passes: each drops its bump (cut by the walls)
    onto the pile, which then slumps (cached per truck and pass)."""
    key = (truck[0], passes_done)
    if key not in _PILES:
        if passes_done == 0:
            _PILES[key] = np.zeros((LOAD_NY, LOAD_NX))
        else:
            _, cx, cy, v, r = truck[6][passes_done - 1]
            xs = INNER[0] + (np.arange(LOAD_NX) + 0.5) * LOAD_CELL_M
            ys = INNER[2] + (np.arange(LOAD_NY) + 0.5) * LOAD_CELL_M
            gx, gy = np.meshgrid(xs, ys)
            dropped = pile(truck, passes_done - 1) + bump(gx, gy, cx, cy, v, r)
            _PILES[key] = np.minimum(slump(dropped), MAX_FILL_M)
    return _PILES[key]


def fill(truck, t_s, x, y):
    """The load's height above the floor at vessel-frame (x, y) after the passes dropped by t_s: the
    pile's grid, bilinear between cell centres (held at the walls), 0 outside the inside."""
    h = pile(truck, sum(1 for p in truck[6] if p[0] <= t_s))
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    fx = np.clip((x - INNER[0]) / LOAD_CELL_M - 0.5, 0.0, LOAD_NX - 1.0)
    fy = np.clip((y - INNER[2]) / LOAD_CELL_M - 0.5, 0.0, LOAD_NY - 1.0)
    ix = np.minimum(fx.astype(int), LOAD_NX - 2)
    iy = np.minimum(fy.astype(int), LOAD_NY - 2)
    ax, ay = fx - ix, fy - iy
    z = ((h[iy, ix] * (1 - ax) + h[iy, ix + 1] * ax) * (1 - ay)
         + (h[iy + 1, ix] * (1 - ax) + h[iy + 1, ix + 1] * ax) * ay)
    inside = (x >= INNER[0]) & (x <= INNER[1]) & (y >= INNER[2]) & (y <= INNER[3])
    return np.where(inside, z, 0.0)


def load_m3(truck, t_s):
    """The load's volume: the height field integrated over the inside on a 1 cm grid."""
    xs = np.arange(INNER[0] + 0.005, INNER[1], 0.01)
    ys = np.arange(INNER[2] + 0.005, INNER[3], 0.01)
    gx, gy = np.meshgrid(xs, ys)
    return float(fill(truck, t_s, gx, gy).sum() * 1e-4)


def box_hit(o, d, lo, hi):
    """Ray parameter of the first hit on an axis-aligned box (inf where none); o (n,3), d (n,3)."""
    lo, hi = np.asarray(lo), np.asarray(hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((t_far >= t_near) & (t_far > 0), np.maximum(t_near, 0.0), np.inf)


def heap_hit(o, d, truck, t_s, samples=40, bisections=16):
    """First hit on the load's surface z = FLOOR_Z + fill(x, y) inside the vessel, truck frame."""
    t_hit = np.full(len(d), np.inf)
    lo = np.array([INNER[0], INNER[2], FLOOR_Z])
    hi = np.array([INNER[1], INNER[3], FLOOR_Z + MAX_FILL_M + 0.01])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    t_in = np.maximum(np.nanmax(np.minimum(t1, t2), axis=1), 0.0)
    t_out = np.nanmin(np.maximum(t1, t2), axis=1)
    idx = np.nonzero(t_out > t_in)[0]
    if len(idx) == 0:
        return t_hit
    oo, dd = o[idx], d[idx]
    s = np.linspace(0.0, 1.0, samples)
    tt = t_in[idx, None] + s[None, :] * (t_out[idx] - t_in[idx])[:, None]

    def above(t):
        p = oo[:, None, :] + t[..., None] * dd[:, None, :] if t.ndim == 2 else oo + t[:, None] * dd
        if t.ndim == 2:
            return p[..., 2] - FLOOR_Z - fill(truck, t_s, p[..., 0], p[..., 1])
        return p[:, 2] - FLOOR_Z - fill(truck, t_s, p[:, 0], p[:, 1])

    f = above(tt)
    below = f <= 0.0
    first = np.argmax(below, axis=1)
    found = below[np.arange(len(idx)), first]
    k = np.maximum(first, 1)
    a, b = tt[np.arange(len(idx)), k - 1], tt[np.arange(len(idx)), k]
    a = np.where(first == 0, tt[:, 0], a)
    b = np.where(first == 0, tt[:, 0], b)
    for _ in range(bisections):
        mid = 0.5 * (a + b)
        up = above(mid) > 0.0
        a, b = np.where(up, mid, a), np.where(up, b, mid)
    t_hit[idx[found]] = b[found]
    return t_hit


def truck_hits(o_site, d_site, truck, t_s):
    """Ray parameters of the first hit on the truck (boxes, load, bucket) and whether it was the load."""
    pose = truck_pose(truck, t_s)
    if pose is None:
        return np.full(len(d_site), np.inf)
    xy, yaw = pose
    r = rot_z(yaw)
    o = (o_site - np.array([xy[0], xy[1], 0.0])) @ r
    d = d_site @ r
    t = np.full(len(d), np.inf)
    for lo, hi in BOXES:
        t = np.minimum(t, box_hit(o, d, lo, hi))
    t = np.minimum(t, heap_hit(o, d, truck, t_s))
    for (tp, cx, cy, _, _) in truck[6]:
        if tp - HOVER_S <= t_s < tp:
            c = np.array([cx, cy, RIM_Z + 0.8])
            t = np.minimum(t, box_hit(o, d, c - BUCKET_HALF, c + BUCKET_HALF))
    return t


def mast_pose(mast):
    """site_from_base (at the mast's top, yawed to the stand) and base_from_lidar (pitched down)."""
    _, x, y, h = mast
    yaw = math.atan2(STAND[1] - y, STAND[0] - x)
    pitch = math.atan2(h - 1.8, math.hypot(STAND[0] - x, STAND[1] - y))
    return rot_z(yaw), np.array([x, y, h]), rot_y(pitch)


def scan(rng, mast, t_s):
    """One scan: float32 points and intensities in the LiDAR frame."""
    r_base, t_base, r_lidar = mast_pose(mast)
    r = r_base @ r_lidar
    o = t_base + r_base @ LIDAR_IN_MAST
    az = rng.uniform(-FOV_AZ, FOV_AZ, RAYS)
    el = rng.uniform(-FOV_EL, FOV_EL, RAYS)
    d_l = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    d = d_l @ r.T
    o_n = np.broadcast_to(o, d.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d[:, 2] < -1e-9, -o[2] / d[:, 2], np.inf)  # the ground, z = 0
    is_truck = np.zeros(len(d), dtype=bool)
    for truck in TRUCKS:
        tt = truck_hits(o_n, d, truck, t_s)
        is_truck |= tt < t
        t = np.minimum(t, tt)
    keep = np.isfinite(t) & (t < 60.0)
    rng_m = t[keep] + rng.normal(0.0, RANGE_SIGMA_M, keep.sum())
    xyz = (d_l[keep] * rng_m[:, None]).astype(np.float32)
    intensity = np.where(is_truck[keep], 150.0, 40.0) + rng.uniform(-5, 5, keep.sum())
    return xyz, intensity.astype(np.float32)


def template_points(rng, rays_per_view=4000):
    """The empty truck from eight viewpoints 8 m around it at 4 m height, truck frame."""
    empty = (TRUCKS[0][0], 0.0, 0.0, 0.0, -1e9, 1e9, [])
    pts = []
    for k in range(8):
        a = 2 * math.pi * k / 8
        o = np.array([8.0 * math.cos(a), 8.0 * math.sin(a), 4.0])
        target = np.array([-0.5, 0.0, 1.3])
        f = target - o
        f /= np.linalg.norm(f)
        az = rng.uniform(-0.6, 0.6, rays_per_view)
        el = rng.uniform(-0.45, 0.45, rays_per_view)
        yaw, pitch = math.atan2(f[1], f[0]), math.asin(f[2])
        d = np.stack([np.cos(el + pitch) * np.cos(az + yaw), np.cos(el + pitch) * np.sin(az + yaw),
                      np.sin(el + pitch)], axis=1)
        o_n = np.broadcast_to(o, d.shape)
        t = np.full(len(d), np.inf)
        for lo, hi in BOXES:
            t = np.minimum(t, box_hit(o_n, d, lo, hi))
        t = np.minimum(t, heap_hit(o_n, d, empty, 0.0))
        hit = np.isfinite(t)
        pts.append(o + d[hit] * t[hit, None])
    return np.concatenate(pts).astype(np.float32)


def write_ply(path, xyz):
    path.parent.mkdir(parents=True, exist_ok=True)
    header = ("ply\nformat binary_little_endian 1.0\ncomment written by write_loading_bag.py\n"
              f"element vertex {len(xyz)}\nproperty float x\nproperty float y\nproperty float z\n"
              "end_header\n")
    path.write_bytes(header.encode("ascii") + xyz.astype("<f4").tobytes())


def header(t_ns, frame):
    stamp = M["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
    return M["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def transform(t_ns, parent, child, r, t):
    qx, qy, qz, qw = quaternion(r)
    tr = M["geometry_msgs/msg/Transform"](
        translation=M["geometry_msgs/msg/Vector3"](x=float(t[0]), y=float(t[1]), z=float(t[2])),
        rotation=M["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
    return M["geometry_msgs/msg/TransformStamped"](header=header(t_ns, parent), child_frame_id=child,
                                                   transform=tr)


def cloud(t_ns, frame, xyz, intensity):
    rec = np.zeros(len(xyz), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("i", "<f4")])
    rec["x"], rec["y"], rec["z"], rec["i"] = xyz[:, 0], xyz[:, 1], xyz[:, 2], intensity
    field = lambda name, off: M["sensor_msgs/msg/PointField"](  # noqa: E731
        name=name, offset=off, datatype=7, count=1)
    return M["sensor_msgs/msg/PointCloud2"](
        header=header(t_ns, frame), height=1, width=len(xyz),
        fields=[field("x", 0), field("y", 4), field("z", 8), field("intensity", 12)],
        is_bigendian=False, point_step=16, row_step=16 * len(xyz),
        data=np.frombuffer(rec.tobytes(), dtype=np.uint8), is_dense=True)


def site_toml():
    corners = [[INNER[0], INNER[2], RIM_Z], [INNER[1], INNER[2], RIM_Z], [INNER[1], INNER[3], RIM_Z],
               [INNER[0], INNER[3], RIM_Z]]
    sources = "".join(
        f'\n[[sources]]\nsource = "{m[0]}"\ntopic = "/{m[0]}/points"\nparent_frame_id = "{m[0]}/base_link"\n'
        f'kind = "mast"\n' for m in MASTS)
    return (
        "# Written by tests/python/write_loading_bag.py: three masts over a truck stand (rosbags).\n"
        'scenario = "loading_third_party"\n' + sources +
        "\n[trucks]\n"
        'template = "designs/truck_template.ply"\n'
        f"vessel_corners_m = {json.dumps(corners)}\n"
        f"floor_z_m = {FLOOR_Z}\nrated_volume_m3 = {RATED_M3}\n"
        f"stand_m = [{STAND[0]}, {STAND[1]}]\nheading_rad = {HEADING}\nstand_radius_m = 1.5\n"
        f'ids = {json.dumps([t[0] for t in TRUCKS])}\ncomplete_at = {COMPLETE_AT}\n')


def main(out, seed=20261218):
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    write_ply(out / "designs" / "truck_template.ply", template_points(rng))
    (out / "site.toml").write_text(site_toml())
    scans = int(DURATION_S * SCAN_HZ)
    points = 0
    with Writer(out / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as w:
        tf = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=TS)
        conns = {m[0]: w.add_connection(f"/{m[0]}/points", "sensor_msgs/msg/PointCloud2", typestore=TS)
                 for m in MASTS}
        transforms = []
        for m in MASTS:
            r_base, t_base, r_lidar = mast_pose(m)
            transforms.append(transform(T0_NS, "site", f"{m[0]}/base_link", r_base, t_base))
            transforms.append(transform(T0_NS, f"{m[0]}/base_link", f"{m[0]}/lidar", r_lidar,
                                        LIDAR_IN_MAST))
        msg = M["tf2_msgs/msg/TFMessage"](transforms=transforms)
        w.write(tf, T0_NS, bytes(TS.serialize_cdr(msg, msg.__msgtype__)))
        for k in range(scans):
            for j, m in enumerate(MASTS):
                # The masts' scans are staggered over the period.
                t_s = k / SCAN_HZ + j / (len(MASTS) * SCAN_HZ)
                t_ns = T0_NS + round(t_s * 1e9)
                xyz, intensity = scan(rng, m, t_s)
                points += len(xyz)
                c = cloud(t_ns, f"{m[0]}/lidar", xyz, intensity)
                w.write(conns[m[0]], t_ns + 2_000_000, bytes(TS.serialize_cdr(c, c.__msgtype__)))
    trucks = []
    for t in TRUCKS:
        passes = t[6]
        volumes = [load_m3(t, p[0]) for p in passes]
        full = next((p[0] for p, v in zip(passes, volumes) if v >= COMPLETE_AT * RATED_M3), None)
        xy, yaw = parked_pose(t)
        trucks.append({
            "truck_id": t[0], "arrived_ns": T0_NS + round(t[4] * 1e9), "departed_ns": T0_NS + round(t[5] * 1e9),
            "complete_ns": None if full is None else T0_NS + round(full * 1e9),
            "passes": len(passes), "pass_ns": [T0_NS + round(p[0] * 1e9) for p in passes],
            "volume_m3": volumes[-1], "volumes_m3": volumes,
            "x_m": float(xy[0]), "y_m": float(xy[1]), "yaw_rad": yaw,
        })
    truth = {"t0_ns": T0_NS, "scans": scans * len(MASTS), "points": points,
             "rated_volume_m3": RATED_M3, "complete_at": COMPLETE_AT, "trucks": trucks}
    (out / "truth.json").write_text(json.dumps(truth, indent=1))
    print(json.dumps(truth))


if __name__ == "__main__":
    main(Path(sys.argv[1]), *(int(a) for a in sys.argv[2:3]))
