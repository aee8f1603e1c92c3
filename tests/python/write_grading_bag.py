"""Writes a grading recording with third-party tools only, plus its truth from this script's own geometry.

    write_grading_bag.py OUT_DIR [SEED]   (SEED: of the noise and ray directions, default 20260101)

A fixed mast LiDAR looks down into a pit at a sloped design pad; the truth says, per design point,
what a perfect grader would report at the end. Nothing here comes from sitetwin: the terrain, the
ray casting, the design and the truth are this file's.

OUT_DIR/bag/         rosbag2 folder (MCAP) written with `rosbags` (ROS2_HUMBLE typestore):
                     /mast1/points (sensor_msgs/PointCloud2, float32 x y z intensity, 10 Hz) and
                     /tf_static (site -> mast1/base_link -> mast1/lidar).
OUT_DIR/design/pad.xml  LandXML 1.2 TIN written with xml.etree.ElementTree (ids from 101 with gaps).
OUT_DIR/site.toml    the site file `sitetwin replay --site` reads.
OUT_DIR/truth.json   every design point with its truth status, visibility and height.

The site (metres, site frame x east, y north, z up; ground at z = 0):
- a pit, floor x 8.5..14.5, y 3..7 about 1.2 m deep, walls 1:1 up to the ground;
- the design: a plane with a 3 % cross-fall along x and 1 % along y over x 10..13, y 4..6, its corner
  near (13, 6) chamfered along x + y = 18.45 (585 points of 10 cm, centres never on an edge);
- the floor is the design plane plus an offset by band of y, across the whole floor width:
  D (y < 4.4) 15 cm low, C (4.4..4.8) 5 cm low, A (4.8..5.5) 35 cm high until the cut, B (≥ 5.5)
  35 cm high. Band edges lie on the 10 cm design grid's ROI edges, so the ROI mean of a point is the
  plane's value at its centre plus its band's offset, exactly;
- the cut: band A goes down 35 cm to the design between 15 s and 18 s, front advancing along x;
- the heights rise away from the mast (D < C < A ≤ B at all times), so every step face faces the
  sensor and no step shades a design point;
- a parked truck (a yawed box, 3.6 m high, on the ground at the pit rim) between the mast and the
  pad: its shadow, bounded on the pad by the rays past its vertical edges (which do not move when
  the floor is lowered), hides the pad's east part; the LiDAR's field of view (±25° × ±12.5°) cuts
  the pad's south-west corner;
- the LiDAR: 5 m up a mast south of the pit, 6–8 m from the pad, yawed 74°, pitched 38° down and
  rolled 6° (the mast's base yawed 0.3 rad); 12 000 rays a frame in random directions over the field
  of view (a non-repetitive pattern), 2 cm (1σ) range noise; 45 s at 10 Hz.

The truth is what a perfect grader could know from these returns (the rule of [Molaei] §2.3 with
sitetwin's documented settings: 5 cm map cells aligned with the site origin, a ROI counted as
observed when half of it is, so two of its four cells). A point is `unobserved` when fewer than two
of its ROI cells ever got a return; else `valid` or `invalid` by |ROI height − design| ≤ 0.1 m, the
ROI height being the plane plus the band offset each observed cell showed when last seen (band A's
cells after the cut only once at least 5 returns over 1 s saw them cut). Where the wire codec's
quantisation (a return within 1 cm of a cell edge may land on either side) or a barely seen cut
could change the status, the point is `fringe`: no claim. The graded area is 0.01 m² per valid point
(`graded_area_m2`), plus at most `graded_area_fringe_m2` from fringe points in bands within
tolerance. Unobserved points carry the reason their centre cannot be seen (`occluder`, `fov`,
`terrain`, or `sparse` when it is in sight but too few returns landed in its ROI).
"""

import itertools
import json
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from rotations import quaternion, rot_x, rot_y, rot_z
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

