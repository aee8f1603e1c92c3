"""Fine registration on the small_gicp pair: sitetwin's GICP and point-to-plane ICP vs small_gicp's GICP
and Open3D's point-to-plane ICP, one thread, same voxel size, medians of N runs, one table.

Timed for every method: from points in memory to the transform (voxel downsampling, k-d trees,
normals/covariances, registration); file reading is not timed. Run through align_peers.sh.
"""

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
import open3d as o3d  # noqa: E402
import small_gicp  # noqa: E402

# The real files, relative to the repository root (provenance and licences in tests/data/real/README.md).
DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "real"


def data_dir() -> Path:
    for name in ("small_gicp_source.ply", "small_gicp_target.ply", "small_gicp_T_target_source.txt"):
        if not (DATA / name).exists():
            raise SystemExit(f"real test file {DATA / name} is missing: it ships in tests/data/real (see its README)")
    return DATA


def load_ply(path: Path) -> np.ndarray:
    """xyz of a binary little-endian PLY of float properties, as float64."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode()
    count = int(next(l for l in header.splitlines() if l.startswith("element vertex")).split()[-1])
    props = [l for l in header.splitlines() if l.startswith("property")]
    assert all(p.split()[1] == "float" for p in props), props
    a = np.frombuffer(data[end : end + 4 * count * len(props)], dtype="<f4").reshape(count, len(props))
    return np.ascontiguousarray(a[:, :3], dtype=np.float64)


def difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Rotation (deg) and translation (mm) of a⁻¹ b."""
    d = np.linalg.inv(a) @ b
    cos = np.clip((np.trace(d[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.degrees(np.arccos(cos))), float(np.linalg.norm(d[:3, 3]) * 1e3)


def timed(fn, repeat: int):
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times)), result


def run_small_gicp(source, target, voxel_m, repeat):
    ms, r = timed(
        lambda: small_gicp.align(target, source, registration_type="GICP", downsampling_resolution=voxel_m,
                                 max_correspondence_distance=1.0, num_threads=1),
        repeat,
    )
    return ms, np.asarray(r.T_target_source), r.iterations, r.converged


def run_open3d(source, target, voxel_m, repeat):
    def once():
        s = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source)).voxel_down_sample(voxel_m)
        t = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target)).voxel_down_sample(voxel_m)
        t.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(20))
        return o3d.pipelines.registration.registration_icp(
            s, t, 1.0, np.eye(4), o3d.pipelines.registration.TransformationEstimationPointToPlane(),
            o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=30))

    ms, r = timed(once, repeat)
    return ms, np.asarray(r.transformation), None, None


def run_sitetwin(binary, method, src_path, tgt_path, voxel_m, repeat):
    out = subprocess.run(
        [binary, "align", str(src_path), str(tgt_path), "--method", method, "--voxel-m", str(voxel_m),
         "--threads", "1", "--repeat", str(repeat), "--json"],
        check=True, capture_output=True, text=True)
    v = json.loads(out.stdout.strip().splitlines()[-1])
    return v["time_ms"], np.array(v["target_from_source"]).reshape(4, 4), v["iterations"], v["converged"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sitetwin", required=True)
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--voxel-m", type=float, default=0.25)
    args = ap.parse_args()
    d = data_dir()
    src_path, tgt_path = d / "small_gicp_source.ply", d / "small_gicp_target.ply"
    source, target = load_ply(src_path), load_ply(tgt_path)
    truth = np.loadtxt(d / "small_gicp_T_target_source.txt")
    rows = [
        ("sitetwin gicp", run_sitetwin(args.sitetwin, "gicp", src_path, tgt_path, args.voxel_m, args.repeat)),
        ("sitetwin icp (point-to-plane)", run_sitetwin(args.sitetwin, "icp", src_path, tgt_path, args.voxel_m, args.repeat)),
        (f"small_gicp {small_gicp.__version__ if hasattr(small_gicp, '__version__') else ''} GICP".replace("  ", " "),
         run_small_gicp(source, target, args.voxel_m, args.repeat)),
        (f"open3d {o3d.__version__} point-to-plane", run_open3d(source, target, args.voxel_m, args.repeat)),
    ]
    reference = rows[2][1][1]
    print(f"small_gicp pair ({len(source)} / {len(target)} points), voxel {args.voxel_m} m, 1 thread, "
          f"median of {args.repeat} runs")
    print(f"{'method':<34} {'time ms':>8} {'vs small_gicp °':>16} {'mm':>7} {'vs truth file °':>16} {'mm':>7}  iterations")
    for name, (ms, T, iterations, converged) in rows:
        rs, ts = difference(reference, T)
        rg, tg = difference(truth, T)
        it = "" if iterations is None else f"{iterations}{'' if converged else ' (not converged)'}"
        print(f"{name:<34} {ms:>8.1f} {rs:>16.4f} {ts:>7.2f} {rg:>16.3f} {tg:>7.1f}  {it}")


if __name__ == "__main__":
    main()
