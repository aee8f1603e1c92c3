"""Reference grid coordinates from PROJ (through pyproj), for sitetwin's own projection (core::crs, proj4rs).

Usage: crs_reference.py EPSG LAT,LON [LAT,LON ...]

Prints one JSON object: {"epsg": N, "proj": PROJ's version, "points": [[lat, lon, easting, northing], ...]},
each point WGS 84 (EPSG:4326) to the grid with always_xy axis order (easting, northing).
"""
import json
import sys

try:
    import pyproj
except ImportError as e:
    sys.exit(f"error: {e}; install the test venv's packages: pip install -r tests/python/requirements.txt")

epsg = int(sys.argv[1])
to_grid = pyproj.Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
points = []
for arg in sys.argv[2:]:
    lat, lon = (float(v) for v in arg.split(","))
    e, n = to_grid.transform(lon, lat)
    points.append([lat, lon, e, n])
print(json.dumps({"epsg": epsg, "proj": pyproj.proj_version_str, "points": points}))