T0_NS = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z
FRAME_HZ = 10.0
DURATION_S = 45.0
RAYS = 12_000
RANGE_SIGMA_M = 0.02
CUT_START_S, CUT_END_S = 15.0, 18.0
MAP_CELL_M = 0.05
# sitetwin's wire codec quantises sensor coordinates to 1 cm (±5 mm each, ≤ 8.7 mm in 3D): a return
# this close to a map cell's edge may land in the neighbour in the pipeline.
CODEC_MARGIN_M = 0.01
BEFORE_CUT_S = 10.0  # the truth is also given as it stands at 10 s, before the cut
CELL_M = 0.1
TOLERANCE_M = 0.1

# The pit floor and the design.
FLOOR = (8.5, 14.5, 3.0, 7.0)  # x0, x1, y0, y1
PAD = (10.0, 13.0, 4.0, 6.0)
CHAMFER_SUM = 18.45  # the pad is x + y < 18.45
Z0, SLOPE_X, SLOPE_Y, XC, YC = -1.2, 0.03, -0.01, 11.5, 5.0
# Bands of y: (name, y_from, offset before the cut, offset after), the first band open below.
BANDS = [("D", -math.inf, -0.15, -0.15), ("C", 4.4, -0.05, -0.05), ("A", 4.8, 0.35, 0.0),
         ("B", 5.5, 0.35, 0.35)]
Y_EDGES = np.array([b[1] for b in BANDS[1:]])
OFF_BEFORE = np.array([b[2] for b in BANDS])
OFF_AFTER = np.array([b[3] for b in BANDS])

# The truck: centre, half sizes along its axes, yaw, height; on the ground.
TRUCK_C, TRUCK_HALF, TRUCK_YAW, TRUCK_H = (14.3, 0.55), (2.4, 1.15), 0.25, 3.6

# The mast and its LiDAR.
MAST_XY, MAST_YAW = (11.0, -1.5), 0.3
LIDAR_IN_MAST = (0.15, -0.05, 5.0)
LIDAR_YPR = (math.radians(74.0), math.radians(38.0), math.radians(6.0))  # in the site frame
FOV_AZ, FOV_EL = math.radians(25.0), math.radians(12.5)

TS = get_typestore(Stores.ROS2_HUMBLE)
M = TS.types


SITE_FROM_MAST_R = rot_z(MAST_YAW)
SITE_FROM_MAST_T = np.array([MAST_XY[0], MAST_XY[1], 0.0])
SITE_FROM_LIDAR_R = rot_z(LIDAR_YPR[0]) @ rot_y(LIDAR_YPR[1]) @ rot_x(LIDAR_YPR[2])
SITE_FROM_LIDAR_T = SITE_FROM_MAST_T + SITE_FROM_MAST_R @ np.array(LIDAR_IN_MAST)
MAST_FROM_LIDAR_R = SITE_FROM_MAST_R.T @ SITE_FROM_LIDAR_R


def design_z(x, y):
    return Z0 + SLOPE_X * (x - XC) + SLOPE_Y * (y - YC)


def cut_front_x(t_s):
    """Band A is at design where x < this (the cut advances along x over the floor)."""
    f = np.clip((t_s - CUT_START_S) / (CUT_END_S - CUT_START_S), 0.0, 1.0)
    return FLOOR[0] + f * (FLOOR[1] - FLOOR[0])


def offset(x, y, t_s):
    band = np.searchsorted(Y_EDGES, y, side="right")
    before, after = OFF_BEFORE[band], OFF_AFTER[band]
    return np.where(x < cut_front_x(t_s), after, before)


def terrain_z(x, y, t_s):
    """The pit: floor = design + band offset, walls rising 1:1 from the floor's edge, ground at 0."""
    cx, cy = np.clip(x, FLOOR[0], FLOOR[1]), np.clip(y, FLOOR[2], FLOOR[3])
    outside = np.maximum(np.abs(x - cx), np.abs(y - cy))
    return np.minimum(0.0, design_z(cx, cy) + offset(cx, cy, t_s) + outside)


