"""The vessel-volume estimator on the third-party loading bag's geometry, with the true truck pose.

    python bench/loading_ideal.py [--fuse upper|median] [--edges keep|drop] [--radius N] [--unslumped]

Re-casts the final scans of each truck of tests/python/write_loading_bag.py (three masts, its own ray
caster and noise), bins them as sitetwin's analytics does (10 cm cells, points within 5 cm of the walls
left out, points more than 0.3 m above their cell's lowest left out, each cell's mean), takes each mast's
median over its scans, fuses the masts per cell, and fills the cells no mast saw with planes over the
nearest `radius` rings (`core::loading::height_grid::pad_by_planes`). No pose error, no tare, no pass
detection: what is left is the estimator's own error, split into the observed and the hidden cells.
`--unslumped` sums the bumps without the slump to the angle of repose (the writer before 2026-12-21).
"""

import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "python"))
import write_loading_bag as W  # noqa: E402
from rotations import rot_z  # noqa: E402

CELL_M, MARGIN_M, ABOVE_LOWEST_M = 0.1, 0.05, 0.3
L, WD = W.INNER[1] - W.INNER[0], W.INNER[3] - W.INNER[2]
NX, NY = math.ceil(L / CELL_M - 1e-9), math.ceil(WD / CELL_M - 1e-9)


def unslumped_fill(truck, t_s, x, y):
    h = np.zeros(np.broadcast(x, y).shape)
    for (tp, cx, cy, v, r) in truck[6]:
        if tp <= t_s:
            h = h + W.bump(x, y, cx, cy, v, r)
    inside = (x >= W.INNER[0]) & (x <= W.INNER[1]) & (y >= W.INNER[2]) & (y <= W.INNER[3])
    return np.where(inside, np.minimum(h, W.MAX_FILL_M), 0.0)


def scan_means(truck, t_lo, t_hi, rng):
    """Per mast, each scan's cell means (vessel frame, heights above the floor)."""
    xy, yaw = W.parked_pose(truck)
    r_truck = rot_z(yaw)
    out = {}
    for k in range(int(W.DURATION_S * W.SCAN_HZ)):
        for j, m in enumerate(W.MASTS):
            t = k / W.SCAN_HZ + j / (len(W.MASTS) * W.SCAN_HZ)
            if not t_lo <= t <= t_hi:
                continue
            xyz, _ = W.scan(rng, m, t)
            r_base, t_base, r_lidar = W.mast_pose(m)
            p = xyz.astype(np.float64) @ (r_base @ r_lidar).T + t_base + r_base @ W.LIDAR_IN_MAST
            q = (p - np.array([xy[0], xy[1], 0.0])) @ r_truck - np.array([W.INNER[0], W.INNER[2], W.FLOOR_Z])
            ok = ((q[:, 0] > MARGIN_M) & (q[:, 0] < L - MARGIN_M) & (q[:, 1] > MARGIN_M)
                  & (q[:, 1] < WD - MARGIN_M) & (q[:, 2] > -0.12) & (q[:, 2] < W.RIM_Z - W.FLOOR_Z + 1.2))
            q = q[ok]
            cell = (q[:, 1] / CELL_M).astype(int) * NX + (q[:, 0] / CELL_M).astype(int)
            lowest = np.full(NX * NY, np.inf)
            np.minimum.at(lowest, cell, q[:, 2])
            g = q[:, 2] <= lowest[cell] + ABOVE_LOWEST_M
            s, n = np.zeros(NX * NY), np.zeros(NX * NY)
            np.add.at(s, cell[g], q[g, 2])
            np.add.at(n, cell[g], 1)
            out.setdefault(m[0], []).append(np.where(n > 0, s / np.maximum(n, 1), np.nan))
    return out


def without_view_edges(v):
    seen = ~np.isnan(v).reshape(NY, NX)
    edge = np.zeros_like(seen)
    edge[1:, :] |= ~seen[:-1, :]
    edge[:-1, :] |= ~seen[1:, :]
    edge[:, 1:] |= ~seen[:, :-1]
    edge[:, :-1] |= ~seen[:, 1:]
    return np.where((seen & edge).ravel(), np.nan, v)


def pad_by_planes(h, radius):
    out = h.copy()
    for i in np.nonzero(np.isnan(h))[0]:
        ix, iy = i % NX, i // NX
        for r in range(radius, max(NX, NY) + 1):
            ys, xs = np.mgrid[max(0, iy - r):min(NY, iy + r + 1), max(0, ix - r):min(NX, ix + r + 1)]
            z = h[ys * NX + xs]
            ok = ~np.isnan(z)
            if ok.sum() < 6:
                continue
            a = np.stack([np.ones(ok.sum()), xs[ok] - ix, ys[ok] - iy], 1)
            m = a.T @ a
            if np.linalg.det(m) < 0.5:
                continue
            out[i] = np.clip(np.linalg.solve(m, a.T @ z[ok])[0], min(z[ok].min(), 0.0), z[ok].max())
            break
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fuse", choices=["upper", "median"], default="median")
    ap.add_argument("--edges", choices=["keep", "drop"], default="drop")
    ap.add_argument("--radius", type=int, default=2)
    ap.add_argument("--unslumped", action="store_true")
    a = ap.parse_args()
    if a.unslumped:
        W.fill = unslumped_fill
    rng = np.random.default_rng(7)
    print("truck   truth_m3  estimate  error_%  observed  observed_err_m3  hidden_true_m3  hidden_est_m3")
    for truck in W.TRUCKS:
        last, leave = truck[6][-1][0], truck[5]
        scans = scan_means(truck, last + 2, min(last + 14, leave - 1), rng)  # the full truck standing
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cells a mast never saw: NaN
            per_mast = {k: np.nanmedian(np.stack(v), axis=0) for k, v in scans.items()}
        if a.edges == "drop":
            per_mast = {k: without_view_edges(v) for k, v in per_mast.items()}
        stack = np.sort(np.stack(list(per_mast.values())), axis=0)  # NaN sorts last
        n = (~np.isnan(stack)).sum(axis=0)
        fused = np.full(NX * NY, np.nan)
        for i in np.nonzero(n)[0]:
            v = stack[: n[i], i]
            fused[i] = v[len(v) // 2] if a.fuse == "upper" else np.median(v)
        area, true_h = np.zeros(NX * NY), np.zeros(NX * NY)
        for i in range(NX * NY):
            x0, y0 = (i % NX) * CELL_M, (i // NX) * CELL_M
            x1, y1 = min(x0 + CELL_M, L), min(y0 + CELL_M, WD)
            gx, gy = np.meshgrid(np.arange(x0 + .005, x1, .01) + W.INNER[0], np.arange(y0 + .005, y1, .01) + W.INNER[2])
            true_h[i], area[i] = W.fill(truck, last + 1, gx, gy).mean(), (x1 - x0) * (y1 - y0)
        seen = ~np.isnan(fused)
        padded = pad_by_planes(fused, a.radius)
        truth, est = float((true_h * area).sum()), float(np.nansum(padded * area))
        print(f"{truck[0]:7s} {truth:8.3f} {est:9.3f} {100 * (est / truth - 1):+8.2f} {area[seen].sum() / area.sum():9.3f}"
              f" {float(((fused - true_h) * area)[seen].sum()):+16.4f} {float((true_h * area)[~seen].sum()):15.3f}"
              f" {float(np.nansum((padded * area)[~seen])):14.3f}")


if __name__ == "__main__":
    main()
