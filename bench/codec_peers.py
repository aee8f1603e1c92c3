#!/usr/bin/env python3
"""Codec peer comparison on one frame: sitetwin's codecs, Draco (DracoPy) and LAZ (laspy + lazrs).

Run through `bench/codec_peers.sh`, which makes the venv and pins everything to one core. Prints one table:
codec, resolution, bytes/point, max XYZ error, encode and decode M pts/s (medians of `--repeat` runs).

Cloudini itself is C++ and not on PyPI; its algorithm (quantise, previous-point delta, zigzag varints, zstd)
is sitetwin's `quant_delta_zstd`, which stands in for it here.
"""

import argparse
import io
import json
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np


def read_pcd_xyzi(path):
    """Binary PCD with float32 x y z intensity (the layout of tests/data/real/livox_frame.pcd)."""
    raw = open(path, "rb").read()
    marker = b"DATA binary\n"
    start = raw.index(marker) + len(marker)
    header = raw[:start].decode("ascii").splitlines()
    fields = next(l.split()[1:] for l in header if l.startswith("FIELDS"))
    points = int(next(l.split()[1] for l in header if l.startswith("POINTS")))
    if fields != ["x", "y", "z", "intensity"]:
        sys.exit(f"{path}: expected fields x y z intensity, got {fields}")
    data = np.frombuffer(raw[start : start + 16 * points], dtype="<f4").reshape(points, 4)
    return data[:, :3].astype(np.float32), data[:, 3].astype(np.float32)


def timed(fn, repeat):
    """Median seconds of `repeat` calls and the last result."""
    times, result = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), result


def intensity_levels(intensity):
    """8-bit levels over the frame's range, as the sitetwin codecs quantise intensity."""
    lo, hi = float(intensity.min()), float(intensity.max())
    step = (hi - lo) / 255.0 or 1.0
    return np.clip(np.round((intensity - lo) / step), 0, 255).astype(np.uint8)


def max_error(xyz, decoded_xyz):
    return float(np.abs(xyz.astype(np.float64) - decoded_xyz.astype(np.float64)).max())


def sitetwin_rows(args):
    rows = []
    for codec in ["quant_predict_huffman", "quant_delta_zstd"]:
        for bits in [0, 8]:
            cmd = [args.sitetwin, "bench", "codec", "--input", args.input, "--codec", codec.replace("_", "-"),
                   "--resolution-m", "0.01", "--intensity-bits", str(bits), "--repeat", str(args.repeat), "--json"]
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1]
            r = json.loads(out)
            name = codec + (" (Cloudini algorithm)" if codec == "quant_delta_zstd" else "")
            rows.append((name, "xyz+i8" if bits else "xyz", "1 cm", r["bytes_per_point"], r["max_error_m"],
                         r["encode_mpts_s"], r["decode_mpts_s"]))
    return rows


def draco_rows(xyz, intensity, repeat):
    import DracoPy

    n = len(xyz)
    rows = []
    extent = float((xyz.max(0) - xyz.min(0)).max())
    for with_intensity in [False, True]:
        extra = {"generic_attributes": {"intensity": intensity_levels(intensity).reshape(-1, 1)}} if with_intensity else {}
        encode = lambda: DracoPy.encode(xyz, quantization_bits=14, compression_level=7, **extra)
        enc_s, blob = timed(encode, repeat)
        dec_s, mesh = timed(lambda: DracoPy.decode(blob), repeat)
        decoded = np.asarray(mesh.points, dtype=np.float32)
        # Draco's kd-tree reorders points: the error is to the nearest original, checked on the sorted sets.
        err = max_error(np.sort(xyz, axis=0), np.sort(decoded, axis=0))
        rows.append(("draco kd-tree cl7 (reorders)", "xyz+i8" if with_intensity else "xyz",
                     f"14 bit ({extent / 2**14 * 1000:.1f} mm)", len(blob) / n, err, n / enc_s / 1e6,
                     n / dec_s / 1e6))
    return rows


def laz_rows(xyz, intensity, repeat):
    import laspy

    n = len(xyz)
    header = laspy.LasHeader(point_format=0, version="1.2")
    header.scales = np.array([0.01, 0.01, 0.01])
    header.offsets = np.floor(xyz.min(0))
    levels = intensity_levels(intensity).astype(np.uint16)

    def encode():
        las = laspy.LasData(header)
        las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
        las.intensity = levels
        buf = io.BytesIO()
        las.write(buf, do_compress=True, laz_backend=laspy.LazBackend.Lazrs)
        return buf.getvalue()

    enc_s, blob = timed(encode, repeat)
    dec_s, las = timed(lambda: laspy.read(io.BytesIO(blob), laz_backend=laspy.LazBackend.Lazrs), repeat)
    decoded = np.stack([las.x, las.y, las.z], axis=1)
    return [("laz (laspy+lazrs, single thread)", "xyz+i8", "1 cm", len(blob) / n, max_error(xyz, decoded),
             n / enc_s / 1e6, n / dec_s / 1e6)]


REPO = pathlib.Path(__file__).resolve().parent.parent
# The real Livox frame, relative to the repository root (provenance and licence in tests/data/real/README.md).
FRAME = "tests/data/real/livox_frame.pcd"


def default_frame():
    """`tests/data/real/livox_frame.pcd` of this repository: relative when run from the repository root (as
    codec_peers.sh does), resolved from the script's location otherwise."""
    if pathlib.Path(FRAME).exists():
        return FRAME
    path = REPO / FRAME
    if not path.exists():
        raise SystemExit(f"real test file {path} is missing: it ships in tests/data/real (see its README)")
    return str(path)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--input", help="PCD file (default: tests/data/real/livox_frame.pcd)")
    parser.add_argument("--sitetwin", default="target/release/sitetwin")
    parser.add_argument("--repeat", type=int, default=21)
    args = parser.parse_args()
    if args.input is None:
        args.input = default_frame()

    xyz, intensity = read_pcd_xyzi(args.input)
    rows = sitetwin_rows(args) + draco_rows(xyz, intensity, args.repeat) + laz_rows(xyz, intensity, args.repeat)
    print(f"frame: {args.input}, {len(xyz)} points; medians of {args.repeat} runs on one core")
    print("| codec | fields | resolution | bytes/point | max XYZ error m | encode M pts/s | decode M pts/s |")
    print("|---|---|---|---:|---:|---:|---:|")
    for name, fields, res, bpp, err, enc, dec in rows:
        print(f"| {name} | {fields} | {res} | {bpp:.3f} | {err:.4f} | {enc:.1f} | {dec:.1f} |")


if __name__ == "__main__":
    main()
