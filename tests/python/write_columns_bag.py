"""Writes a column-progress recording with third-party tools only, plus its truth from this script's geometry.

    write_columns_bag.py OUT_DIR [--seed N] [--epochs K]   (seed of the noise, the scan pattern's phase, the
                                                             workers and the survey; default 20261222;
                                                             K hourly scan epochs in the bag, 3..11, default 10)

Seven columns of this file's own layout rise by lifts on a slab, among formwork, scaffolding, workers, a
container and a wall; three mast LiDARs at odd poses scan them once an hour. Nothing here comes from
sitetwin: the layout, the schedule, the ray casting, the scan pattern and the truth are this file's.

OUT_DIR/bag/          rosbag2 folder (MCAP) written with `rosbags` (ROS2_HUMBLE typestore):
                      /mastN/points (sensor_msgs/PointCloud2, float32 x y z intensity; FRAMES_PER_SCAN
                      frames at 10 Hz once an hour, the masts 20 s apart) and /tf_static (site ->
                      mastN/base_link as surveyed, mastN/base_link -> mastN/lidar as installed: the nominal
                      mount, 2-3 cm and 0.3-0.5 deg off the true one the rays are cast from).
OUT_DIR/columns.ifc   IFC4 written with ifcopenshell, millimetres: site -> building -> storey, each placed
                      relative to its parent with its own offset and rotation about z; IfcColumn with an
                      extruded rectangle or circle of its design height, Name = Tag = the column id, GlobalId
                      from the id (the same for every seed).
OUT_DIR/schedule.csv  element_id,planned_start,planned_finish,planned_height_m: one 30-minute activity per
                      planned lift (RFC 3339, UTC), reaching planned_height_m.
OUT_DIR/cloud/epoch_NN.laz  one later epoch (not in the bag) as a photogrammetry export would give it: every
                      face a camera above the site sees, sampled at 1 cm (the slab at 2 cm, within 1.8 m of a
                      column), 5 mm (1σ) noise, site frame, LAS 1.4 point format 6 written with laspy + lazrs.
OUT_DIR/site.toml     the site file `sitetwin replay --site` reads: sources, [[spheres]] as surveyed, [columns].
OUT_DIR/truth.json    per epoch (and for the LAZ): its stamps and, per column, the true and planned height,
                      lifts poured, formwork and scaffolding present, and how many returns hit its top and its
                      sides (per mast); the masts' true and nominal mounts; the spheres' true centres.

The site (metres, site frame x east, y north, z up): ground z = 0, a slab x -3..17, y -3..13 whose top is
z = 0.153, the columns' base. Columns (centre x, y; yaw of the width axis; the true lifts are not the plan's
equal shares, and no level a lift leaves, base + k lifts, lies within 2 mm of a multiple of 5 mm;
the design tops, base + H, lie 2-3 mm off one):
  K1 rect 0.40 × 0.60 at (1.0, 1.5) 0°      H 3.0, lifts of 1.0147, on plan
  K2 rect 0.30 × 0.50 at (6.5, 0.8) 23°     H 3.6, lifts of 1.2097, first on plan, then 1 h and 2 h late
  K3 rect 0.50 × 0.35 at (12.2, 2.4) -41°   H 4.2, lifts of 1.3947, 1 h early; scaffolding while built
  K4 rect 0.35 × 0.80 at (3.2, 7.6) 90°     H 3.3, lifts of 1.1047, 1-2 h late (finished after the bag)
  R1 round ø 0.40 at (8.7, 5.1)             H 3.0, lifts of 1.4845, on plan
  R2 round ø 0.60 at (13.5, 8.9)            H 4.2, lifts of 1.4147, 1 h early then 1 h late; scaffolding
  R3 round ø 0.40 at (7.4, 10.2)            H 3.6, lifts of 1.1947, planned from 6.5 h, started at 10.5 h
A lift is poured at its hour + 0.5 (epochs are on the hour); for the one epoch after a pour a formwork of
2 cm boards stands 6 cm outside the faces around the new lift, 5 cm above the concrete (a 16-sided one
around a round column). Scaffolding: 48 mm standards 0.7 m outside the faces at the corners, up to the
design height + 1 m, ledgers every metre from 0.5 m. Three workers (ø 0.44 m, 1.75 m cylinders) stand
0.35-1.2 m from the faces of columns drawn each epoch. A 2.44 × 6.06 × 2.59 m container east of K3 and
R2 hides their lower parts from mast2, a 2.4 m wall north of K4 hides K4's from mast3 (both stand on the
slab, 2 m or more from any column). Four calibration spheres (r 0.35 m on 4 cm poles, 1.5-2.1 m up) stand
among the columns, 2.5 m or more from any, where every mast sees each.

The masts (x, y, height of the top): mast1 (-6, -5, 8.8 m), mast2 (17.5, -2.5, 5.6 m; the LiDAR rolled
3.5°), mast3 (3, 19, 7.2 m), each yawed and pitched at its own aim point near the field's middle. The scan
pattern is a Risley-prism rosette (two prisms at 2011.7 and -1377.3 Hz, six beams 0.7° apart, ±32° half
angle): non-repeating, denser at the centre and rim; 24 000 rays a frame, 3 % dropout, no return past
60 m, 10 mm (1σ) range noise.
"""