def truck_hit(o, d):
    """Ray parameter of the first hit on the truck box (inf where none); o (3,), d (n, 3)."""
    c, s = math.cos(-TRUCK_YAW), math.sin(-TRUCK_YAW)
    ox, oy = o[0] - TRUCK_C[0], o[1] - TRUCK_C[1]
    lo_o = np.array([c * ox - s * oy, s * ox + c * oy, o[2]])
    ld = np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
    lo = np.array([-TRUCK_HALF[0], -TRUCK_HALF[1], 0.0])
    hi = np.array([TRUCK_HALF[0], TRUCK_HALF[1], TRUCK_H])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - lo_o) / ld, (hi - lo_o) / ld
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((t_far >= t_near) & (t_far > 0), np.maximum(t_near, 0.0), np.inf)


def terrain_hit(o, d, t_s, samples=24, bisections=18):
    """Ray parameter of the first terrain hit (inf where none): the ground plane outside the pit,
    else march from z = 0 down to below the deepest floor and bisect the first crossing."""
    t_hit = np.full(len(d), np.inf)
    down = d[:, 2] < -1e-9
    t_ground = np.where(down, -o[2] / np.where(down, d[:, 2], -1.0), np.inf)
    gx, gy = o[0] + t_ground * d[:, 0], o[1] + t_ground * d[:, 1]
    rim = 2.0  # deeper than the pit: its walls end within this of the floor
    in_pit = down & (gx > FLOOR[0] - rim) & (gx < FLOOR[1] + rim) & (gy > FLOOR[2] - rim) & (
        gy < FLOOR[3] + rim)
    ground = down & ~in_pit
    t_hit[ground] = t_ground[ground]
    idx = np.nonzero(in_pit)[0]
    if len(idx) == 0:
        return t_hit
    dd = d[idx]
    t_a = t_ground[idx]
    t_b = (o[2] + 2.0) / -dd[:, 2]  # z = -2, below every floor
    s = np.linspace(0.0, 1.0, samples)
    tt = t_a[:, None] + s[None, :] * (t_b - t_a)[:, None]
    f = o[2] + tt * dd[:, 2:3] - terrain_z(o[0] + tt * dd[:, 0:1], o[1] + tt * dd[:, 1:2], t_s)
    below = f <= 0.0
    first = np.argmax(below, axis=1)
    found = below[np.arange(len(idx)), first]
    k = np.maximum(first, 1)
    lo, hi = tt[np.arange(len(idx)), k - 1], tt[np.arange(len(idx)), k]
    lo = np.where(first == 0, tt[:, 0], lo)
    hi = np.where(first == 0, tt[:, 0], hi)
    for _ in range(bisections):
        mid = 0.5 * (lo + hi)
        fm = o[2] + mid * dd[:, 2] - terrain_z(o[0] + mid * dd[:, 0], o[1] + mid * dd[:, 1], t_s)
        above = fm > 0.0
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    t_hit[idx[found]] = hi[found]
    return t_hit


def sensor_rays(rng, n):
    az = rng.uniform(-FOV_AZ, FOV_AZ, n)
    el = rng.uniform(-FOV_EL, FOV_EL, n)
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)


def in_fov(d_sensor):
    az = np.arctan2(d_sensor[:, 1], d_sensor[:, 0])
    el = np.arcsin(np.clip(d_sensor[:, 2], -1.0, 1.0))
    return (d_sensor[:, 0] > 0) & (np.abs(az) <= FOV_AZ) & (np.abs(el) <= FOV_EL)


