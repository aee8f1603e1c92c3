"""Checks a `sitetwin sim record` directory with the tools a site office would open it with.

Usage: check_record.py <dir>
Parses site.toml with tomllib; reads every truth table with PyArrow and checks its columns and
types (`time` is timestamp[ns, UTC] in every table) and a few physical invariants, among them that
each mast's base in the bag's /tf_static composed with its true mount is its true pose; parses each
LandXML design with xml.etree; opens the IFC with ifcopenshell and matches its IfcColumn
elements with the schedule CSV; reads the truck template's PLY header. Prints 'N passed, N
failed' and exits non-zero on any failure.
"""
import argparse
import csv
import datetime
import math
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from checks import check, finish

TIME = pa.timestamp("ns", tz="UTC")
F64, STR, BOOL = pa.float64(), pa.string(), pa.bool_()
POSE = ["x_m", "y_m", "z_m", "qx", "qy", "qz", "qw"]
JOINTS = ["swing_rad", "boom_rad", "arm_rad", "bucket_rad"]
TABLES = {
    "grading": [("time", TIME), ("design_id", STR), ("graded_area_m2", F64), ("design_area_m2", F64)],
    "grading_cells": [("time", TIME), ("design_id", STR), ("x_m", F64), ("y_m", F64), ("valid", BOOL)],
    "loading": [("time", TIME), ("truck_id", STR), ("volume_m3", F64)],
    "columns": [("time", TIME), ("column_id", STR), ("height_m", F64)],
    "poses": [("time", TIME), ("id", STR), ("kind", STR), ("child_frame_id", STR)]
    + [(n, F64) for n in POSE + JOINTS],
    "spheres": [("time", TIME), ("sphere_id", STR)]
    + [(n, F64) for n in ("x_m", "y_m", "z_m", "surveyed_x_m", "surveyed_y_m", "surveyed_z_m", "radius_m")],
    "extrinsics": [("time", TIME), ("source", STR), ("kind", STR), ("parent_frame_id", STR), ("frame_id", STR)]
    + [(n, F64) for n in POSE + ["nominal_" + p for p in POSE] + ["error_m", "error_deg"]],
}
LANDXML = "{http://www.landxml.org/schema/LandXML-1.2}"


parser = argparse.ArgumentParser()
parser.add_argument("dir", type=Path)
args = parser.parse_args()
root = args.dir

with open(root / "site.toml", "rb") as f:
    site = tomllib.load(f)
scenario = site.get("scenario", "?")
for key in ("scenario", "seed", "duration_s", "bag", "site_origin", "sources", "machines", "spheres", "designs"):
    check(f"site.toml has {key}", key in site, sorted(site))
check("the bag named in site.toml exists", (root / site.get("bag", "-")).is_file(), site.get("bag"))
origin = site.get("site_origin", {})
check("site origin is a WGS 84 point", -90 <= origin.get("lat_deg", 99) <= 90 and -180 <= origin.get("lon_deg", 999) <= 180,
      origin)
topics = [s["topic"] for s in site.get("sources", [])]
check("source topics are distinct ROS names",
      len(set(topics)) == len(topics) and all(t.startswith("/") and "-" not in t for t in topics), topics)
expected_part = {"grading": "designs", "loading": "trucks", "columns": "columns"}.get(scenario)
check(f"a {scenario} recording has its design inputs", expected_part is None or site.get(expected_part), expected_part)

truth = {}
for name, schema in TABLES.items():
    path = root / site.get("truth_dir", "truth") / f"{name}.parquet"
    if not path.is_file():
        check(f"truth/{name}.parquet exists", False, path)
        continue
    table = pq.read_table(path)
    truth[name] = table
    got = [(f.name, f.type) for f in table.schema]
    check(f"truth/{name} has the contract's columns and types", got == schema, got)
    times = table.column("time").to_pylist() if "time" in table.column_names else []
    check(f"truth/{name} rows are in time order", all(a <= b for a, b in zip(times, times[1:])))