import argparse
import datetime
import json
import math
import uuid
from pathlib import Path

import numpy as np
from rotations import quaternion, rot_x, rot_y, rot_z
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from write_columns_ifc import rz, wrap

T0_NS = 1_772_434_800_000_000_000  # 2026-03-02T07:00:00Z, the first epoch
HOUR_NS = 3_600_000_000_000
FRAMES_PER_SCAN = 3
FRAME_S = 0.1
MAST_STAGGER_S = 20.0
RAYS = 24_000
RANGE_SIGMA_M = 0.010
DROPOUT = 0.03
MAX_RANGE_M = 60.0
LAZ_EPOCH = 11  # hours after the first epoch; after the bag's epochs
LAZ_SPACING_M, LAZ_SLAB_SPACING_M, LAZ_SIGMA_M = 0.01, 0.02, 0.005

SLAB = ((-3.0, -3.0), (17.0, 13.0))
SLAB_TOP_M = 0.153  # off the centimetre grid, as are the lifts: a codec's or a voxel grid's steps must not
# land on the truth
FORM_GAP_M, FORM_BOARD_M, FORM_ABOVE_M = 0.06, 0.02, 0.05
SCAFFOLD_OUT_M, TUBE_M = 0.7, 0.048

# id, shape, sizes (m), centre (x, y), yaw (deg), design height (m), true lift (m: the concrete's level
# after a lift is this many times the lift count, off the plan's equal shares; the last lift tops out at the
# design height), planned pour hours, true pour hours (lifts after the last epoch are not in the recording).
COLUMNS = [
    ("K1", "rect", (0.40, 0.60), (1.0, 1.5), 0.0, 3.0, 1.0147, (0.5, 2.5, 4.5), (0.5, 2.5, 4.5)),
    ("K2", "rect", (0.30, 0.50), (6.5, 0.8), 23.0, 3.6, 1.2097, (-0.5, 2.5, 5.5), (-0.5, 3.5, 7.5)),
    ("K3", "rect", (0.50, 0.35), (12.2, 2.4), -41.0, 4.2, 1.3947, (1.5, 4.5, 7.5), (0.5, 3.5, 6.5)),
    ("K4", "rect", (0.35, 0.80), (3.2, 7.6), 90.0, 3.3, 1.1047, (2.5, 5.5, 8.5), (4.5, 6.5, 10.5)),
    ("R1", "round", (0.40,), (8.7, 5.1), 0.0, 3.0, 1.4845, (0.5, 3.5), (0.5, 3.5)),
    ("R2", "round", (0.60,), (13.5, 8.9), 0.0, 4.2, 1.4147, (3.5, 5.5, 7.5), (2.5, 5.5, 8.5)),
    ("R3", "round", (0.40,), (7.4, 10.2), 0.0, 3.6, 1.1947, (6.5, 8.5, 10.5), (10.5, 12.5, 14.5)),
]
SCAFFOLDED = ("K3", "R2")

# IFC hierarchy: (offset in the parent, m; rotation about z, deg), each relative to the level above. The
# columns' world (= site) poses are fixed above; their placements are written relative to the storey.
IFC_SITE = ((-4.0, 3.0, 0.0), 12.0)
IFC_BUILDING = ((2.5, -1.0, 0.0), -30.0)
IFC_STOREY = ((1.0, 0.5, SLAB_TOP_M), 7.0)

# Calibration spheres: id, true centre, radius.
SPHERES = [("S1", (4.0, 3.5, 1.7), 0.35), ("S2", (9.8, 1.2, 2.0), 0.35),
           ("S3", (10.8, 7.4, 1.5), 0.35), ("S4", (5.0, 12.0, 2.1), 0.35)]
SURVEY_SIGMA_M = 0.002

# Masts: name, (x, y, height of the base_link at the top), aim point, roll (deg), mount error (m, deg).
MASTS = [("mast1", (-6.0, -5.0, 8.8), (7.0, 5.0, 0.5), 0.0, (0.03, 0.5)),
         ("mast2", (17.5, -2.5, 5.6), (7.5, 5.0, 1.5), 3.5, (0.02, 0.3)),
         ("mast3", (3.0, 19.0, 7.2), (8.0, 4.0, 0.8), 0.0, (0.025, 0.4))]
LIDAR_IN_MAST = np.array([0.12, 0.0, -0.05])
ROSETTE_HZ = (2011.7, -1377.3)
ROSETTE_HALF_RAD = math.radians(32.0)
BEAMS = [(math.radians(0.7) * math.cos(a), math.radians(0.7) * math.sin(a))
         for a in np.linspace(0.0, 2 * math.pi, 6, endpoint=False)]

CONTAINER = ((16.2, 4.0), 80.0, (2.44, 6.06), (SLAB_TOP_M, SLAB_TOP_M + 2.59))  # centre, yaw (deg), size, z
WALL = ((3.25, 9.6), 4.0, (3.5, 0.2), (SLAB_TOP_M, SLAB_TOP_M + 2.4))
WORKERS = 3

INTENSITY = {"ground": 30, "slab": 45, "column": 120, "formwork": 70, "scaffold": 200, "worker": 90,
             "sphere": 250, "pole": 180, "container": 80, "wall": 60}