def scan(rng, t_s):
    """One frame: float32 points and intensities in the LiDAR frame, and their site positions."""
    d_sensor = sensor_rays(rng, RAYS)
    d = d_sensor @ SITE_FROM_LIDAR_R.T
    o = SITE_FROM_LIDAR_T
    t_truck, t_ground = truck_hit(o, d), terrain_hit(o, d, t_s)
    t = np.minimum(t_truck, t_ground)
    keep = np.isfinite(t)
    r = t[keep] + rng.normal(0.0, RANGE_SIGMA_M, keep.sum())
    xyz = (d_sensor[keep] * r[:, None]).astype(np.float32)
    intensity = np.where(t_truck[keep] <= t_ground[keep], 180.0, 35.0) + rng.uniform(-5, 5, keep.sum())
    site = xyz.astype(np.float64) @ SITE_FROM_LIDAR_R.T + o
    return xyz, intensity.astype(np.float32), site


def design_points():
    """Centres of the 10 cm grid over the TIN's plan bounds that fall inside the pad polygon."""
    nx, ny = round((PAD[1] - PAD[0]) / CELL_M), round((PAD[3] - PAD[2]) / CELL_M)
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    x = PAD[0] + (ix.ravel() + 0.5) * CELL_M
    y = PAD[2] + (iy.ravel() + 0.5) * CELL_M
    inside = x + y < CHAMFER_SUM
    return x[inside], y[inside]


def write_landxml(path):
    """The pad as a LandXML 1.2 TIN: eight points (ids from 101 with gaps, northing first), eight
    faces tiling the chamfered rectangle; returns its plan area, m²."""
    pts = {  # id: (x, y)
        101: (PAD[0], PAD[2]), 102: (PAD[1], PAD[2]), 104: (PAD[1], CHAMFER_SUM - PAD[1]),
        105: (CHAMFER_SUM - PAD[3], PAD[3]), 107: (PAD[0], PAD[3]), 108: (11.2, 4.9),
        110: (12.1, 5.3), 113: (11.5, PAD[2]),
    }
    faces = [(101, 113, 108), (113, 102, 110), (113, 110, 108), (102, 104, 110), (104, 105, 110),
             (105, 107, 110), (107, 108, 110), (107, 101, 108)]
    area = 0.0
    for a, b, c in faces:  # every face counter-clockwise; together they tile the polygon
        (xa, ya), (xb, yb), (xc, yc) = pts[a], pts[b], pts[c]
        twice = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
        assert twice > 0, (a, b, c)
        area += 0.5 * twice
    legs = PAD[1] + PAD[3] - CHAMFER_SUM  # of the chamfered corner
    polygon_area = (PAD[1] - PAD[0]) * (PAD[3] - PAD[2]) - 0.5 * legs * legs
    assert abs(area - polygon_area) < 1e-9, (area, polygon_area)
    ns = "http://www.landxml.org/schema/LandXML-1.2"
    ET.register_namespace("", ns)
    q = lambda tag: f"{{{ns}}}{tag}"  # noqa: E731
    root = ET.Element(q("LandXML"), {"version": "1.2", "date": "2026-01-01", "time": "00:00:00"})
    ET.SubElement(ET.SubElement(root, q("Units")), q("Metric"), {
        "linearUnit": "meter", "areaUnit": "squareMeter", "volumeUnit": "cubicMeter",
        "angularUnit": "decimal degrees", "directionUnit": "decimal degrees"})
    ET.SubElement(root, q("Project"), {"name": "third-party grading test"})
    ET.SubElement(root, q("Application"), {"name": "write_grading_bag.py",
                                           "manufacturer": "xml.etree.ElementTree"})
    surface = ET.SubElement(ET.SubElement(root, q("Surfaces")), q("Surface"), {"name": "pad_tin"})
    zs = {k: design_z(x, y) for k, (x, y) in pts.items()}
    definition = ET.SubElement(surface, q("Definition"), {
        "surfType": "TIN", "area2DSurf": f"{area:.6f}", "elevMax": f"{max(zs.values()):.6f}",
        "elevMin": f"{min(zs.values()):.6f}"})
    pnts = ET.SubElement(definition, q("Pnts"))
    for k, (x, y) in pts.items():
        ET.SubElement(pnts, q("P"), {"id": str(k)}).text = f"{y:.6f} {x:.6f} {zs[k]:.6f}"  # N E Z
    fcs = ET.SubElement(definition, q("Faces"))
    for f in faces:
        ET.SubElement(fcs, q("F")).text = " ".join(map(str, f))
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)
    return area


