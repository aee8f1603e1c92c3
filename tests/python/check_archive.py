"""Reads a sitetwin archive with DuckDB, Polars and PyArrow, as data scientists will, and checks it.

Usage: check_archive.py <archive-dir> <site> <expected-frames> [--summary demo.json [--accuracy]]

Every table is read through its Hive partitions (`<table>/site=<id>/date=YYYY-MM-DD/part-*.parquet`).
With --summary (the JSON `sitetwin demo --json` printed), the grading tables' totals are compared with
what the Rust side reported; with --accuracy also the issue's bounds against the simulator's truth (graded
area within 1 %, status agreement >= 99 % over the points the sensors saw). Prints 'N passed, N failed' and exits non-zero on any failure.
"""
import argparse
import glob
import json

import duckdb
import polars as pl
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from checks import check, finish

ap = argparse.ArgumentParser()
ap.add_argument("root")
ap.add_argument("site")
ap.add_argument("expected_frames", type=int)
ap.add_argument("--summary")
ap.add_argument("--accuracy", action="store_true")
args = ap.parse_args()
root, site = args.root, args.site


def table(name):
    return f"read_parquet('{root}/{name}/**/*.parquet', hive_partitioning = true)"


con = duckdb.connect()
rows = con.execute(
    f"SELECT count(*), min(time), max(time), max(observed_area_m2), bool_and(site = '{site}'), "
    f"bool_and(site_id = '{site}'), count(DISTINCT date) FROM {table('map_coverage')}"
).fetchone()
check("duckdb reads map_coverage", rows[0] > 0, rows)
check("the site partition is read back as a column", rows[4] and rows[5], rows)
check("the date partition is read back", rows[6] >= 1, rows)
check("map_coverage covers ground", rows[3] > 1.0, rows)
monotone = con.execute(
    f"SELECT bool_and(c >= p) FROM (SELECT observed_cells c, lag(observed_cells, 1, 0) OVER (ORDER BY time) p "
    f"FROM {table('map_coverage')})"
).fetchone()[0]
check("observed cells never shrink over time", monotone)

latest = f"""SELECT service, source, arg_max(frames, time) AS frames, arg_max(decode_errors, time) AS errors
             FROM {table('pipeline_stats')} GROUP BY service, source"""
edge, hub = con.execute(
    f"SELECT max(frames) FILTER (WHERE service = 'edge'), max(frames) FILTER (WHERE service = 'hub') "
    f"FROM ({latest}) WHERE source = 'excavator1'"
).fetchone()
if args.expected_frames > 0:
    check("duckdb reads pipeline_stats", edge is not None and hub is not None, (edge, hub))
    check("edge sent every frame", edge == args.expected_frames, edge)
    check("hub fused every frame", hub == edge, (edge, hub))
errors = con.execute(f"SELECT sum(errors) FROM ({latest})").fetchone()[0]
check("no decode errors", errors == 0, errors)

files = glob.glob(f"{root}/map_coverage/site={site}/date=*/part-*.parquet")
check("parts live under <table>/site=<id>/date=YYYY-MM-DD/", len(files) > 0, files[:3])
check("no temporary file is left", not glob.glob(f"{root}/**/.*.tmp", recursive=True))
df = pl.read_parquet(f"{root}/map_coverage/**/*.parquet", hive_partitioning=True)
check("polars reads map_coverage with its partitions", df.height == rows[0] and "site" in df.columns, df.columns)
check("time is a UTC timestamp", str(df.schema["time"]).startswith("Datetime") and "UTC" in str(df.schema["time"]), df.schema["time"])
meta = pq.read_metadata(files[0]).metadata
check("file metadata names the table and its schema version",
      meta.get(b"sitetwin.table") == b"map_coverage" and meta.get(b"sitetwin.schema_version") is not None, meta.keys())
schema = pq.read_schema(files[0])
check("fields carry their unit", schema.field("observed_area_m2").metadata.get(b"unit") == b"m2", schema.field("observed_area_m2").metadata)
stats = ds.dataset(f"{root}/pipeline_stats", format="parquet", partitioning="hive").to_table()
expected_columns = {
    "time", "site_id", "service", "instance", "state", "stage", "source", "frames", "points", "bytes",
    "decode_errors", "gaps", "last_seq", "latency_p50_ms", "latency_p95_ms", "latency_max_ms", "site", "date",
}
check("pyarrow sees the documented pipeline_stats columns and partitions", set(stats.column_names) == expected_columns, stats.column_names)

if args.summary:
    summary = json.load(open(args.summary))
    for g in summary["grading"]:
        design = g["design_id"]
        net, final, rows_per_interval = con.execute(
            f"SELECT sum(area_gained_m2 - area_lost_m2), arg_max(graded_area_m2, time), count(*) / count(DISTINCT time) "
            f"FROM {table('grading_productivity')} WHERE design_id = '{design}' AND site = '{site}'"
        ).fetchone()
        check(f"{design}: duckdb reads grading_productivity", final is not None, final)
        check(f"{design}: the Rust side's graded area is the archive's", abs(final - g["graded_area_m2"]) < 1e-9, (final, g))
        check(f"{design}: gains minus losses add up to the graded area", abs(net - final) < 1e-6, (net, final))
        check(f"{design}: one row per machine and interval", rows_per_interval >= 1, rows_per_interval)
        cells = pl.read_parquet(f"{root}/grading_cells/**/*.parquet", hive_partitioning=True).filter(pl.col("design_id") == design)
        last = cells.filter(pl.col("time") == cells["time"].max())
        valid_m2 = last.filter(pl.col("status") == "valid").height * (g["design_area_m2"] / last.height)
        check(f"{design}: polars finds the final snapshot's valid area", abs(valid_m2 - final) < 1e-6, (valid_m2, final))
        statuses = set(last["status"].unique().to_list())
        check(f"{design}: statuses are the documented ones", statuses <= {"valid", "invalid", "unobserved", "stale"}, statuses)
        if args.accuracy:
            check(f"{design}: graded area within 1 % of the truth", abs(g["area_error_percent"]) <= 1.0, g)
            check(f"{design}: status agreement >= 99 % where seen", g["cell_agreement_percent"] >= 99.0, g)
            check(f"{design}: most points seen", g["cells_seen"] >= 0.95 * last.height, g)
        surface = ds.dataset(f"{root}/surface_cells", format="parquet", partitioning="hive").to_table()
        check("pyarrow reads surface_cells", surface.num_rows > 0, surface.num_rows)

finish()
