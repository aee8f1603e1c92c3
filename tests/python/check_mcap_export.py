"""Reads `sitetwin export mcap`'s file as Foxglove would and compares it with the archive it came from.

Usage: check_mcap_export.py <scene.mcap> <archive root> <site> [--from-ns N] [--to-ns N]
The MCAP Python reader lists the channels; every message is decoded with google.protobuf from the
FileDescriptorSet stored as its schema (no sitetwin or Foxglove code), then compared with the archive
read by pyarrow: one foxglove.FrameTransform on /tf per machine_poses row (translation and rotation
equal), one foxglove.PointCloud per archived frame of site_cloud_points (x y z intensity equal to
float32 precision), one foxglove.Grid per surface_cells snapshot (each cell's elevation at its
column and row). Prints 'N passed, N failed' and exits non-zero on any failure.
"""
import argparse
import math
import struct

import numpy as np
from collections import defaultdict

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from checks import check, finish


WINDOW = (-(2**63), 2**63 - 1)


def table(root, name, site):
    path = f"{root}/{name}"
    data = ds.dataset(path, format="parquet", partitioning="hive").to_table()
    for k, field in enumerate(data.schema):
        if pa.types.is_timestamp(field.type):
            data = data.set_column(k, field.name, data[field.name].cast(pa.int64()))  # ns, exactly
    rows = data.to_pylist()
    return [r for r in rows if str(r["site"]) == site and WINDOW[0] <= r["time"] <= WINDOW[1]]


def cloud_frames(root, site):
    """site_cloud_points of `site` as {(time ns, source): float32 xyz array}, read column-wise."""
    data = ds.dataset(f"{root}/site_cloud_points", format="parquet", partitioning="hive").to_table()
    data = data.filter(pc.equal(pc.cast(data["site"], pa.string()), site))
    time = data["time"].cast(pa.int64()).to_numpy()
    keep = (time >= WINDOW[0]) & (time <= WINDOW[1])
    data, time = data.filter(pa.array(keep)), time[keep]
    source = np.array(pc.cast(data["source"], pa.string()).to_pylist(), dtype=object)
    columns = [data[c].to_numpy(zero_copy_only=False) for c in ("x_m", "y_m", "z_m", "intensity")]
    xyz = np.stack(columns, axis=1).astype(np.float32)  # x y z intensity, NaN for a null intensity
    frames = {}
    order = np.lexsort((source.astype(str), time))
    keys = list(zip(time[order].tolist(), source[order].tolist()))
    start = 0
    for k in range(1, len(keys) + 1):
        if k == len(keys) or keys[k] != keys[start]:
            frames[keys[start]] = xyz[order[start:k]]
            start = k
    return frames


def decoders(reader):
    """A protobuf class per schema id, built from the schema's FileDescriptorSet."""
    pool = descriptor_pool.DescriptorPool()
    classes = {}
    for schema in reader.get_summary().schemas.values():
        fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        for f in fds.file:
            try:
                pool.Add(f)
            except (TypeError, ValueError):
                pass  # the same file again (Timestamp, Vector3 … are shared)
        desc = pool.FindMessageTypeByName(schema.name)
        classes[schema.id] = message_factory.GetMessageClass(desc)
    return classes