if "grading" in truth:
    rows = truth["grading"].to_pylist()
    check("graded area lies within the design area",
          all(0 <= r["graded_area_m2"] <= r["design_area_m2"] + 1e-9 for r in rows), rows[:3])
    check("grading truth exists for each design", {r["design_id"] for r in rows} >= {d["id"] for d in site.get("designs", [])}
          or not rows, rows[:1])
if "loading" in truth:
    check("truck volumes are non-negative", all(v >= 0 for v in truth["loading"].column("volume_m3").to_pylist()))
if "columns" in truth:
    check("column heights are non-negative", all(h >= 0 for h in truth["columns"].column("height_m").to_pylist()))
if "poses" in truth:
    rows = truth["poses"].to_pylist()
    norms = [math.sqrt(sum(r[q] ** 2 for q in ("qx", "qy", "qz", "qw"))) for r in rows]
    check("pose quaternions are unit", all(abs(n - 1) < 1e-9 for n in norms), norms[:3])
    excavators = [r for r in rows if r["kind"] == "excavator"]
    check("excavator poses carry joint angles", all(r["boom_rad"] is not None for r in excavators))
if "spheres" in truth:
    rows = truth["spheres"].to_pylist()
    listed = {s["id"]: s for s in site.get("spheres", [])}
    check("site.toml lists every sphere as surveyed",
          set(listed) == {r["sphere_id"] for r in rows}
          and all(listed[r["sphere_id"]]["x_m"] == r["surveyed_x_m"] for r in rows if r["sphere_id"] in listed),
          sorted(listed))
    check("surveyed centres lie within 2 cm of the truth",
          all(math.dist((r["x_m"], r["y_m"], r["z_m"]), (r["surveyed_x_m"], r["surveyed_y_m"], r["surveyed_z_m"])) < 0.02
              for r in rows))
if "extrinsics" in truth:
    sources = truth["extrinsics"].column("source").to_pylist()
    check("extrinsics cover every source", sorted(sources) == sorted(s["source"] for s in site.get("sources", [])),
          sources)



def compose(a, b):
    """(t, q) of a∘b for rigid transforms given as (translation, quaternion x y z w)."""
    (ta, (x, y, z, w)), (tb, (bx, by, bz, bw)) = a, b
    # rotate tb by qa: v + 2w(u×v) + 2u×(u×v), u = (x, y, z)
    u = (x, y, z)
    cross = lambda p, q: (p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0])
    c = cross(u, tb)
    cc = cross(u, c)
    t = tuple(ta[i] + tb[i] + 2 * w * c[i] + 2 * cc[i] for i in range(3))
    q = (w * bx + x * bw + y * bz - z * by, w * by - x * bz + y * bw + z * bx,
         w * bz + x * by - y * bx + z * bw, w * bw - x * bx - y * by - z * bz)
    return t, q


