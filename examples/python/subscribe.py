#!/usr/bin/env python3
"""A live client of a running sitetwin site, built only from the .proto files and eclipse-zenoh.

Usage:
    subscribe.py --connect tcp/127.0.0.1:7447 --site demo --seconds 30 [--summary out.json]
                 [--region minx,miny,maxx,maxy] [--package auto|require|off]

It generates the protobuf classes from proto/proto/sitetwin/v1/*.proto at run time (grpc_tools.protoc, into a
temporary directory), joins the site's Zenoh network as a client, prints one line per analytics sample
(grading, loading, columns), rebuilds the hub's map from `hub/map/surface/<ix>_<iy>` and, at the end,
compares it with a region query of the hub's current map: every cell (`within_5mm`), and the cells the hub
has not fused into since the update held (same `last_update_ns`: `unchanged_within_1mm`, the reconstruction
within the 1 mm quantisation). It also holds the coarse overview (`hub/map/overview/<ix>_<iy>`: 0.5 m cells,
each update the whole tile) and compares it with a region query at the overview's resolution
(`overview_within_5mm`), and counts the analytics keys' JSON mirror (`json/analytics/**`, `json_messages`).

With this repository's Python package installed (`sitetwin_client`, python/: `--package auto` uses it when
it imports, `require` insists), the client also runs on it: it decodes every edge cloud
(`edge/*/cloud`, a codec no .proto describes) into numpy and moves it into the site frame (`cloud_frames`,
`cloud_points`, and `cloud_on_map`: the share of points within 0.3 m of the map's height there), decodes
each map update with the package as well as with the numpy code below (`package_mismatches`: updates
the two read differently), and keeps a second copy of the map in a `sitetwin_client.LiveMap`, compared
tile for tile with this client's own where both hold the same revision (`package_tiles_equal` of
`package_tiles_compared`).

Map tiles (hub.proto, schema 1.11). A tile (ix, iy) holds tile_cells x tile_cells cells, row-major (row = y).
- A full tile (no `base_revision`, e.g. in a MapQueryReply) carries each layer as one zstd frame of
  tile_cells^2 little-endian values: encoding 1 f32, 2 u32, 3 i64 (NaN floats where unobserved).
- An update (`base_revision` set) lists the changed cells: `cells` is one zstd frame of LEB128 varints,
  the first the first index, each next one the gap `index - previous - 1`. Each layer is one zstd frame of
  one varint per listed cell, as a delta from the previous value of the layer:
    4 MILLI: 0 = NaN, else zigzag(q - q_prev) + 1, value q / 1000 (heights to 1 mm);
    5 LOG2:  same tagging, value 2^(q / 16) (variances);
    6 U32, 7 I64: zigzag(v - v_prev), no NaN tag (counts);
    8 I64_DICT (times in ns): varint k, the k distinct values ascending as zigzag deltas, then per cell
      zigzag(i - i_prev) of its value's index i;
    10 I64_DICT_INDEX (1.11, what a hub writes for times): as 8 with each index i a plain varint;
    11 U32_PLAIN (1.11, counts, sources): one plain varint per value;
    9 LOG2_PER_COUNT (1.11, variances beside a count): r = q + round(16 log2 max(count, 1)) with q as in
      5; varint zigzag(m) (m: the median r), then per cell 0 = NaN, else zigzag(r - m) + 1.
  q_prev is the previous non-NaN q of the layer, 0 before the first; zigzag maps 0, -1, 1, -2 to 0, 1, 2, 3.
  Base 0 lists every observed cell (the rest are unobserved); a base we hold (or have passed: the values
  are absolute) writes the listed cells; a newer base than we hold means we missed revisions, so we ask
  `hub/map/query` for the tile, whose reply carries the tile's current revision.
"""
import argparse
import importlib
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

try:
    import numpy as np
    import zenoh
    import zstandard
except ImportError as e:
    sys.exit(f"error: {e}; install the client's packages: pip install -r tests/python/requirements.txt")

PROTO_DIR = Path(__file__).resolve().parent.parent.parent / "proto" / "proto"
SCHEMA_MAJOR, SCHEMA_MINOR = 1, 11
SURFACE_LAYERS = ["height_m", "variance_m2", "count", "last_update_ns"]
FULL_DTYPES = {1: np.dtype("<f4"), 2: np.dtype("<u4"), 3: np.dtype("<i8")}
UPDATE_DTYPES = {4: np.float32, 5: np.float32, 6: np.uint32, 7: np.int64, 8: np.int64,
                 9: np.float32, 10: np.int64, 11: np.uint32}