TS = get_typestore(Stores.ROS2_HUMBLE)
M = TS.types


# ---- the scene: primitives with a ray test and a surface sampler ------------------------------------------

class Box:
    """A box turned by `yaw` about z: centre (x, y), half sizes (hx, hy), z0..z1."""

    def __init__(self, label, tag, centre, yaw, half, z):
        self.label, self.tag = label, tag
        self.c = np.array([centre[0], centre[1]], dtype=float)
        self.yaw = yaw
        self.lo = np.array([-half[0], -half[1], z[0]])
        self.hi = np.array([half[0], half[1], z[1]])
        self.r = rot_z(yaw)
        self.centre = np.array([centre[0], centre[1], (z[0] + z[1]) / 2])
        self.radius = math.sqrt(half[0] ** 2 + half[1] ** 2 + ((z[1] - z[0]) / 2) ** 2)

    def local(self, o, d):
        o = (o - np.array([self.c[0], self.c[1], 0.0])) @ self.r
        return o, d @ self.r

    def hit(self, o, d):
        o, d = self.local(o, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (self.lo - o) / d, (self.hi - o) / d
        t_near = np.nanmax(np.minimum(t1, t2), axis=1)
        t_far = np.nanmin(np.maximum(t1, t2), axis=1)
        return np.where((t_far >= t_near) & (t_far > 0), np.maximum(t_near, 0.0), np.inf)

    def sample(self, rng, s):
        """Points on the five faces but the bottom, about `s` apart, site frame."""
        pts = []
        lo, hi = self.lo, self.hi
        for axis in range(3):
            for side in ((lo[axis], hi[axis]) if axis < 2 else (hi[axis],)):
                a, b = [k for k in range(3) if k != axis]
                ua = np.arange(lo[a] + s / 2, hi[a], s)
                ub = np.arange(lo[b] + s / 2, hi[b], s)
                if len(ua) == 0 or len(ub) == 0:
                    continue
                ga, gb = np.meshgrid(ua, ub)
                p = np.empty((ga.size, 3))
                p[:, axis] = side
                p[:, a] = ga.ravel() + rng.uniform(-s / 3, s / 3, ga.size)
                p[:, b] = gb.ravel() + rng.uniform(-s / 3, s / 3, ga.size)
                p[:, a] = np.clip(p[:, a], lo[a], hi[a])
                p[:, b] = np.clip(p[:, b], lo[b], hi[b])
                pts.append(p)
        p = np.concatenate(pts)
        return p @ self.r.T + np.array([self.c[0], self.c[1], 0.0])


class Cylinder:
    """A vertical cylinder: centre (x, y), radius, z0..z1."""

    def __init__(self, label, tag, centre, radius, z):
        self.label, self.tag = label, tag
        self.c = np.array([centre[0], centre[1]], dtype=float)
        self.rad, self.z0, self.z1 = radius, z[0], z[1]
        self.centre = np.array([centre[0], centre[1], (z[0] + z[1]) / 2])
        self.radius = math.hypot(radius, (z[1] - z[0]) / 2)

    def hit(self, o, d):
        ox, oy = o[:, 0] - self.c[0], o[:, 1] - self.c[1]
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2 * (ox * d[:, 0] + oy * d[:, 1])
        c = ox * ox + oy * oy - self.rad ** 2
        disc = b * b - 4 * a * c
        with np.errstate(divide="ignore", invalid="ignore"):
            t_side = (-b - np.sqrt(np.where(disc >= 0, disc, np.nan))) / (2 * a)
            z = o[:, 2] + t_side * d[:, 2]
            t_side = np.where((disc >= 0) & (t_side > 0) & (z >= self.z0) & (z <= self.z1), t_side, np.inf)
            t = t_side
            for zc in (self.z1, self.z0):
                t_cap = (zc - o[:, 2]) / d[:, 2]
                x, y = ox + t_cap * d[:, 0], oy + t_cap * d[:, 1]
                ok = (t_cap > 0) & (x * x + y * y <= self.rad ** 2)
                t = np.minimum(t, np.where(ok, t_cap, np.inf))
        return np.nan_to_num(t, nan=np.inf)

    def sample(self, rng, s):
        n_a = max(8, int(2 * math.pi * self.rad / s))
        a = np.arange(n_a) * 2 * math.pi / n_a
        z = np.arange(self.z0 + s / 2, self.z1, s)
        ga, gz = np.meshgrid(a, z)
        ga = ga.ravel() + rng.uniform(-0.3, 0.3, ga.size) * 2 * math.pi / n_a
        side = np.stack([self.c[0] + self.rad * np.cos(ga), self.c[1] + self.rad * np.sin(ga),
                         gz.ravel()], axis=1)
        u = np.arange(-self.rad + s / 2, self.rad, s)
        gx, gy = np.meshgrid(u, u)
        inside = gx * gx + gy * gy <= self.rad ** 2
        top = np.stack([self.c[0] + gx[inside], self.c[1] + gy[inside],
                        np.full(inside.sum(), self.z1)], axis=1)
        return np.concatenate([side, top])


class Sphere:
    def __init__(self, label, tag, centre, radius):
        self.label, self.tag = label, tag
        self.c, self.rad = np.asarray(centre, dtype=float), radius
        self.centre, self.radius = self.c, radius

    def hit(self, o, d):
        oc = o - self.c
        b = np.einsum("ij,ij->i", oc, d)
        c = np.einsum("ij,ij->i", oc, oc) - self.rad ** 2
        disc = b * b - c  # d is unit
        t = -b - np.sqrt(np.where(disc >= 0, disc, 0.0))
        return np.where((disc >= 0) & (t > 0), t, np.inf)

    def sample(self, rng, s):
        n = int(4 * math.pi * self.rad ** 2 / s ** 2)
        k = np.arange(n) + 0.5
        phi = np.arccos(1 - 2 * k / n)
        theta = math.pi * (1 + 5 ** 0.5) * k
        return self.c + self.rad * np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi),
                                             np.cos(phi)], axis=1)