class CellLog:
    """What the LiDAR's returns tell about each 5 cm map cell near the pad, as far as a perfect
    pipeline could know it. A return more than CODEC_MARGIN_M inside a cell surely lands there in the
    pipeline too (`core`); one within CODEC_MARGIN_M of an edge may land on either side (`near`).
    For cells of band A, the returns after the cut front passed them say whether the map can know
    the cut: at least 5 core returns over at least 1 s, surely; none at all, surely not."""

    def __init__(self):
        self.i0 = math.floor((PAD[0] - 0.2) / MAP_CELL_M)
        self.j0 = math.floor((PAD[2] - 0.2) / MAP_CELL_M)
        n = (round((PAD[1] - PAD[0] + 0.4) / MAP_CELL_M), round((PAD[3] - PAD[2] + 0.4) / MAP_CELL_M))
        cx = (self.i0 + np.arange(n[0]) + 0.5) * MAP_CELL_M
        self.cut_pass_s = np.repeat(CUT_START_S + (CUT_END_S - CUT_START_S) * np.clip(
            (cx - FLOOR[0]) / (FLOOR[1] - FLOOR[0]), 0, 1)[:, None], n[1], axis=1)
        self.core = np.zeros(n, dtype=bool)
        self.near = np.zeros(n, dtype=bool)
        self.post_core = np.zeros(n, dtype=int)
        self.post_first = np.full(n, np.inf)
        self.post_last = np.full(n, -np.inf)
        self.post_near = np.zeros(n, dtype=bool)

    def add(self, site, t_s):
        fi, fj = site[:, 0] / MAP_CELL_M - self.i0, site[:, 1] / MAP_CELL_M - self.j0
        i, j = np.floor(fi).astype(int), np.floor(fj).astype(int)
        fx, fy, m = fi - i, fj - j, CODEC_MARGIN_M / MAP_CELL_M
        n = self.core.shape
        inside = (i >= 1) & (i < n[0] - 1) & (j >= 1) & (j < n[1] - 1)
        core = inside & (fx > m) & (fx < 1 - m) & (fy > m) & (fy < 1 - m)
        ic, jc = i[core], j[core]
        self.core[ic, jc] = True
        post = t_s >= self.cut_pass_s[ic, jc]
        np.add.at(self.post_core, (ic[post], jc[post]), 1)
        self.post_first[ic[post], jc[post]] = np.minimum(self.post_first[ic[post], jc[post]], t_s)
        self.post_last[ic[post], jc[post]] = t_s
        for di, ok_x in ((-1, fx <= m), (0, True), (1, fx >= 1 - m)):
            for dj, ok_y in ((-1, fy <= m), (0, True), (1, fy >= 1 - m)):
                k = inside & ok_x & ok_y
                ik, jk = i[k] + di, j[k] + dj
                self.near[ik, jk] = True
                self.post_near[ik, jk] |= t_s >= self.cut_pass_s[ik, jk]

    def copy(self):
        c = CellLog()
        for name in ("core", "near", "post_core", "post_first", "post_last", "post_near"):
            setattr(c, name, getattr(self, name).copy())
        return c

    def cell(self, i, j, end_s):
        """(seen: 'sure' / 'maybe' / None, the offsets its map height may show) of cell (i, j)."""
        seen = "sure" if self.core[i, j] else ("maybe" if self.near[i, j] else None)
        cx, cy = (self.i0 + i + 0.5) * MAP_CELL_M, (self.j0 + j + 0.5) * MAP_CELL_M
        before, after = (float(offset(np.array(cx), np.array(cy), t)) for t in (0.0, end_s))
        if before == after:
            return seen, {after}
        known = self.post_core[i, j] >= 5 and self.post_last[i, j] - self.post_first[i, j] >= 1.0
        if known:
            return seen, {after}
        return seen, ({before} if not self.post_near[i, j] else {before, after})