ON_MAP_M = 0.3  # a cloud point "on the map": within this of the map's height at its cell
CONNECT_TIMEOUT_S = 30.0
QUERY_TIMEOUT_S = 10.0
MAX_QUERY_CELLS = 2048  # per side of one comparison query (the hub answers at most 4096²)


class ClientError(Exception):
    """An expected failure, reported as its message without a traceback."""


def load_bindings(out_dir):
    """Generates the sitetwin.v1 protobuf modules into out_dir and returns (hub_pb2, analytics_pb2)."""
    try:
        from grpc_tools import protoc
        import importlib.resources as resources
    except ImportError as e:
        raise ClientError(f"{e}: install grpcio-tools (pip install -r tests/python/requirements.txt)")
    protos = sorted(str(p) for p in (PROTO_DIR / "sitetwin" / "v1").glob("*.proto"))
    if not protos:
        raise ClientError(f"no .proto files under {PROTO_DIR}/sitetwin/v1")
    well_known = str(resources.files("grpc_tools") / "_proto")
    args = ["protoc", f"-I{PROTO_DIR}", f"-I{well_known}", f"--python_out={out_dir}", *protos]
    if protoc.main(args) != 0:
        raise ClientError(f"protoc failed on {PROTO_DIR}")
    sys.path.insert(0, str(out_dir))
    return (importlib.import_module("sitetwin.v1.hub_pb2"),
            importlib.import_module("sitetwin.v1.analytics_pb2"))


def decompress(data, limit):
    """One zstd frame, refusing one that says it decodes to more than `limit` bytes."""
    size = zstandard.frame_content_size(data) if data else 0
    if size > limit:
        raise ValueError(f"zstd frame of {size} bytes, more than the {limit} expected")
    return zstandard.ZstdDecompressor().decompress(data, max_output_size=limit) if data else b""


def read_varints(raw):
    """LEB128 varints of `raw` as a uint64 array (vectorised: each byte's 7 bits shifted into place)."""
    b = np.frombuffer(raw, np.uint8)
    if b.size == 0:
        return np.zeros(0, np.uint64)
    ends = np.flatnonzero(b < 0x80)
    if ends.size == 0 or ends[-1] != b.size - 1:
        raise ValueError("truncated varint")
    starts = np.concatenate(([0], ends[:-1] + 1))
    lengths = ends - starts + 1
    if lengths.max() > 10:
        raise ValueError("overlong varint")
    shift = (np.arange(b.size) - np.repeat(starts, lengths)) * 7
    return np.add.reduceat((b & 0x7F).astype(np.uint64) << shift.astype(np.uint64), starts)


def unzigzag(u):
    """Zigzag-decodes a uint64 array: 0, 1, 2, 3 -> 0, -1, 1, -2 (int64)."""
    return (u >> np.uint64(1)).astype(np.int64) ^ -(u & np.uint64(1)).astype(np.int64)


def decode_cells(data, cells_in_tile):
    """The listed cells of an update: gap varints -> ascending row-major indexes."""
    gaps = read_varints(decompress(data, cells_in_tile * 10))
    cells = np.cumsum(gaps.astype(np.int64) + 1) - 1
    if cells.size and (cells[-1] >= cells_in_tile or gaps.max() >= cells_in_tile):
        raise ValueError(f"cell index outside a tile of {cells_in_tile}")
    return cells


def decode_update_layers(layers, n):
    """An update's layers as {name: numpy array of n values}; a variance written relative to the cells'
    counts (encoding 9) after the count layer it needs."""
    out = {l.name: decode_update_layer(l, n) for l in layers if l.encoding != 9}
    for l in layers:
        if l.encoding == 9:
            if "count" not in out:
                raise ValueError(f"layer {l.name}: encoding 9 needs a count layer in the same tile")
            out[l.name] = decode_update_layer(l, n, out["count"])
    return out