def lifts_by(pours_h, t_h):
    return sum(1 for p in pours_h if p <= t_h)


def column_state(col, t_h):
    """(true height, lifts poured, hours since the last pour or None) at hour t_h."""
    _, _, _, _, _, height, lift, _, true = col
    n = lifts_by(true, t_h)
    h = min(height, n * lift) if n < len(true) else height
    since = t_h - true[n - 1] if n else None
    return h, n, since


def planned_height(col, t_h):
    """The schedule's height at t_h: each lift's activity runs from its pour hour - 0.4 to + 0.1 and raises
    the plan linearly to its planned top (sitetwin's reading of an activity with a planned height)."""
    planned = col[7]
    h = 0.0
    for k, p in enumerate(planned):
        top = planned_top(col, k)
        start, finish = p - 0.4, p + 0.1
        if t_h >= finish:
            h = top
        elif t_h > start:
            h += (top - h) * (t_h - start) / (finish - start)
            break
        else:
            break
    return h


def planned_top(col, k):
    """The plan's height after lift k (from 0): equal shares of the design height, to the millimetre."""
    return round(col[5] * (k + 1) / len(col[7]), 3)


def formwork(col, top_m, lift):
    """Boards 2 cm thick FORM_GAP_M outside the faces of the newest lift, FORM_ABOVE_M above it."""
    name, shape, sizes, (x, y), deg, *_ = col
    z = (max(SLAB_TOP_M, SLAB_TOP_M + top_m - lift - 0.02), SLAB_TOP_M + top_m + FORM_ABOVE_M)
    boards = []
    if shape == "rect":
        yaw = math.radians(deg)
        r = rot_z(yaw)[:2, :2]
        hx, hy = sizes[0] / 2 + FORM_GAP_M, sizes[1] / 2 + FORM_GAP_M
        t = FORM_BOARD_M / 2
        for (cx, cy), half in [((hx + t, 0.0), (t, hy + 2 * t)), ((-hx - t, 0.0), (t, hy + 2 * t)),
                               ((0.0, hy + t), (hx, t)), ((0.0, -hy - t), (hx, t))]:
            c = np.array([x, y]) + r @ np.array([cx, cy])
            boards.append(Box("formwork", name, c, yaw, half, z))
    else:
        n = 16
        rad = sizes[0] / 2 + FORM_GAP_M + FORM_BOARD_M / 2
        half_w = rad * math.tan(math.pi / n) + 0.005
        for k in range(n):
            a = 2 * math.pi * k / n
            c = (x + rad * math.cos(a), y + rad * math.sin(a))
            boards.append(Box("formwork", name, c, a, (FORM_BOARD_M / 2, half_w), z))
    return boards


def scaffolding(col):
    """Standards at the corners SCAFFOLD_OUT_M outside the faces, ledgers every metre from 0.5 m."""
    name, shape, sizes, (x, y), deg, height, *_ = col
    yaw = math.radians(deg)
    hx = sizes[0] / 2 + SCAFFOLD_OUT_M
    hy = (sizes[1] if shape == "rect" else sizes[0]) / 2 + SCAFFOLD_OUT_M
    r = rot_z(yaw)[:2, :2]
    top = SLAB_TOP_M + height + 1.0
    parts = []
    for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
        c = np.array([x, y]) + r @ np.array([sx * hx, sy * hy])
        parts.append(Cylinder("scaffold", name, c, TUBE_M / 2, (SLAB_TOP_M, top)))
    t = TUBE_M / 2
    for z in np.arange(SLAB_TOP_M + 0.5, top, 1.0):
        for (cx, cy), half in [((hx, 0.0), (t, hy)), ((-hx, 0.0), (t, hy)), ((0.0, hy), (hx, t)),
                               ((0.0, -hy), (hx, t))]:
            c = np.array([x, y]) + r @ np.array([cx, cy])
            parts.append(Box("scaffold", name, c, yaw, half, (z - t, z + t)))
    return parts


def workers(rng):
    """Three workers, each near a column drawn for the epoch, off its faces by 0.35-1.2 m."""
    out = []
    for k, i in enumerate(rng.choice(len(COLUMNS), WORKERS, replace=False)):
        col = COLUMNS[i]
        reach = max(col[2]) / 2 + 0.22 + rng.uniform(0.35, 1.2)
        a = rng.uniform(0, 2 * math.pi)
        out.append(Cylinder("worker", f"worker{k + 1}", (col[3][0] + reach * math.cos(a),
                                                         col[3][1] + reach * math.sin(a)),
                            0.22, (SLAB_TOP_M, SLAB_TOP_M + 1.75)))
    return out