def truth_status(log, x, y, z_design, end_s):
    """The status a perfect grader gives the point at `x, y` from what the returns logged show:
    valid / invalid when every way the codec's millimetres and a barely seen cut can fall gives at
    least two of the four ROI cells observed and the same status, unobserved when none gives two,
    else fringe. Also the number of surely and possibly observed cells and the ROI's true height (the
    plane at the centre plus the mean offset of the surely observed cells, a known offset each)."""
    i = round((x - 0.5 * CELL_M) / MAP_CELL_M) - log.i0
    j = round((y - 0.5 * CELL_M) / MAP_CELL_M) - log.j0
    cells = [log.cell(i + di, j + dj, end_s) for di in (0, 1) for dj in (0, 1)]
    outcomes = set()
    for included in itertools.product(*[[True] if s == "sure" else ([False, True] if s else [False])
                                        for s, _ in cells]):
        chosen = [c for c, inc in zip(cells, included) if inc]
        if len(chosen) < 2:
            outcomes.add("unobserved")
            continue
        for offs in itertools.product(*[sorted(o) for _, o in chosen]):
            outcomes.add("valid" if abs(sum(offs) / len(offs)) <= TOLERANCE_M else "invalid")
    sure = [o for s, o in cells if s == "sure"]
    possible = sum(1 for s, _ in cells if s)
    z = (z_design + sum(min(o) for o in sure) / len(sure)) if sure and all(
        len(o) == 1 for o in sure) else math.nan
    status = outcomes.pop() if len(outcomes) == 1 else "fringe"
    return status, len(sure), possible, z


def hidden_reason(x, y, t_s):
    """Why a design point's centre cannot be seen at `t_s` (None when it can)."""
    p = np.array([x, y, float(terrain_z(np.array(x), np.array(y), t_s))])
    o = SITE_FROM_LIDAR_T
    v = p - o
    dist = float(np.linalg.norm(v))
    d = (v / dist)[None, :]
    if not in_fov(d @ SITE_FROM_LIDAR_R)[0]:
        return "fov"
    if truck_hit(o, d)[0] < dist - 0.05:
        return "occluder"
    if terrain_hit(o, d, t_s)[0] < dist - 0.05:
        return "terrain"
    return None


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


def cloud(t_ns, xyz, intensity):
    rec = np.zeros(len(xyz), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("i", "<f4")])
    rec["x"], rec["y"], rec["z"], rec["i"] = xyz[:, 0], xyz[:, 1], xyz[:, 2], intensity
    field = lambda name, off: M["sensor_msgs/msg/PointField"](  # noqa: E731
        name=name, offset=off, datatype=7, count=1)
    return M["sensor_msgs/msg/PointCloud2"](
        header=header(t_ns, "mast1/lidar"), height=1, width=len(xyz),
        fields=[field("x", 0), field("y", 4), field("z", 8), field("intensity", 12)],
        is_bigendian=False, point_step=16, row_step=16 * len(xyz),
        data=np.frombuffer(rec.tobytes(), dtype=np.uint8), is_dense=True)


SITE_TOML = """# Written by tests/python/write_grading_bag.py: a mast LiDAR over a sloped pad (rosbags).
scenario = "grading_third_party"

[[sources]]
source = "mast1"
topic = "/mast1/points"
parent_frame_id = "mast1/base_link"
kind = "mast"

[[designs]]
id = "pad_tp"
file = "design/pad.xml"
surface = "pad_tin"
cell_m = {cell_m}
tolerance_m = {tolerance_m}
"""