def decode_update_layer(layer, n, count=None):
    """An update layer's n values (encodings 4-11) as a numpy array; `count`: the cells' counts (for 9)."""
    if layer.encoding not in UPDATE_DTYPES:
        raise ValueError(f"layer {layer.name}: encoding {layer.encoding} is not an update encoding")
    u = read_varints(decompress(layer.data, max(n, 1) * 20))
    if layer.encoding in (8, 10):
        k = int(u[0]) if u.size else -1
        if k < 0 or k > n or u.size != 1 + k + n:
            raise ValueError(f"layer {layer.name}: a dictionary of {k} for {n} cells in {u.size} varints")
        distinct = np.cumsum(unzigzag(u[1:1 + k]))
        index = np.cumsum(unzigzag(u[1 + k:])) if layer.encoding == 8 else u[1 + k:].astype(np.int64)
        if index.size and (index.min() < 0 or index.max() >= k):
            raise ValueError(f"layer {layer.name}: a dictionary index outside its {k} values")
        return distinct[index].astype(np.int64)
    if layer.encoding == 9:
        # r = q + round(16 log2 max(count, 1)): zigzag(median r), then 0 for NaN or zigzag(r - median) + 1.
        if u.size != n + 1:
            raise ValueError(f"layer {layer.name}: {u.size} values for {n} cells and a median")
        median, u = unzigzag(u[:1])[0], u[1:]
        nan = u == 0
        steps = np.round(np.log2(np.maximum(count.astype(np.float64), 1.0)) * 16.0).astype(np.int64)
        q = median + unzigzag(u[~nan] - np.uint64(1)) - steps[~nan]
        out = np.full(n, np.nan, np.float32)
        out[~nan] = np.exp2(q / 16.0).astype(np.float32)
        return out
    if u.size != n:
        raise ValueError(f"layer {layer.name}: {u.size} values for {n} cells")
    if layer.encoding in (4, 5):
        nan = u == 0
        q = np.cumsum(unzigzag(u[~nan] - np.uint64(1)))
        v = q / 1000.0 if layer.encoding == 4 else np.exp2(q / 16.0)
        out = np.full(n, np.nan, np.float32)
        out[~nan] = v.astype(np.float32)
        return out
    v = u.astype(np.int64) if layer.encoding == 11 else np.cumsum(unzigzag(u))
    if layer.encoding in (6, 11) and v.size and (v.min() < 0 or v.max() > 0xFFFFFFFF):
        raise ValueError(f"layer {layer.name}: value outside u32")
    return v.astype(UPDATE_DTYPES[layer.encoding])


def decode_full_layer(layer, cells_in_tile):
    """A full tile's layer (encodings 1-3): cells_in_tile little-endian values."""
    dtype = FULL_DTYPES.get(layer.encoding)
    if dtype is None:
        raise ValueError(f"layer {layer.name}: encoding {layer.encoding} is not a full-tile encoding")
    raw = decompress(layer.data, cells_in_tile * dtype.itemsize)
    if len(raw) != cells_in_tile * dtype.itemsize:
        raise ValueError(f"layer {layer.name}: {len(raw)} bytes for {cells_in_tile} cells")
    return np.frombuffer(raw, dtype).astype(dtype.newbyteorder("="))


def empty_layer(dtype, cells_in_tile):
    """An unobserved layer: NaN floats, 0 integers."""
    fill = np.nan if np.issubdtype(dtype, np.floating) else 0
    return np.full(cells_in_tile, fill, dtype)


class MapReplica:
    """The map rebuilt from tiles: per (ix, iy) the revision held and full numpy layers."""

    TAKEN, STALE, NEEDS_BASE = "taken", "stale", "needs_base"

    def __init__(self):
        self.lock = threading.Lock()
        self.tiles = {}  # (ix, iy) -> [revision, {layer name: np.ndarray}]
        self.spec = None  # (cell_size_m, tile_cells)

    def revision(self, key):
        """Revision held for the tile (0: none)."""
        with self.lock:
            return self.tiles[key][0] if key in self.tiles else 0

    def apply(self, msg):
        """Applies a MapTile (update or full) as hub.proto says; returns TAKEN, STALE or NEEDS_BASE."""
        if msg.schema_major != SCHEMA_MAJOR:
            raise ValueError(f"schema major {msg.schema_major}, this client reads {SCHEMA_MAJOR}")
        if not 0 < msg.tile_cells <= 1024 or not msg.cell_size_m > 0:
            raise ValueError(f"bad grid: {msg.tile_cells} cells of {msg.cell_size_m} m")
        key, spec, n = (msg.ix, msg.iy), (msg.cell_size_m, msg.tile_cells), msg.tile_cells ** 2
        with self.lock:
            if self.spec is not None and spec != self.spec:
                return self.STALE
            held = self.tiles.get(key)
            if held is not None and msg.revision <= held[0]:
                return self.STALE
            if not msg.HasField("base_revision"):
                layers = {l.name: decode_full_layer(l, n) for l in msg.layers}
            else:
                base = msg.base_revision
                if base > 0 and (held is None or base > held[0]):
                    return self.NEEDS_BASE
                cells = decode_cells(msg.cells, n)
                values = decode_update_layers(msg.layers, cells.size)
                layers = {} if base == 0 else held[1]
                for name, v in values.items():
                    full = layers.setdefault(name, empty_layer(v.dtype, n))
                    full[cells] = v
            self.tiles[key] = [msg.revision, layers]
            self.spec = spec
            return self.TAKEN

    @staticmethod
    def tile_extent(key, spec):
        """The site rectangle (min_x, min_y, max_x, max_y) of tile key on grid spec (cell m, cells)."""
        size = spec[0] * spec[1]
        return (key[0] * size, key[1] * size, (key[0] + 1) * size, (key[1] + 1) * size)

    def bbox(self):
        """The bounding rectangle of the tiles held, or None."""
        with self.lock:
            if not self.tiles:
                return None
            xs = [k[0] for k in self.tiles]
            ys = [k[1] for k in self.tiles]
        lo = self.tile_extent((min(xs), min(ys)), self.spec)
        hi = self.tile_extent((max(xs), max(ys)), self.spec)
        return (lo[0], lo[1], hi[2], hi[3])

    def layer(self, key, name):
        """A copy of the tile's layer `name` (height_m, last_update_ns, ...), or None."""
        with self.lock:
            tile = self.tiles.get(key)
            h = tile[1].get(name) if tile else None
            return None if h is None else h.copy()

    def observed_cells(self):
        """Cells with a height, over every tile held."""
        with self.lock:
            return sum(int(np.isfinite(t[1]["height_m"]).sum()) for t in self.tiles.values()
                       if "height_m" in t[1])