def ns(ts):
    """A google.protobuf.Timestamp (Foxglove's schemas use the well-known type) in ns."""
    return ts.seconds * 1_000_000_000 + ts.nanos


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mcap")
    ap.add_argument("root")
    ap.add_argument("site")
    ap.add_argument("--from-ns", type=int, help="the export's --from, ns: archive rows before it are left out")
    ap.add_argument("--to-ns", type=int, help="the export's --to, ns")
    args = ap.parse_args()
    global WINDOW
    WINDOW = (WINDOW[0] if args.from_ns is None else args.from_ns, WINDOW[1] if args.to_ns is None else args.to_ns)

    with open(args.mcap, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.id: s for s in summary.schemas.values()}
        channels = {c.id: c for c in summary.channels.values()}
        by_topic = {c.topic: schemas[c.schema_id].name for c in channels.values()}
        check("the surface is a foxglove.Grid", by_topic.get("/site/surface") == "foxglove.Grid", by_topic)
        check("/tf holds foxglove.FrameTransform", by_topic.get("/tf") == "foxglove.FrameTransform", by_topic)
        clouds = [t for t in by_topic if t.startswith("/site/cloud/")]
        check("every cloud topic is a foxglove.PointCloud",
              clouds and all(by_topic[t] == "foxglove.PointCloud" for t in clouds), by_topic)
        check("every schema is protobuf", all(s.encoding == "protobuf" for s in schemas.values()))
        check("every channel is protobuf", all(c.message_encoding == "protobuf" for c in channels.values()))
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        check("the file names its site", meta.get("sitetwin", {}).get("site") == args.site, meta)
        classes = decoders(reader)
        messages = defaultdict(list)
        last = -1
        ordered = True
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            msg = classes[schema.id].FromString(message.data)
            stamp = ns(msg.timestamp)
            ordered &= message.log_time >= last
            last = message.log_time
            messages[channel.topic].append((message.log_time, stamp, msg))
    check("messages come back in log-time order", ordered)
    check("each message's log time is its timestamp",
          all(lt == st for topic in messages.values() for lt, st, _ in topic))

    poses = table(args.root, "machine_poses", args.site)
    tf = messages["/tf"]
    check("one transform per machine_poses row", len(tf) == len(poses) > 0, f"{len(tf)} vs {len(poses)}")
    want = sorted((p["time"], p["source"]) for p in poses)
    got = sorted((lt, m.child_frame_id) for lt, _, m in tf)
    check("transforms are at the poses' times, one per source", want == got, f"{want[:3]} vs {got[:3]}")
    by_key = {(p["time"], p["source"]): p for p in poses}
    worst = 0.0
    for lt, _, m in tf:
        p = by_key.get((lt, m.child_frame_id))
        if p is None:
            worst = math.inf
            continue
        t, q = m.translation, m.rotation
        worst = max(worst, abs(t.x - p["x_m"]), abs(t.y - p["y_m"]), abs(t.z - p["z_m"]),
                    abs(q.w - p["qw"]), abs(q.x - p["qx"]), abs(q.y - p["qy"]), abs(q.z - p["qz"]))
    check("every transform equals its pose row (1e-9)", worst < 1e-9, worst)
    check("transforms go from the site frame", all(m.parent_frame_id == "site" for _, _, m in tf))

    frames = cloud_frames(args.root, args.site)
    cloud_msgs = [(lt, t[len("/site/cloud/"):], m) for t in clouds for lt, _, m in messages[t]]
    check("one cloud per archived frame", len(cloud_msgs) == len(frames) > 0,
          f"{len(cloud_msgs)} vs {len(frames)}")
    worst, count_ok, intensity_ok = 0.0, True, True
    for lt, source, m in cloud_msgs:
        want = frames.get((lt, source), np.zeros((0, 4), dtype=np.float32))
        offsets = [next(f.offset for f in m.fields if f.name == a) for a in ("x", "y", "z", "intensity")]
        n = len(m.data) // m.point_stride
        count_ok &= n == len(want) and m.frame_id == "site"
        packed = np.frombuffer(m.data, dtype="<f4").reshape(n, m.point_stride // 4)
        got = packed[:, [o // 4 for o in offsets]]
        if got.shape != want.shape:
            worst = math.inf
            continue
        got, want = got[np.lexsort(got[:, :3].T[::-1])], want[np.lexsort(want[:, :3].T[::-1])]
        worst = max(worst, float(np.abs(got[:, :3] - want[:, :3]).max(initial=0.0)))
        same_nan = np.array_equal(np.isnan(got[:, 3]), np.isnan(want[:, 3]))
        intensity_ok &= same_nan and np.array_equal(got[:, 3][~np.isnan(got[:, 3])], want[:, 3][~np.isnan(want[:, 3])])
    check("each cloud has its frame's points, in the site frame", count_ok)
    check("cloud points equal the archive's (float32)", worst == 0.0, worst)
    check("intensities equal the archive's, NaN where it has none", intensity_ok)

    cells = defaultdict(list)
    for c in table(args.root, "surface_cells", args.site):
        if c["z_m"] is not None and math.isfinite(c["z_m"]):
            cells[c["time"]].append(c)
    grids = messages["/site/surface"]
    check("one grid per surface snapshot", len(grids) == len(cells) > 0, f"{len(grids)} vs {len(cells)}")
    worst, placed = 0.0, True
    for lt, _, g in grids:
        snapshot = cells.get(lt, [])
        ox, oy = g.pose.position.x, g.pose.position.y
        sx, sy = g.cell_size.x, g.cell_size.y
        rows = len(g.data) // g.row_stride
        z_grid = np.frombuffer(g.data, dtype="<f4").reshape(rows, g.row_stride // 4)
        finite = int(np.isfinite(z_grid[:, : g.column_count]).sum())
        for c in snapshot:
            col = math.floor((c["x_m"] - ox) / sx)
            row = math.floor((c["y_m"] - oy) / sy)
            if not (0 <= col < g.column_count and 0 <= row < rows):
                placed = False
                continue
            z = struct.unpack_from("<f", g.data, row * g.row_stride + col * g.cell_stride)[0]
            worst = max(worst, abs(z - c["z_m"]))
        placed &= finite == len(snapshot)
    check("every snapshot cell is in its grid cell, and only those", placed)
    check("grid elevations equal the cells' heights (float32, 1e-4 m)", worst < 1e-4, worst)
    finish()


if __name__ == "__main__":
    main()