def scene(rng, t_h):
    """Every primitive of the site at hour t_h, and the truth of each column."""
    (x0, y0), (x1, y1) = SLAB
    prims = [Box("slab", "slab", ((x0 + x1) / 2, (y0 + y1) / 2), 0.0, ((x1 - x0) / 2, (y1 - y0) / 2),
                 (-0.01, SLAB_TOP_M))]
    truth = {}
    for col in COLUMNS:
        name, shape, sizes, (x, y), deg, height, lift, *_ = col
        h, n, since = column_state(col, t_h)
        form = since is not None and since < 1.0
        scaf = name in SCAFFOLDED and 0.0 < h < height
        if h > 0:
            if shape == "rect":
                prims.append(Box("column", name, (x, y), math.radians(deg), (sizes[0] / 2, sizes[1] / 2),
                                 (SLAB_TOP_M, SLAB_TOP_M + h)))
            else:
                prims.append(Cylinder("column", name, (x, y), sizes[0] / 2, (SLAB_TOP_M, SLAB_TOP_M + h)))
        if form:
            prims += formwork(col, h, lift)
        if scaf:
            prims += scaffolding(col)
        truth[name] = {"height_m": h, "planned_height_m": planned_height(col, t_h), "lifts": n,
                       "design_height_m": height, "formwork": form, "scaffolding": scaf}
    for label, ((cx, cy), deg, (w, d), z) in (("container", CONTAINER), ("wall", WALL)):
        prims.append(Box(label, label, (cx, cy), math.radians(deg), (w / 2, d / 2), z))
    for sid, c, r in SPHERES:
        prims.append(Sphere("sphere", sid, c, r))
        prims.append(Cylinder("pole", sid, c[:2], 0.02, (0.0, c[2] - r + 0.01)))
    prims += workers(rng)
    return prims, truth


def cast(prims, o, d):
    """First hit of each unit ray: parameter (inf: ground or nothing) and the primitive's index (-1: ground).
    Only rays passing within a primitive's bounding sphere are tested against it."""
    o = np.ascontiguousarray(np.broadcast_to(o, d.shape))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d[:, 2] < -1e-9, -o[:, 2] / d[:, 2], np.inf)  # the ground, z = 0
    which = np.full(len(d), -1)
    for k, p in enumerate(prims):
        oc = p.centre - o
        along = np.einsum("ij,ij->i", oc, d)
        miss2 = np.einsum("ij,ij->i", oc, oc) - along * along
        idx = np.nonzero((miss2 <= p.radius ** 2) & (along > -p.radius))[0]
        if len(idx) == 0:
            continue
        tk = p.hit(o[idx], d[idx])
        closer = tk < t[idx]
        t[idx[closer]], which[idx[closer]] = tk[closer], k
    return t, which


# ---- the masts ---------------------------------------------------------------------------------------------

def mast_mounts(rng):
    """Per mast: site_from_base (surveyed, exact) and the true and nominal base_from_lidar."""
    mounts = []
    for name, (x, y, h), aim, roll, (err_m, err_deg) in MASTS:
        lidar_site = np.array([x, y, h]) + rot_z(math.atan2(aim[1] - y, aim[0] - x)) @ LIDAR_IN_MAST
        v = np.array(aim) - lidar_site
        yaw = math.atan2(v[1], v[0])
        pitch = math.atan2(-v[2], math.hypot(v[0], v[1]))
        r_base, t_base = rot_z(yaw), np.array([x, y, h])
        r_true = rot_y(pitch) @ rot_x(math.radians(roll))
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        a = math.radians(err_deg)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        r_err = np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * k @ k  # Rodrigues
        dt = rng.normal(size=3)
        dt *= err_m / np.linalg.norm(dt)
        mounts.append({"name": name, "r_base": r_base, "t_base": t_base, "r_true": r_true,
                       "t_true": LIDAR_IN_MAST.copy(), "r_nominal": r_err @ r_true,
                       "t_nominal": LIDAR_IN_MAST + dt, "yaw": yaw, "pitch": pitch, "roll": math.radians(roll)})
    return mounts