def enum_name(m, field):
    """The name of an enum field's value without its type prefix (TRUCK_PHASE_LOADING -> LOADING)."""
    values = m.DESCRIPTOR.fields_by_name[field].enum_type.values
    prefix = values[0].name.removesuffix("UNSPECIFIED")
    number = getattr(m, field)
    return next((v.name.removeprefix(prefix) for v in values if v.number == number), str(number))


def describe(kind, m):
    """One line for an analytics message."""
    if kind == "grading":
        return (f"grading  {m.design_id}/{m.machine or '-'}: {m.percent_complete:5.1f}% "
                f"graded {m.graded_area_m2:.1f}/{m.design_area_m2:.1f} m², cut {m.cut_remaining_m3:.2f} m³ "
                f"fill {m.fill_remaining_m3:.2f} m³, {m.productivity_m2_s:+.3f} m²/s")
    if kind == "columns":
        return (f"column   {m.column_id}: {m.height_m:.2f}/{m.design_height_m:.2f} m "
                f"({100 * m.completion:.0f}%, planned {m.planned_percent:.0f}%), {enum_name(m, 'status')}, "
                f"delay {m.delay_days:+.1f} d")
    subject = getattr(m, "truck_id", "") or getattr(m, "machine", "")
    detail = {
        "excavation_point": lambda: f"dig at ({m.point_m.x:.2f}, {m.point_m.y:.2f}, {m.point_m.z:.2f})",
        "loading_point": lambda: f"drop at ({m.point_m.x:.2f}, {m.point_m.y:.2f}, {m.point_m.z:.2f})",
        "truck": lambda: f"{enum_name(m, 'phase')}, passes {m.passes}, fitness {m.fitness:.2f}",
        "volume": lambda: f"{m.loaded_volume_m3:.2f}/{m.capacity_m3:.2f} m³, confidence {m.confidence:.2f}",
    }.get(kind, lambda: f"{enum_name(m, 'kind')}, {m.loaded_volume_m3:.2f} m³, passes {m.passes}")()
    return f"loading  {kind} {subject}: {detail}"


