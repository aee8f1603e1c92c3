"""Checks the installed `sitetwin_client` Python package (python/, PyO3) against ground truth, offline.

Usage: check_package.py

- The codecs: the real Livox frame of tests/data/real (115 385 points, x y z intensity) and a synthetic
  ring scan, encoded by the package with each codec and decoded again: every coordinate within half the
  resolution (plus float32 rounding), intensity within half of one of 256 levels over the frame's range,
  the point order kept.
- The pose: a frame's site_from_sensor comes back within 1e-9, and xyz_site() equals numpy's R p + t.
- Bad input: truncations and byte flips of a valid frame, non-frames, a non-rigid pose, wrong shapes all
  raise DecodeError / ValueError (a Rust panic would surface as pyo3's PanicException, a BaseException,
  and fail the check).
- message(): a GradingSample written by Google's protobuf runtime (classes generated from proto/ by
  grpcio-tools) reads back field for field.
- keys and the region-query payload: as proto/README.md documents them.
Prints 'N passed, N failed' and exits non-zero on any failure.
"""
import random
import struct
import sys
import tempfile
from pathlib import Path

import numpy as np

from checks import check, finish

try:
    import sitetwin_client as st
except ImportError as e:
    sys.exit(f"error: {e}: build and install python/ (scripts/test does: maturin build, pip install)")

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "python"))
import subscribe  # noqa: E402  (its protoc bindings loader)


def read_pcd(path):
    """x y z intensity of a binary PCD with four float32 fields (the vendored Livox frame)."""
    raw = path.read_bytes()
    head_end = raw.index(b"DATA binary\n") + len(b"DATA binary\n")
    header = raw[:head_end].decode()
    if "FIELDS x y z intensity" not in header or "TYPE F F F F" not in header:
        raise SystemExit(f"error: {path} is not the x y z intensity float32 PCD this check reads")
    n = int(next(l for l in header.splitlines() if l.startswith("POINTS")).split()[1])
    a = np.frombuffer(raw, "<f4", count=n * 4, offset=head_end).reshape(n, 4)
    return a[np.isfinite(a).all(axis=1)]


def ring_scan(seed=3):
    """A synthetic spinning-LiDAR frame: 16 rings over 360° at 0.2°, ranges 2-80 m, odd intensities."""
    rng = np.random.default_rng(seed)
    az = np.deg2rad(np.arange(0, 360, 0.2))
    el = np.deg2rad(np.linspace(-15, 15, 16))
    a, e = np.meshgrid(az, el)
    r = rng.uniform(2, 80, a.shape)
    xyz = np.stack([r * np.cos(e) * np.cos(a), r * np.cos(e) * np.sin(a), r * np.sin(e)], axis=-1)
    return xyz.reshape(-1, 3).astype(np.float32), rng.uniform(0, 4000, a.size).astype(np.float32)


def round_trip(name, xyz, intensity, codec, resolution_m):
    data = st.encode_cloud_frame("demo", "mast1", 7, 1_767_225_600_000_000_001, xyz, intensity,
                                       resolution_m=resolution_m, codec=codec)
    f = st.decode_cloud_frame(data)
    check(f"{name} {codec}: header", (f.site, f.source, f.seq, f.stamp_ns, f.codec, len(f))
          == ("demo", "mast1", 7, 1_767_225_600_000_000_001, codec, len(xyz)),
          f"{f!r} codec {f.codec}")
    err = np.abs(f.xyz.astype(np.float64) - xyz.astype(np.float64)).max()
    bound = resolution_m / 2 + np.abs(xyz).max() * 2.0 ** -23
    check(f"{name} {codec}: xyz within resolution/2 in point order", f.xyz.shape == xyz.shape and err <= bound,
          f"max error {err:.6f} m, bound {bound:.6f} m")
    lo, hi = float(intensity.min()), float(intensity.max())
    ierr = np.abs(f.intensity - intensity).max()
    ibound = (hi - lo) / 255 / 2 * 1.0001 + 1e-3
    check(f"{name} {codec}: intensity within half a level", ierr <= ibound, f"max error {ierr:.3f}, bound {ibound:.3f}")
    return data, len(data)


