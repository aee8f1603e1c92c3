"""Reads a sitetwin archive with DuckDB, Polars and PyArrow, as data scientists will, and checks it.

Usage: check_archive.py <archive-dir> <site> <expected-frames>
Prints 'N passed, N failed' and exits non-zero on any failure.
"""
import sys

import duckdb
import polars as pl
import pyarrow.parquet as pq

from checks import check, finish

root, site, expected_frames = sys.argv[1], sys.argv[2], int(sys.argv[3])
coverage_glob = f"{root}/{site}/map_coverage/*.parquet"
stats_file = f"{root}/{site}/pipeline_stats/latest.parquet"


con = duckdb.connect()
rows = con.execute(
    f"SELECT count(*), min(time), max(time), max(observed_area_m2), bool_and(site = '{site}') "
    f"FROM read_parquet('{coverage_glob}')"
).fetchone()
check("duckdb reads map_coverage", rows[0] > 0, rows)
check("map_coverage is for the site", rows[4], rows)
check("map_coverage covers ground", rows[3] > 1.0, rows)
monotone = con.execute(
    f"SELECT bool_and(c >= p) FROM (SELECT observed_cells c, lag(observed_cells, 1, 0) OVER (ORDER BY time) p "
    f"FROM read_parquet('{coverage_glob}'))"
).fetchone()[0]
check("observed cells never shrink over time", monotone)

edge, hub = con.execute(
    f"SELECT max(frames) FILTER (WHERE service = 'edge'), max(frames) FILTER (WHERE service = 'hub') "
    f"FROM read_parquet('{stats_file}') WHERE source = 'excavator1'"
).fetchone()
check("duckdb reads pipeline_stats", edge is not None and hub is not None, (edge, hub))
check("edge sent every frame", edge == expected_frames, edge)
check("hub fused every frame", hub == edge, (edge, hub))
errors = con.execute(f"SELECT sum(decode_errors) FROM read_parquet('{stats_file}')").fetchone()[0]
check("no decode errors", errors == 0, errors)

df = pl.read_parquet(coverage_glob)
check("polars reads map_coverage", df.height == rows[0], df.height)
check("time is a UTC timestamp", str(df.schema["time"]).startswith("Datetime") and "UTC" in str(df.schema["time"]), df.schema["time"])
table = pq.read_table(stats_file)
expected_columns = {
    "time", "site", "service", "instance", "state", "stage", "source", "frames", "points", "bytes",
    "decode_errors", "gaps", "last_seq", "latency_p50_ms", "latency_p95_ms", "latency_max_ms",
}
check("pyarrow sees the documented pipeline_stats columns", set(table.column_names) == expected_columns, table.column_names)

finish()