def rosette(rng, t0_s):
    """RAYS unit directions (LiDAR frame) of a Risley-prism rosette frame starting at t0_s, s."""
    t = t0_s + np.sort(rng.uniform(0.0, FRAME_S, RAYS // len(BEAMS)))
    w1, w2 = 2 * math.pi * ROSETTE_HZ[0], 2 * math.pi * ROSETTE_HZ[1]
    ux = 0.5 * ROSETTE_HALF_RAD * (np.cos(w1 * t) + np.cos(w2 * t))
    uy = 0.5 * ROSETTE_HALF_RAD * (np.sin(w1 * t) + np.sin(w2 * t))
    az = np.concatenate([ux + bx for bx, _ in BEAMS])
    el = np.concatenate([uy + by for _, by in BEAMS])
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)


def scan_frame(rng, mount, prims, t0_s):
    """One frame: float32 points and intensities in the LiDAR frame, and the hit primitive of each."""
    r = mount["r_base"] @ mount["r_true"]
    o = mount["t_base"] + mount["r_base"] @ mount["t_true"]
    d_l = rosette(rng, t0_s)
    d = d_l @ r.T
    t, which = cast(prims, np.broadcast_to(o, d.shape), d)
    keep = np.isfinite(t) & (t < MAX_RANGE_M) & (t > 0.5) & (rng.uniform(size=len(t)) >= DROPOUT)
    rng_m = t[keep] + rng.normal(0.0, RANGE_SIGMA_M, keep.sum())
    xyz = (d_l[keep] * rng_m[:, None]).astype(np.float32)
    by_prim = np.array([INTENSITY[p.label] for p in prims] + [INTENSITY["ground"]], float)
    intensity = by_prim[which[keep]] + rng.uniform(-5, 5, keep.sum())  # index -1: the ground
    site = o + d[keep] * t[keep, None]
    return xyz, intensity.astype(np.float32), which[keep], site


def count_hits(prims, which, site, counts, mast):
    """Adds the returns on each column's top face and its sides to `counts[column][mast]`."""
    for k, p in enumerate(prims):
        if p.label != "column":
            continue
        on = which == k
        top = on & (site[:, 2] > p.z1 - 1e-6) if isinstance(p, Cylinder) else on & (site[:, 2] > p.hi[2] - 1e-6)
        c = counts[p.tag].setdefault(mast, [0, 0])
        c[0] += int(top.sum())
        c[1] += int((on & ~top).sum())


# ---- the photogrammetry export -------------------------------------------------------------------------------

def photogrammetry(rng, prims):
    """The faces cameras above the site see (four obliques from 30 m, a nadir one), sampled and noised."""
    (x0, y0), (x1, y1) = SLAB
    pts, labels = [], []
    for k, p in enumerate(prims):
        if p.label in ("slab", "sphere", "pole", "wall"):
            continue
        s = p.sample(rng, LAZ_SPACING_M)
        pts.append(s)
        labels.append(np.full(len(s), k))
    # The slab near the columns.
    gx, gy = np.meshgrid(np.arange(x0, x1, LAZ_SLAB_SPACING_M), np.arange(y0, y1, LAZ_SLAB_SPACING_M))
    near = np.zeros(gx.shape, bool)
    for col in COLUMNS:
        near |= np.hypot(gx - col[3][0], gy - col[3][1]) <= max(col[2]) / 2 + 1.8
    slab = np.stack([gx[near], gy[near], np.full(near.sum(), SLAB_TOP_M)], axis=1)
    slab[:, :2] += rng.uniform(-LAZ_SLAB_SPACING_M / 3, LAZ_SLAB_SPACING_M / 3, (len(slab), 2))
    pts.append(slab)
    labels.append(np.zeros(len(slab), int))
    p = np.concatenate(pts)
    label = np.concatenate(labels)
    inside = (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
    p, label = p[inside], label[inside]
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    cameras = [centre + np.array([0.0, 0.0, 40.0])] + [
        centre + np.array([30.0 * math.cos(a), 30.0 * math.sin(a), 25.0])
        for a in np.linspace(0.25, 0.25 + 2 * math.pi, 4, endpoint=False)]
    seen = np.zeros(len(p), bool)
    for cam in cameras:
        idx = np.nonzero(~seen)[0]
        for chunk in np.array_split(idx, max(1, len(idx) // 400_000)):
            d = cam - p[chunk]
            dist = np.linalg.norm(d, axis=1)
            d /= dist[:, None]
            o = p[chunk] + 1e-3 * d
            t, _ = cast(prims, o, d)
            seen[chunk] = t >= dist - 1e-3
    p, label = p[seen], label[seen]
    p = p + rng.normal(0.0, LAZ_SIGMA_M, p.shape)
    return p, label


def write_laz(path, xyz, label, prims):
    import laspy

    path.parent.mkdir(parents=True, exist_ok=True)
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = np.floor(xyz.min(axis=0))
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    names = [p.label for p in prims]
    las.intensity = np.array([INTENSITY[n] * 200 for n in names], dtype=np.uint16)[label]
    # ASPRS classes: 2 ground (the slab), 6 building (columns), 1 unclassified (the rest).
    las.classification = np.array([2 if n == "slab" else 6 if n == "column" else 1 for n in names],
                                  dtype=np.uint8)[label]
    las.write(str(path))


# ---- the files -----------------------------------------------------------------------------------------------

def column_guid(name):
    import ifcopenshell.guid

    return ifcopenshell.guid.compress(uuid.uuid5(uuid.NAMESPACE_URL, f"sitetwin-third-party/{name}").hex)


def write_ifc(path):
    """The columns as designed, millimetres, placed relative to a rotated storey (ifcopenshell writes each
    placement relative to its parent's from the world matrix)."""
    import ifcopenshell
    import ifcopenshell.api.aggregate
    import ifcopenshell.api.context
    import ifcopenshell.api.geometry
    import ifcopenshell.api.project
    import ifcopenshell.api.root
    import ifcopenshell.api.spatial
    import ifcopenshell.api.unit
    import ifcopenshell.util.placement

    scale = 1000.0
    model = ifcopenshell.api.project.create_file(version="IFC4")
    project = ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Columns third party")
    project.GlobalId = column_guid("project")
    ifcopenshell.api.unit.assign_unit(model)  # ifcopenshell's default: millimetres
    model3d = ifcopenshell.api.context.add_context(model, context_type="Model")
    body = ifcopenshell.api.context.add_context(model, context_type="Model", context_identifier="Body",
                                                target_view="MODEL_VIEW", parent=model3d)
    parent, matrix = project, np.eye(4)
    for ifc_class, name, (offset, deg) in [("IfcSite", "Site", IFC_SITE), ("IfcBuilding", "Building", IFC_BUILDING),
                                           ("IfcBuildingStorey", "Level 0", IFC_STOREY)]:
        level = ifcopenshell.api.root.create_entity(model, ifc_class=ifc_class, name=name)
        level.GlobalId = column_guid(name)
        ifcopenshell.api.aggregate.assign_object(model, relating_object=parent, products=[level])
        matrix = matrix @ rz(deg, offset)
        ifcopenshell.api.geometry.edit_object_placement(model, product=level, matrix=matrix.copy(), is_si=True)
        parent = level
    storey = parent
    for name, shape, sizes, (x, y), deg, height, *_ in COLUMNS:
        column = ifcopenshell.api.root.create_entity(model, ifc_class="IfcColumn", name=name)
        column.GlobalId = column_guid(name)
        column.Tag = name
        ifcopenshell.api.spatial.assign_container(model, relating_structure=storey, products=[column])
        world_from_column = rz(deg, (x, y, SLAB_TOP_M))
        ifcopenshell.api.geometry.edit_object_placement(model, product=column, matrix=world_from_column.copy(),
                                                        is_si=True)
        position = model.createIfcAxis2Placement2D(model.createIfcCartesianPoint((0.0, 0.0)), None)
        if shape == "rect":
            profile = model.createIfcRectangleProfileDef("AREA", None, position, sizes[0] * scale, sizes[1] * scale)
        else:
            profile = model.createIfcCircleProfileDef("AREA", None, position, sizes[0] / 2 * scale)
        solid = model.createIfcExtrudedAreaSolid(
            profile, model.createIfcAxis2Placement3D(model.createIfcCartesianPoint((0.0, 0.0, 0.0)), None, None),
            model.createIfcDirection((0.0, 0.0, 1.0)), height * scale)
        rep = model.createIfcShapeRepresentation(body, "Body", "SweptSolid", [solid])
        ifcopenshell.api.geometry.assign_representation(model, product=column, representation=rep)
        placement = column.ObjectPlacement
        assert placement.PlacementRelTo == storey.ObjectPlacement, "column placement not relative"
        local = np.array(ifcopenshell.util.placement.get_local_placement(placement))
        local[:3, 3] /= scale
        assert np.allclose(local, world_from_column, atol=1e-9), (name, local, world_from_column)
    # The relationships ifcopenshell made get GlobalIds from their order, and the header a fixed stamp, so the
    # same script writes the same bytes.
    named = {column_guid(c[0]) for c in COLUMNS}
    for k, e in enumerate(model.by_type("IfcRoot")):
        if e.GlobalId not in named and not e.is_a("IfcProject") and not e.is_a("IfcSpatialStructureElement"):
            e.GlobalId = column_guid(f"{e.is_a()}/{k}")
    model.header.file_name.time_stamp = rfc3339(0.0)
    model.write(str(path))


def rfc3339(t_h):
    t = datetime.datetime.fromtimestamp(T0_NS / 1e9, datetime.timezone.utc) + datetime.timedelta(hours=t_h)
    return t.strftime("%Y-%m-%dT%H:%M:%SZ")


def schedule_csv():
    rows = ["element_id,planned_start,planned_finish,planned_height_m"]
    for col in COLUMNS:
        for k, p in enumerate(col[7]):
            rows.append(f"{col[0]},{rfc3339(p - 0.4)},{rfc3339(p + 0.1)},{planned_top(col, k):.3f}")
    return "\n".join(rows) + "\n"


def site_toml(surveyed):
    sources = "".join(
        f'\n[[sources]]\nsource = "{m[0]}"\ntopic = "/{m[0]}/points"\nparent_frame_id = "{m[0]}/base_link"\n'
        f'kind = "mast"\n' for m in MASTS)
    spheres = "".join(
        f'\n[[spheres]]\nid = "{sid}"\nx_m = {c[0]:.4f}\ny_m = {c[1]:.4f}\nz_m = {c[2]:.4f}\nradius_m = {r}\n'
        for (sid, _, r), c in zip(SPHERES, surveyed))
    return ("# Written by tests/python/write_columns_bag.py: three masts over seven columns (rosbags, ifcopenshell).\n"
            'scenario = "columns_third_party"\n' + sources + spheres +
            '\n[columns]\nifc = "columns.ifc"\nschedule = "schedule.csv"\n'
            f"sources = {json.dumps([m[0] for m in MASTS])}\n"
            # Ten hourly epochs: one as-built surface, not one per minute of capture time (46 snapshots of
            # the 380 k-cell map once held analytics long enough for zenoh to close its transport).
            '\n[grading]\nsurface_interval_s = 86400.0\n')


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


def pose_json(r, t):
    return {"xyz_m": [float(v) for v in t], "xyzw": [float(v) for v in quaternion(r)]}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--seed", type=int, default=20261222)
    parser.add_argument("--epochs", type=int, default=10)
    args = parser.parse_args()
    assert 3 <= args.epochs <= LAZ_EPOCH, "--epochs must be in 3..11 (the LAZ epoch comes after them)"
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    mounts = mast_mounts(rng)
    surveyed = [np.array(c) + rng.normal(0.0, SURVEY_SIGMA_M, 3) for _, c, _ in SPHERES]
    write_ifc(out / "columns.ifc")
    (out / "schedule.csv").write_text(schedule_csv())
    (out / "site.toml").write_text(site_toml(surveyed))

    epochs, points, frames = [], 0, 0
    with Writer(out / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as w:
        tf = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=TS)
        conns = {m[0]: w.add_connection(f"/{m[0]}/points", "sensor_msgs/msg/PointCloud2", typestore=TS)
                 for m in MASTS}
        transforms = []
        for m in mounts:
            transforms.append(transform(T0_NS, "site", f"{m['name']}/base_link", m["r_base"], m["t_base"]))
            transforms.append(transform(T0_NS, f"{m['name']}/base_link", f"{m['name']}/lidar", m["r_nominal"],
                                        m["t_nominal"]))
        msg = M["tf2_msgs/msg/TFMessage"](transforms=transforms)
        w.write(tf, T0_NS - 1_000_000_000, bytes(TS.serialize_cdr(msg, msg.__msgtype__)))
        for k in range(args.epochs):
            prims, truth = scene(rng, float(k))
            counts = {c[0]: {} for c in COLUMNS}
            stamps = []
            for j, m in enumerate(mounts):
                for f in range(FRAMES_PER_SCAN):
                    t_s = k * 3600.0 + j * MAST_STAGGER_S + f * FRAME_S
                    t_ns = T0_NS + round(t_s * 1e9)
                    xyz, intensity, which, site = scan_frame(rng, m, prims, t_s)
                    count_hits(prims, which, site, counts, m["name"])
                    points += len(xyz)
                    frames += 1
                    stamps.append(t_ns)
                    c = cloud(t_ns, f"{m['name']}/lidar", xyz, intensity)
                    w.write(conns[m["name"]], t_ns + 2_000_000, bytes(TS.serialize_cdr(c, c.__msgtype__)))
            for name, t in truth.items():
                t["returns_top_side"] = counts[name]
            epochs.append({"index": k, "hour": k, "first_ns": min(stamps), "last_ns": max(stamps),
                           "columns": truth})

    prims, truth = scene(rng, float(LAZ_EPOCH))
    xyz, label = photogrammetry(rng, prims)
    laz_name = f"cloud/epoch_{LAZ_EPOCH:02d}.laz"
    write_laz(out / laz_name, xyz, label, prims)
    laz = {"file": laz_name, "hour": LAZ_EPOCH, "stamp_ns": T0_NS + LAZ_EPOCH * HOUR_NS, "points": len(xyz),
           "spacing_m": LAZ_SPACING_M, "sigma_m": LAZ_SIGMA_M, "columns": truth}

    columns = []
    for name, shape, sizes, (x, y), deg, height, lift, planned, true in COLUMNS:
        c = {"name": name, "global_id": column_guid(name), "shape": shape, "base_m": [x, y, SLAB_TOP_M],
             "yaw_rad": wrap(math.radians(deg)), "height_m": height, "true_lift_m": lift,
             "planned_tops_m": [planned_top(COLUMNS[len(columns)], k) for k in range(len(planned))],
             "planned_pour_ns": [T0_NS + round(p * HOUR_NS) for p in planned],
             "true_pour_ns": [T0_NS + round(p * HOUR_NS) for p in true]}
        c.update({"width_m": sizes[0], "depth_m": sizes[1]} if shape == "rect" else {"diameter_m": sizes[0]})
        columns.append(c)
    truth = {
        "t0_ns": T0_NS, "seed": args.seed, "frames": frames, "points": points, "slab_top_m": SLAB_TOP_M,
        "columns": columns, "epochs": epochs, "laz": laz,
        "masts": [{"name": m["name"], "site_from_base": pose_json(m["r_base"], m["t_base"]),
                   "base_from_lidar_true": pose_json(m["r_true"], m["t_true"]),
                   "base_from_lidar_nominal": pose_json(m["r_nominal"], m["t_nominal"]),
                   "yaw_rad": m["yaw"], "pitch_rad": m["pitch"], "roll_rad": m["roll"]} for m in mounts],
        "spheres": [{"id": sid, "centre_m": list(c), "surveyed_m": [float(v) for v in s], "radius_m": r}
                    for (sid, c, r), s in zip(SPHERES, surveyed)],
    }
    (out / "truth.json").write_text(json.dumps(truth, indent=1))
    print(json.dumps({"frames": frames, "points": points, "laz_points": len(xyz)}))


if __name__ == "__main__":
    main()