class Client:
    """Subscriptions, counters and the region queries of one session."""

    def __init__(self, session, site, hub_pb2, analytics_pb2, package=None):
        self.session, self.site, self.hub, self.an = session, site, hub_pb2, analytics_pb2
        self.replica = MapReplica()
        self.pending = {}  # (ix, iy) -> (newest base_revision an update needed, grid spec)
        self.counts = dict(updates=0, base_queries=0, grading_samples=0, loading_messages=0,
                           column_progress=0, map_bytes=0, overview_bytes=0, json_messages=0,
                           decode_errors=0, cloud_frames=0, cloud_points=0, cloud_checked=0,
                           cloud_on_map=0, package_decoded=0, package_mismatches=0)
        self.cloud_sources = set()
        self.overview = {}  # (ix, iy) -> (revision, cell_size_m, tile_cells, cells, heights)
        self.lock = threading.Lock()
        a = analytics_pb2
        self.loading_types = {"excavation_point": a.ExcavationPoint, "truck": a.TruckState,
                              "volume": a.LoadVolume, "loading_point": a.LoadingPoint,
                              "complete": a.LoadingEvent, "events": a.LoadingEvent}
        root = f"sitetwin/v1/{site}"
        self.query_key = f"{root}/hub/map/query"
        self.subscribers = [
            session.declare_subscriber(f"{root}/hub/map/surface/*", self.on_tile),
            session.declare_subscriber(f"{root}/hub/map/overview/*", self.on_overview),
            session.declare_subscriber(f"{root}/analytics/grading/**", self.on_analytics),
            session.declare_subscriber(f"{root}/analytics/loading/**", self.on_analytics),
            session.declare_subscriber(f"{root}/analytics/columns/*", self.on_analytics),
            session.declare_subscriber(f"{root}/json/analytics/**", self.on_json),
        ]
        self.package = package
        if package is not None:
            self.pkg_site = package.Site(session, site, on_error=self.error)
            self.pkg_site.on_clouds(self.on_cloud)
            self.pkg_map = self.pkg_site.live_map("surface")

    def count(self, name, n=1):
        with self.lock:
            self.counts[name] += n

    def error(self, key, reason):
        self.count("decode_errors")
        print(f"warning: {key}: {reason}", file=sys.stderr, flush=True)

    def on_tile(self, sample):
        """A map update: apply it, or note the tile for a base query (done from the main loop)."""
        payload = sample.payload.to_bytes()
        try:
            msg = self.hub.MapTile.FromString(payload)
            self.count("map_bytes", len(payload))
            # The package's decode is counted before the update: the summary, read from another thread
            # while updates still arrive, never shows an update the package has not read yet.
            if self.package is not None:
                self.check_package_decoding(msg, payload)
            if msg.HasField("base_revision"):
                self.count("updates")
            if self.replica.apply(msg) == MapReplica.NEEDS_BASE:
                with self.lock:
                    key = (msg.ix, msg.iy)
                    base = max(self.pending.get(key, (0,))[0], msg.base_revision)
                    self.pending[key] = (base, (msg.cell_size_m, msg.tile_cells))
        except Exception as e:  # a bad message must not stop the subscriber
            self.error(sample.key_expr, e)

    def check_package_decoding(self, msg, payload):
        """Decodes an update with the package too; counts a mismatch unless both read the same cells and
        values (NaN equal to NaN)."""
        theirs = self.package.decode_map_tile(payload)
        same = (theirs.ix, theirs.iy, theirs.revision) == (msg.ix, msg.iy, msg.revision)
        if msg.HasField("base_revision"):
            cells = decode_cells(msg.cells, msg.tile_cells ** 2)
            ours = decode_update_layers(msg.layers, cells.size)
            same = same and theirs.base_revision == msg.base_revision and np.array_equal(theirs.cells, cells)
        else:
            ours = {l.name: decode_full_layer(l, msg.tile_cells ** 2) for l in msg.layers}
        same = same and set(ours) == set(theirs.layers) and all(
            np.array_equal(np.ravel(theirs.layers[name]), v, equal_nan=v.dtype.kind == "f")
            for name, v in ours.items())
        self.count("package_decoded")
        if not same:
            self.count("package_mismatches")
            print(f"warning: the package reads update {msg.ix}_{msg.iy} r{msg.revision} differently",
                  file=sys.stderr, flush=True)

    def on_cloud(self, frame):
        """An edge cloud decoded by the package: count it, and check its points against the map in the
        site frame (where the map has a height)."""
        with self.lock:
            self.counts["cloud_frames"] += 1
            self.counts["cloud_points"] += len(frame)
            self.cloud_sources.add(frame.source)
        if frame.site_from_sensor is None or self.replica.spec is None:
            return
        xyz = frame.xyz_site()
        xyz = xyz[np.isfinite(xyz).all(axis=1)]
        cell, n = self.replica.spec
        ij = np.floor(xyz[:, :2] / cell).astype(np.int64)
        keys, local = np.floor_divide(ij, n), np.mod(ij, n)
        checked = on_map = 0
        for key in {tuple(k) for k in keys[:: max(1, len(keys) // 2000)]}:  # the tiles a sample touches
            heights = self.replica.layer(key, "height_m")
            if heights is None:
                continue
            mine = (keys == key).all(axis=1)
            h = heights[local[mine, 1] * n + local[mine, 0]]
            seen = np.isfinite(h)
            checked += int(seen.sum())
            on_map += int((np.abs(xyz[mine, 2][seen] - h[seen]) <= ON_MAP_M).sum())
        self.count("cloud_checked", checked)
        self.count("cloud_on_map", on_map)

    def compare_package_map(self):
        """Compares the package's LiveMap with this client's map, tile by tile where both hold the same
        revision: (tiles compared, of them equal in every layer)."""
        self.pkg_map.sync()
        compared = equal = 0
        for key in self.pkg_map.keys():
            with self.replica.lock:
                held = self.replica.tiles.get(key)
                revision, layers = (held[0], dict(held[1])) if held else (0, {})
            theirs = self.pkg_map.tile(*key)
            if theirs is None or theirs.revision != revision:
                continue
            compared += 1
            equal += set(layers) == set(theirs.layers) and all(
                np.array_equal(np.ravel(theirs.layers[name]), v, equal_nan=v.dtype.kind == "f")
                for name, v in layers.items())
        return compared, equal

    def on_overview(self, sample):
        """An overview tile (coarse cells, every observed one listed: base 0): replace what we hold."""
        payload = sample.payload.to_bytes()
        try:
            msg = self.hub.MapTile.FromString(payload)
            if not msg.HasField("base_revision") or msg.base_revision != 0:
                raise ValueError("an overview update lists its whole tile (base_revision 0)")
            cells = decode_cells(msg.cells, msg.tile_cells ** 2)
            heights = decode_update_layers(msg.layers, cells.size)["height_m"]
            with self.lock:
                self.counts["overview_bytes"] += len(payload)
                held = self.overview.get((msg.ix, msg.iy))
                if held is None or held[0] < msg.revision:
                    self.overview[(msg.ix, msg.iy)] = (msg.revision, msg.cell_size_m, msg.tile_cells,
                                                       cells, heights)
        except Exception as e:  # a bad message must not stop the subscriber
            self.error(sample.key_expr, e)

    def compare_overview(self):
        """Queries each overview tile's extent at its resolution and returns (coarse cells compared, of
        them within 5 mm of the hub's current coarse map)."""
        with self.lock:
            tiles = dict(self.overview)
        compared = within = 0
        for (ix, iy), (_, cell, n, cells, heights) in sorted(tiles.items()):
            reply = self.query(MapReplica.tile_extent((ix, iy), (cell, n)), ["height_m"], attempts=3,
                               resolution_m=cell)
            for t in reply.tiles if reply else []:
                if (t.ix, t.iy) != (ix, iy):
                    continue
                try:
                    theirs = decode_full_layer(t.layers[0], n * n)[cells]
                except (ValueError, IndexError) as e:
                    self.error(self.query_key, e)
                    continue
                both = np.isfinite(theirs) & np.isfinite(heights)
                compared += int(both.sum())
                within += int((np.abs(theirs - heights)[both] <= 0.005).sum())
        return compared, within

    def on_json(self, sample):
        """The JSON mirror of an analytics key: plain JSON, no protobuf (64-bit integers as strings)."""
        try:
            m = json.loads(sample.payload.to_bytes())
            if not isinstance(m, dict) or int(m.get("schema_major", 0)) != SCHEMA_MAJOR:
                raise ValueError(f"not a sitetwin v{SCHEMA_MAJOR} message: {str(m)[:80]}")
            int(m.get("stamp_ns", "0"))  # a string holding the exact integer
            self.count("json_messages")
        except (ValueError, TypeError) as e:
            self.error(sample.key_expr, e)

    def on_analytics(self, sample):
        """An analytics sample: decode by key and print one line."""
        key = str(sample.key_expr)
        parts = key.split("/")  # sitetwin v1 <site> analytics <kind> <...>
        kind = parts[5] if parts[4] == "loading" and len(parts) > 5 else parts[4]
        cls = {"grading": self.an.GradingSample, "columns": self.an.ColumnProgress}.get(kind) \
            or self.loading_types.get(kind)
        if cls is None:
            return
        try:
            m = cls.FromString(sample.payload.to_bytes())
            if m.schema_major != SCHEMA_MAJOR:
                raise ValueError(f"schema major {m.schema_major}")
        except Exception as e:
            self.error(key, e)
            return
        self.count({"grading": "grading_samples", "columns": "column_progress"}.get(kind, "loading_messages"))
        print(describe(kind, m), flush=True)

    def query(self, rect, layers, attempts=1, resolution_m=0.0):
        """A region query (at the map's resolution, or `resolution_m`): its MapQueryReply, or None when
        `attempts` gets (1 s apart) brought no usable reply (none at all: the hub is gone or its link is
        down)."""
        q = self.hub.MapQuery(schema_major=SCHEMA_MAJOR, schema_minor=SCHEMA_MINOR, layers=layers,
                              resolution_m=resolution_m,
                              bbox=self.hub.SiteRect(min_x_m=rect[0], min_y_m=rect[1],
                                                     max_x_m=rect[2], max_y_m=rect[3]))
        for attempt in range(attempts):
            if attempt:
                time.sleep(1.0)
            for reply in self.session.get(self.query_key, payload=q.SerializeToString(),
                                          timeout=QUERY_TIMEOUT_S):
                if reply.ok is None:
                    print(f"warning: map query refused: {reply.err.payload.to_string()}", file=sys.stderr)
                    continue
                try:
                    answer = self.hub.MapQueryReply.FromString(reply.ok.payload.to_bytes())
                    if answer.schema_major != SCHEMA_MAJOR:
                        raise ValueError(f"schema major {answer.schema_major}")
                    return answer
                except Exception as e:  # protobuf's DecodeError or ours
                    self.error(self.query_key, f"bad MapQueryReply: {e}")
        return None

    def fetch_bases(self, until):
        """Asks the hub for every tile an update could not apply on (unless one arrived meanwhile),
        until the monotonic time `until`."""
        with self.lock:
            pending, self.pending = self.pending, {}
        for key, (base, spec) in sorted(pending.items()):
            if time.monotonic() >= until:
                break
            if self.replica.revision(key) >= base:
                continue
            self.count("base_queries")
            reply = self.query(MapReplica.tile_extent(key, spec), SURFACE_LAYERS)
            for tile in reply.tiles if reply else []:
                try:
                    self.replica.apply(tile)  # stale unless newer than what we hold
                except ValueError as e:
                    self.error(self.query_key, e)

    def compare(self, rect):
        """Queries rect at the map's resolution and compares it with the rebuilt map. Returns a dict:
        compared (cells both hold), within_5mm (of those), unchanged (cells the hub has not fused into
        since the update we hold: same last_update_ns) and unchanged_within_1mm (of those: the
        reconstruction itself, as heights travel quantised to 1 mm). The hub's map moves on while the
        updates are paced (analytics' `surface` group: a tile every 20 s), so only the unchanged cells must agree."""
        cell = self.replica.spec[0]
        step = cell * MAX_QUERY_CELLS
        out = {"compared": 0, "within_5mm": 0, "unchanged": 0, "unchanged_within_1mm": 0}
        y = rect[1]
        while y < rect[3]:
            x = rect[0]
            while x < rect[2]:
                chunk = (x, y, min(x + step, rect[2]), min(y + step, rect[3]))
                reply = self.query(chunk, ["height_m", "last_update_ns"], attempts=3)
                if reply is None:
                    print("warning: no reply to the comparison query (has the site stopped?): "
                          "nothing compared", file=sys.stderr)
                    return out
                for t in reply.tiles:
                    key = (t.ix, t.iy)
                    ours, our_times = self.replica.layer(key, "height_m"), self.replica.layer(key, "last_update_ns")
                    if ours is None or (t.cell_size_m, t.tile_cells) != self.replica.spec:
                        continue
                    try:
                        theirs = {l.name: decode_full_layer(l, t.tile_cells ** 2) for l in t.layers}
                    except ValueError as e:
                        self.error(self.query_key, e)
                        continue
                    if "height_m" not in theirs:
                        continue
                    both = np.isfinite(ours) & np.isfinite(theirs["height_m"])
                    diff = np.abs(ours - theirs["height_m"])
                    out["compared"] += int(both.sum())
                    out["within_5mm"] += int((diff[both] <= 0.005).sum())
                    if our_times is not None and "last_update_ns" in theirs:
                        same = both & (our_times == theirs["last_update_ns"])
                        out["unchanged"] += int(same.sum())
                        out["unchanged_within_1mm"] += int((diff[same] <= 0.001).sum())
                x += step
            y += step
        return out


def load_package(mode):
    """This repository's Python package (`sitetwin_client`) for mode auto (if it imports) or require."""
    if mode == "off":
        return None
    try:
        import sitetwin_client
    except ImportError as e:
        if mode == "require":
            raise ClientError(f"--package require: {e}; build and install python/ (see its README.md)")
        return None
    if sitetwin_client.SCHEMA_MAJOR != SCHEMA_MAJOR:
        raise ClientError(f"sitetwin_client reads schema {sitetwin_client.SCHEMA_MAJOR}, this client {SCHEMA_MAJOR}")
    return sitetwin_client


def open_session(endpoint):
    """A zenoh client session to endpoint, retried for up to CONNECT_TIMEOUT_S."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    deadline = time.monotonic() + CONNECT_TIMEOUT_S
    while True:
        try:
            return zenoh.open(conf)
        except zenoh.ZError as e:
            if time.monotonic() > deadline:
                reason = str(e).split(" at /")[0].strip()  # drop zenoh's source location
                raise ClientError(
                    f"cannot connect to {endpoint} within {CONNECT_TIMEOUT_S:.0f} s ({reason}); is the "
                    "site running? `sitetwin demo` prints its listen endpoint at start "
                    "('site demo: Zenoh router listening on tcp/...')") from None
            time.sleep(0.5)


def parse_region(text):
    """'minx,miny,maxx,maxy' -> a tuple of floats with min < max."""
    try:
        r = tuple(float(v) for v in text.split(","))
    except ValueError:
        r = ()
    if len(r) != 4 or not (r[0] < r[2] and r[1] < r[3]):
        raise argparse.ArgumentTypeError(f"--region wants minx,miny,maxx,maxy with min < max, not {text!r}")
    return r


def run(args, hub_pb2, analytics_pb2):
    """Subscribes for args.seconds, then compares; returns the summary dict."""
    session = open_session(args.connect)
    try:
        client = Client(session, args.site, hub_pb2, analytics_pb2, load_package(args.package))
        print(f"connected to {args.connect}; listening to site {args.site} for {args.seconds:g} s",
              file=sys.stderr, flush=True)
        end = time.monotonic() + args.seconds
        try:
            while time.monotonic() < end:
                client.fetch_bases(end)
                if client.package is not None:
                    client.pkg_map.sync()
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("interrupted: comparing what we have", file=sys.stderr)
        rect = args.region or client.replica.bbox()
        cmp = {"compared": 0, "within_5mm": 0, "unchanged": 0, "unchanged_within_1mm": 0}
        if rect is None:
            print("warning: no map tiles received: nothing to compare", file=sys.stderr)
        elif client.replica.spec is None:
            print("warning: --region given but no map tiles received", file=sys.stderr)
        else:
            cmp = client.compare(rect)
        overview_compared, overview_within = client.compare_overview()
        package = {}
        if client.package is not None:
            tiles_compared, tiles_equal = client.compare_package_map()
            package = {"package": client.package.__name__, "package_tiles": len(client.pkg_map),
                       "package_tiles_compared": tiles_compared, "package_tiles_equal": tiles_equal,
                       "package_errors": client.pkg_site.errors}
        with client.lock:
            c = dict(client.counts)
            overview_tiles = len(client.overview)
            overview_cells = sum(t[3].size for t in client.overview.values())
        return {"tiles": len(client.replica.tiles), "updates": c["updates"],
                "base_queries": c["base_queries"], "observed_cells": client.replica.observed_cells(),
                "grading_samples": c["grading_samples"], "loading_messages": c["loading_messages"],
                "column_progress": c["column_progress"], "compared_cells": cmp["compared"],
                "within_5mm": cmp["within_5mm"] / cmp["compared"] if cmp["compared"] else 0.0,
                "unchanged_cells": cmp["unchanged"],
                "unchanged_within_1mm": cmp["unchanged_within_1mm"] / cmp["unchanged"] if cmp["unchanged"] else 0.0,
                "map_bytes": c["map_bytes"],
                "overview_tiles": overview_tiles, "overview_cells": overview_cells,
                "overview_bytes": c["overview_bytes"], "json_messages": c["json_messages"], "overview_compared": overview_compared,
                "overview_within_5mm": overview_within / overview_compared if overview_compared else 0.0,
                "decode_errors": c["decode_errors"],
                "cloud_frames": c["cloud_frames"], "cloud_points": c["cloud_points"],
                "cloud_sources": sorted(client.cloud_sources),
                "cloud_checked": c["cloud_checked"],
                "cloud_on_map": c["cloud_on_map"] / c["cloud_checked"] if c["cloud_checked"] else 0.0,
                "package_decoded": c["package_decoded"], "package_mismatches": c["package_mismatches"],
                **package}
    finally:
        session.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447", help="the site router's endpoint")
    ap.add_argument("--site", required=True, help="the site's name (sitetwin demo: demo)")
    ap.add_argument("--seconds", type=float, default=30.0, help="how long to listen before comparing")
    ap.add_argument("--summary", type=Path, help="write the summary as JSON here")
    ap.add_argument("--region", type=parse_region, help="minx,miny,maxx,maxy (m) to compare; "
                    "default: the bounding box of the tiles received")
    ap.add_argument("--package", choices=["auto", "require", "off"], default="auto",
                    help="run on this repository's sitetwin_client package too (auto: when it imports)")
    args = ap.parse_args()
    try:
        with tempfile.TemporaryDirectory(prefix="sitetwin-pb-") as tmp:
            hub_pb2, analytics_pb2 = load_bindings(tmp)
        summary = run(args, hub_pb2, analytics_pb2)
    except ClientError as e:
        sys.exit(f"error: {e}")
    except KeyboardInterrupt:
        sys.exit("interrupted")
    print("summary: " + ", ".join(f"{k} {v:.4f}" if isinstance(v, float) else f"{k} {v}"
                                  for k, v in summary.items()), flush=True)
    if args.summary:
        try:
            args.summary.write_text(json.dumps(summary, indent=2) + "\n")
        except OSError as e:
            sys.exit(f"error: cannot write the summary: {e}")


if __name__ == "__main__":
    main()