if "poses" in truth and "extrinsics" in truth:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(root / site["bag"], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        tf = next((d for _, _, _, d in reader.iter_decoded_messages(topics=["/tf_static"])), None)
    stated = {t.child_frame_id: t.transform for t in (tf.transforms if tf else [])}
    mounts = {r["source"]: r for r in truth["extrinsics"].to_pylist()}
    worst = 0.0
    for pose in (r for r in truth["poses"].to_pylist() if r["kind"] == "mast"):
        base, mount = stated.get(pose["id"] + "/base_link"), mounts.get(pose["id"])
        if base is None or mount is None:
            worst = math.inf
            continue
        b = ((base.translation.x, base.translation.y, base.translation.z),
             (base.rotation.x, base.rotation.y, base.rotation.z, base.rotation.w))
        m = ((mount["x_m"], mount["y_m"], mount["z_m"]), (mount["qx"], mount["qy"], mount["qz"], mount["qw"]))
        t, q = compose(b, m)
        sign = 1 if q[3] * pose["qw"] >= 0 else -1
        worst = max([worst] + [abs(t[i] - pose[k]) for i, k in enumerate(("x_m", "y_m", "z_m"))]
                    + [abs(sign * q[i] - pose[k]) for i, k in enumerate(("qx", "qy", "qz", "qw"))])
    check("each mast's /tf_static base with its true mount is its true sensor pose", worst < 1e-9, worst)

for design in site.get("designs", []):
    surfaces = ET.parse(root / design["file"]).getroot().iter(LANDXML + "Surface")
    surface = next(surfaces, None)
    points = surface.findall(f".//{LANDXML}P") if surface is not None else []
    faces = surface.findall(f".//{LANDXML}F") if surface is not None else []
    check(f"LandXML {design['file']} holds TIN {design['id']}",
          surface is not None and surface.get("name") == design["id"] and len(points) >= 4 and len(faces) >= 2,
          (len(points), len(faces)))

columns = site.get("columns")
if columns:
    import ifcopenshell  # only a columns recording needs it

    model = ifcopenshell.open(str(root / columns["ifc"]))
    check("IFC schema is IFC4", model.schema == "IFC4", model.schema)
    ifc_columns = model.by_type("IfcColumn")
    with open(root / columns["schedule"], newline="") as f:
        schedule = list(csv.DictReader(f))
    scheduled = {r["column_id"] for r in schedule}
    check("IfcColumn count equals the schedule's columns", len(ifc_columns) == len(scheduled),
          (len(ifc_columns), len(scheduled)))
    check("every IfcColumn is in the schedule by tag", {c.Tag for c in ifc_columns} == scheduled)
    dates = [datetime.datetime.fromisoformat(r["planned_date"]) for r in schedule]
    check("planned dates are UTC", all(d.utcoffset() == datetime.timedelta(0) for d in dates))
    if "columns" in truth:
        measured = set(truth["columns"].column("column_id").to_pylist())
        check("column truth names scheduled columns", measured <= scheduled, sorted(measured - scheduled))

trucks = site.get("trucks")
if trucks:
    with open(root / trucks["template"], "rb") as f:
        head = f.read(512).split(b"end_header")[0].decode("ascii", "replace").splitlines()
    vertices = next((int(line.split()[2]) for line in head if line.startswith("element vertex")), 0)
    check("truck template is a binary PLY with points",
          "format binary_little_endian 1.0" in head and vertices > 100, (head[:3], vertices))
    # The vessel the loading analysis measures: four rim corners forming a rectangle above the floor, and
    # the template's own points on the rim along them (the walls' tops, seen from the eight viewpoints).
    import numpy as np
    corners = np.array(trucks["vessel_corners_m"], dtype=float)
    edges = np.roll(corners, -1, axis=0) - corners
    check("vessel corners are a level rectangle",
          corners.shape == (4, 3) and np.ptp(corners[:, 2]) < 1e-9
          and all(abs(np.dot(edges[k, :2], edges[(k + 1) % 4, :2])) < 1e-6 for k in range(4)), corners)
    check("vessel floor is below the rim", trucks["floor_z_m"] < corners[0, 2], trucks["floor_z_m"])
    types = {"float": "<f4", "float32": "<f4", "double": "<f8", "uchar": "u1", "uint8": "u1"}
    props = [line.split() for line in head if line.startswith("property")]
    dtype = np.dtype([(p[2], types.get(p[1], "<f4")) for p in props])
    with open(root / trucks["template"], "rb") as f:
        data = f.read()
    start = data.index(b"end_header") + len(b"end_header\n")
    points = np.frombuffer(data[start:start + vertices * dtype.itemsize], dtype=dtype)
    lo, hi = corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)
    margin = 0.15
    near = ((points["x"] > lo[0] - margin) & (points["x"] < hi[0] + margin)
            & (points["y"] > lo[1] - margin) & (points["y"] < hi[1] + margin))
    inner = ((points["x"] > lo[0] + margin) & (points["x"] < hi[0] - margin)
             & (points["y"] > lo[1] + margin) & (points["y"] < hi[1] - margin))
    rim = near & ~inner & (np.abs(points["z"] - corners[0, 2]) < 0.03)
    check("the template's rim tops lie along the corners", int(rim.sum()) > 50, int(rim.sum()))
    check("the stand radius allows the drivers' offset", trucks["stand_radius_m"] >= 0.5, trucks["stand_radius_m"])
    pit = site.get("pit")
    check("the loading site has a pit dug by a listed machine",
          pit is not None and len(pit["polygon_m"]) >= 3
          and pit["machine"] in {m["id"] for m in site["machines"]}, pit)

finish()