def main():
    livox = read_pcd(ROOT / "tests" / "data" / "real" / "livox_frame.pcd")
    ring_xyz, ring_i = ring_scan()
    for codec in ("QUANT_PREDICT_HUFFMAN", "QUANT_DELTA_ZSTD"):
        _, n = round_trip("livox frame", livox[:, :3].copy(), livox[:, 3].copy(), codec, 0.01)
        print(f"  livox frame, {codec}: {len(livox)} points in {n} bytes ({n / len(livox):.2f} B/point)")
        valid, _ = round_trip("ring scan", ring_xyz, ring_i, codec, 0.005)

    # The pose and the site frame.
    angle = 0.7
    pose = np.eye(4)
    pose[:3, :3] = [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    pose[:3, 3] = [512.25, -33.5, 4.125]
    data = st.encode_cloud_frame("demo", "mast1", 1, 5, ring_xyz, None, site_from_sensor=pose)
    f = st.decode_cloud_frame(data)
    check("site_from_sensor round trip", np.abs(f.site_from_sensor - pose).max() < 1e-9, f"{f.site_from_sensor}")
    check("no intensity when none is given", f.intensity is None)
    want = f.xyz.astype(np.float64) @ pose[:3, :3].T + pose[:3, 3]
    check("xyz_site is R p + t", np.abs(f.xyz_site() - want).max() < 1e-9)
    bare = st.decode_cloud_frame(st.encode_cloud_frame("demo", "m", 1, 5, ring_xyz[:10]))
    try:
        bare.xyz_site()
        check("xyz_site without a pose raises", False)
    except ValueError as e:
        check("xyz_site without a pose raises", "site_from_sensor" in str(e), str(e))

    # Invalid points travel as invalid points (the codec keeps point order): NaN, never a number.
    odd = np.array([[1, 2, 3], [np.nan, 1, 1], [np.inf, 0, 0]], np.float32)
    back = st.decode_cloud_frame(st.encode_cloud_frame("demo", "m", 1, 5, odd)).xyz
    check("NaN and Inf points come back as NaN points", np.isnan(back[1:]).all() and (back[0] == odd[0]).all(),
          f"{back}")

    # Bad input: every failure is a DecodeError (ValueError), never a crash.
    rng = random.Random(11)
    raised = decoded = 0
    cases = [valid[:n] for n in range(0, len(valid), max(1, len(valid) // 400))]
    for _ in range(1500):
        b = bytearray(valid)
        for _ in range(rng.randint(1, 8)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        cases.append(bytes(b))
    cases += [b"", b"\xff" * 64, struct.pack("<Q", 2 ** 63) * 9]
    for c in cases:
        try:
            st.decode_cloud_frame(c)
            decoded += 1
        except st.DecodeError:
            raised += 1
    check("damaged frames raise DecodeError or decode", raised + decoded == len(cases) and raised > len(cases) // 2,
          f"{raised} raised, {decoded} decoded of {len(cases)}")
    for what, call in [
        ("a map tile from cloud bytes", lambda: st.decode_map_tile(valid)),
        ("a query reply from garbage", lambda: st.decode_map_query_reply(b"\x0a\xff\xff\xff")),
        ("a replica given garbage", lambda: st.MapReplica().apply(b"\x08\x02\x12")),
    ]:
        try:
            call()
            check(f"{what} raises", False)
        except st.DecodeError as e:
            check(f"{what} raises", True, str(e))
    skew = pose.copy()
    skew[0, 1] += 0.01
    for what, call in [
        ("a non-rigid pose", lambda: st.encode_cloud_frame("d", "m", 1, 1, ring_xyz, site_from_sensor=skew)),
        ("xyz of 2 columns", lambda: st.encode_cloud_frame("d", "m", 1, 1, ring_xyz[:, :2].copy())),
        ("too few intensities", lambda: st.encode_cloud_frame("d", "m", 1, 1, ring_xyz, ring_i[:5].copy())),
        ("an unknown codec", lambda: st.encode_cloud_frame("d", "m", 1, 1, ring_xyz, codec="LZ4")),
        ("an unknown map group", lambda: st.key_map_group("demo", "heights")),
        ("a wildcard in a site", lambda: st.key_map_query("de*mo")),
        ("an unknown query layer", lambda: st.encode_map_query(0, 0, 1, 1, layers=["heights"])),
        ("an empty query rectangle", lambda: st.encode_map_query(1, 0, 1, 1)),
    ]:
        try:
            call()
            check(f"{what} raises ValueError", False)
        except ValueError as e:
            check(f"{what} raises ValueError", True, str(e))

    # message(): bytes from Google's protobuf runtime.
    with tempfile.TemporaryDirectory(prefix="sitetwin-pb-") as tmp:
        _, analytics_pb2 = subscribe.load_bindings(tmp)
        m = analytics_pb2.GradingSample(schema_major=1, schema_minor=11, site="demo", design_id="pad1",
                                        machine="ex1", stamp_ns=1_767_225_600_123_456_789, graded_area_m2=12.5,
                                        design_area_m2=40.0, tolerance_m=0.03)
        d = st.message("GradingSample", m.SerializeToString())
        check("message() reads protobuf's bytes", (d["design_id"], d["stamp_ns"], d["graded_area_m2"])
              == ("pad1", "1767225600123456789", 12.5), str(d))

    # Keys and the query payload.
    check("keys", (st.key_edge_clouds("demo"), st.key_map_group("demo", "overview"),
                   st.key_analytics("demo")) == ("sitetwin/v1/demo/edge/*/cloud",
                                                       "sitetwin/v1/demo/hub/map/overview/*",
                                                       "sitetwin/v1/demo/analytics/**"))
    with tempfile.TemporaryDirectory(prefix="sitetwin-pb-") as tmp:
        hub_pb2, _ = subscribe.load_bindings(tmp)
        q = hub_pb2.MapQuery.FromString(st.encode_map_query(-1.5, 2, 30, 40.25, ["height_m", "count"], 0.5))
        check("the query payload", (q.bbox.min_x_m, q.bbox.max_y_m, q.resolution_m, q.schema_major)
              == (-1.5, 40.25, 0.5, 1) and len(q.layers) == 2, str(q))
    finish()


if __name__ == "__main__":
    main()
