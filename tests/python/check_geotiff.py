"""Reads a GeoTIFF written by `sitetwin export surface --format geotiff` with rasterio (GDAL), as GIS users
will, and checks it against the surface_cells rows it came from (read with pyarrow).

Usage: check_geotiff.py <file.tif> <archive-dir> <site> [--time-ns T] [--epsg N --origin E,N,H]

The snapshot is the newest at or before T (default: the newest). Checks: one Float32 band, NaN nodata,
PixelIsArea, a local CRS in metres (with --epsg: that EPSG CRS, the raster shifted by the site origin E, N
and heights by H), a north-up transform whose pixel centres are the cell centres (x_m, y_m), every cell's
pixel holding float32(z_m) exactly, and NaN everywhere else.
Prints 'N passed, N failed' and exits non-zero on any failure.
"""
import argparse

import numpy as np
import pyarrow.compute as pc
import pyarrow.dataset as ds
import rasterio

from checks import check, finish

ap = argparse.ArgumentParser()
ap.add_argument("tif")
ap.add_argument("root")
ap.add_argument("site")
ap.add_argument("--time-ns", type=int)
ap.add_argument("--epsg", type=int, help="the site's [site_crs] epsg")
ap.add_argument("--origin", default="0,0,0", help="origin_easting_m,origin_northing_m,origin_height_m")
args = ap.parse_args()
e0, n0, h0 = (float(v) for v in args.origin.split(","))

cells = ds.dataset(f"{args.root}/surface_cells", format="parquet", partitioning="hive")
table = cells.to_table(filter=pc.field("site") == args.site)
times = table.column("time").cast("int64").to_numpy()
eligible = times if args.time_ns is None else times[times <= args.time_ns]
check("the archive has a snapshot to compare with", eligible.size > 0, args.time_ns)
if eligible.size == 0:
    finish()
snapshot = eligible.max()
rows = table.filter(pc.equal(table.column("time").cast("int64"), snapshot))
x = rows.column("x_m").to_numpy() + e0  # the raster's coordinates: the grid's, with --origin
y = rows.column("y_m").to_numpy() + n0
z = rows.column("z_m").to_numpy() + h0

with rasterio.open(args.tif) as src:
    check("one band", src.count == 1, src.count)
    check("Float32", src.dtypes[0] == "float32", src.dtypes)
    check("nodata is NaN", src.nodata is not None and np.isnan(src.nodata), src.nodata)
    check("PixelIsArea", src.tags().get("AREA_OR_POINT") == "Area", src.tags())
    crs = src.crs
    check("a CRS is set", crs is not None, crs)
    wkt = crs.to_wkt() if crs is not None else ""
    if args.epsg is None:
        check("the CRS is local, in metres", "LOCAL_CS" in wkt and 'UNIT["metre",1' in wkt, wkt)
    else:
        check(f"the CRS is EPSG:{args.epsg}", crs is not None and crs.to_epsg() == args.epsg, wkt[:120])
    t = src.transform
    res = t.a
    check("north up, square pixels", t.b == 0 and t.d == 0 and t.e == -res and res > 0, t)
    band = src.read(1)
    width, height = src.width, src.height

# The raster just covers the cells: west/north edges half a cell beyond the outermost centres.
check("west edge", abs(t.c - (x.min() - res / 2)) < 1e-6, (t.c, x.min(), res))
check("north edge", abs(t.f - (y.max() + res / 2)) < 1e-6, (t.f, y.max(), res))
check("width", width == round((x.max() - x.min()) / res) + 1, (width, x.min(), x.max()))
check("height", height == round((y.max() - y.min()) / res) + 1, (height, y.min(), y.max()))

# Each cell centre lands on a pixel centre, and that pixel holds the cell's height.
inv = ~t
col_f, row_f = inv * (x, y)
col, row = np.floor(col_f).astype(int), np.floor(row_f).astype(int)
cx, cy = t * (col + 0.5, row + 0.5)
err = max(np.abs(cx - x).max(), np.abs(cy - y).max())
check(f"cell centres are pixel centres ({len(x)} cells, max {err:.1e} m)", err < 1e-6, err)
inside = (col >= 0) & (col < width) & (row >= 0) & (row < height)
check("every cell is inside the raster", inside.all(), int((~inside).sum()))
values = band[row[inside], col[inside]]
same = values == z[inside].astype(np.float32)
check("every cell's pixel holds float32(z_m)", same.all(), int((~same).sum()))
for k in [0, len(x) // 2, len(x) - 1]:
    check(f"pixel ({row[k]}, {col[k]}) = {z[k]:.6f} m", band[row[k], col[k]] == np.float32(z[k]))
observed = np.zeros(band.shape, bool)
observed[row[inside], col[inside]] = True
check("every other pixel is nodata", np.isnan(band[~observed]).all(), int((~np.isnan(band[~observed])).sum()))
check("no cell maps to another's pixel", observed.sum() == len(x), (observed.sum(), len(x)))
finish()