def main(out, seed=20260101):
    out.mkdir(parents=True, exist_ok=True)
    tin_area = write_landxml(out / "design" / "pad.xml")
    (out / "site.toml").write_text(SITE_TOML.format(cell_m=CELL_M, tolerance_m=TOLERANCE_M))
    rng = np.random.default_rng(seed)
    frames = int(round(DURATION_S * FRAME_HZ))
    log, log_before, points = CellLog(), None, 0
    with Writer(out / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as w:
        pc = w.add_connection("/mast1/points", "sensor_msgs/msg/PointCloud2", typestore=TS)
        tf = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=TS)
        msg = M["tf2_msgs/msg/TFMessage"](transforms=[
            transform(T0_NS, "site", "mast1/base_link", SITE_FROM_MAST_R, SITE_FROM_MAST_T),
            transform(T0_NS, "mast1/base_link", "mast1/lidar", MAST_FROM_LIDAR_R,
                      np.array(LIDAR_IN_MAST))])
        w.write(tf, T0_NS, bytes(TS.serialize_cdr(msg, msg.__msgtype__)))
        for k in range(frames):
            t_s = k / FRAME_HZ
            t_ns = T0_NS + round(t_s * 1e9)
            xyz, intensity, site = scan(rng, t_s)
            points += len(xyz)
            log.add(site, t_s)
            if log_before is None and t_s + 0.5 / FRAME_HZ >= BEFORE_CUT_S:
                log_before = log.copy()
            m = cloud(t_ns, xyz, intensity)
            w.write(pc, t_ns + 3_000_000, bytes(TS.serialize_cdr(m, m.__msgtype__)))

    x, y = design_points()
    end_s = (frames - 1) / FRAME_HZ
    rows = []
    for xk, yk in zip(x, y):
        z_design = float(design_z(xk, yk))
        status, sure, possible, z_roi = truth_status(log, xk, yk, z_design, end_s)
        before = truth_status(log_before, xk, yk, z_design, 0.0)[0]
        rows.append({
            "x_m": round(float(xk), 6), "y_m": round(float(yk), 6), "z_design_m": z_design,
            "z_truth_m": z_roi if math.isfinite(z_roi) else None,
            "band": BANDS[int(np.searchsorted(Y_EDGES, yk, side="right"))][0],
            "roi_cells_sure": sure, "roi_cells_possible": possible,
            "status": status, "status_before_cut": before,
            "hidden_by": (hidden_reason(xk, yk, end_s) or "sparse") if status == "unobserved" else None,
        })
    area = CELL_M * CELL_M
    count = lambda key, value: sum(1 for r in rows if r[key] == value)  # noqa: E731
    # A fringe point in a band within tolerance would be valid if the pipeline sees it.
    fringe_valid = sum(1 for r in rows if r["status"] == "fringe" and abs(
        float(offset(np.array(r["x_m"]), np.array(r["y_m"]), end_s))) <= TOLERANCE_M)
    truth = {
        "design_id": "pad_tp", "cell_m": CELL_M, "tolerance_m": TOLERANCE_M,
        "t0_ns": T0_NS, "frames": frames, "points": points,
        "cut_start_ns": T0_NS + round(CUT_START_S * 1e9), "cut_end_ns": T0_NS + round(CUT_END_S * 1e9),
        "before_cut_ns": T0_NS + round(BEFORE_CUT_S * 1e9),
        "design_points": len(rows), "design_area_m2": len(rows) * area, "tin_area_m2": tin_area,
        "graded_area_m2": count("status", "valid") * area,
        "graded_area_fringe_m2": fringe_valid * area,
        "graded_area_before_cut_m2": count("status_before_cut", "valid") * area,
        "counts": {s: count("status", s) for s in ("valid", "invalid", "unobserved", "fringe")},
        "hidden_by": {r: count("hidden_by", r) for r in ("occluder", "fov", "terrain", "sparse")},
        "design_points_truth": rows,
    }
    (out / "truth.json").write_text(json.dumps(truth, indent=1))
    print(json.dumps({k: v for k, v in truth.items() if k != "design_points_truth"}))


if __name__ == "__main__":
    main(Path(sys.argv[1]), *(int(a) for a in sys.argv[2:3]))
