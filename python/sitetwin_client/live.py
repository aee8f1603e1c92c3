"""Zenoh subscriptions of a site, handing decoded messages to callbacks."""
import json
import threading
import time

import zenoh

from . import _native

CONNECT_TIMEOUT_S = 30.0
QUERY_TIMEOUT_S = 10.0


def message(name, data):
    """The message ``name`` (``GradingSample``, ``LoadVolume``, ... as in the .proto files) in ``data`` as a
    dict, by proto3's JSON mapping: field names as in the schema, 64-bit integers as strings."""
    return json.loads(_native.message_json(name, data))


class Site:
    """A site's live data: subscriptions whose callbacks get decoded frames and tiles, and region queries.

    A message that does not decode is counted in ``errors`` (with the newest in ``last_error``) and handed
    to ``on_error`` if given; it never stops the subscription.
    """

    def __init__(self, session, site, on_error=None):
        self.session, self.site, self.on_error = session, site, on_error
        self.errors, self.last_error = 0, None
        self._owned, self._subscribers, self._lock = False, [], threading.Lock()

    @classmethod
    def connect(cls, endpoint, site, timeout_s=CONNECT_TIMEOUT_S, on_error=None):
        """Joins the site's router at ``endpoint`` (``tcp/127.0.0.1:7447``) as a Zenoh client, retrying for
        ``timeout_s``; the session closes with the Site."""
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                session = zenoh.open(conf)
                break
            except zenoh.ZError as e:
                if time.monotonic() > deadline:
                    raise ConnectionError(f"cannot connect to {endpoint} within {timeout_s:.0f} s: "
                                          f"{str(e).split(' at /')[0].strip()}") from None
                time.sleep(0.5)
        out = cls(session, site, on_error)
        out._owned = True
        return out

    def _failed(self, key, error):
        with self._lock:
            self.errors += 1
            self.last_error = f"{key}: {error}"
        if self.on_error is not None:
            self.on_error(str(key), error)

    def _subscribe(self, key, decode, callback):
        def handler(sample):
            try:
                decoded = decode(sample.payload.to_bytes())
            except ValueError as e:  # DecodeError is a ValueError
                self._failed(sample.key_expr, e)
                return
            callback(decoded)
        sub = self.session.declare_subscriber(key, handler)
        self._subscribers.append(sub)
        return sub

    def on_clouds(self, callback, frame="sensor"):
        """Calls ``callback(CloudFrame)`` for each cloud: every edge's, in its sensor frame (``frame="sensor"``,
        ``edge/*/cloud``), or the hub's registered clouds in the site frame (``frame="site"``,
        ``hub/cloud/*``, which the hub puts only while someone subscribes)."""
        if frame not in ("sensor", "site"):
            raise ValueError(f"frame is 'sensor' or 'site', not {frame!r}")
        key = _native.key_edge_clouds(self.site) if frame == "sensor" else _native.key_site_clouds(self.site)
        return self._subscribe(key, _native.decode_cloud_frame, callback)

    def on_map(self, group, callback):
        """Calls ``callback(MapTile)`` for each update of one layer group (``elevation``, ``surface``,
        ``detail``, ``overview``)."""
        return self._subscribe(_native.key_map_group(self.site, group), _native.decode_map_tile, callback)

    def live_map(self, group="surface"):
        """One layer group of the map, kept current from its updates (see ``LiveMap``)."""
        return LiveMap(self, group)

    def query_bytes(self, rect, layers=None, resolution_m=0.0, timeout_s=QUERY_TIMEOUT_S):
        """The bytes of the hub's ``MapQueryReply`` for ``rect = (min_x_m, min_y_m, max_x_m, max_y_m)``, or
        None when no hub answered within ``timeout_s``. Raises ``RuntimeError`` when the hub refuses."""
        payload = _native.encode_map_query(*rect, layers=layers, resolution_m=resolution_m)
        for reply in self.session.get(_native.key_map_query(self.site), payload=payload, timeout=timeout_s):
            if reply.ok is None:
                raise RuntimeError(f"the hub refused the map query: {reply.err.payload.to_string()}")
            return reply.ok.payload.to_bytes()
        return None

    def query_region(self, rect, layers=None, resolution_m=0.0, timeout_s=QUERY_TIMEOUT_S):
        """The hub's full tiles over ``rect`` (``MapTile``s, one layer array per tile), [] when no hub
        answered."""
        data = self.query_bytes(rect, layers, resolution_m, timeout_s)
        return [] if data is None else _native.decode_map_query_reply(data)

    def close(self):
        """Undeclares the subscriptions, and closes the session if ``connect`` opened it."""
        for sub in self._subscribers:
            sub.undeclare()
        self._subscribers.clear()
        if self._owned:
            self.session.close()
            self._owned = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LiveMap:
    """One layer group of the hub's map kept current: each update applied to a ``MapReplica`` as it arrives.

    An update that applies on a revision not held (a late join, a lost sample) leaves its tile pending;
    ``sync()`` fetches the pending tiles by region query. Call it from your own thread (not from a Zenoh
    callback), e.g. once a second. Reads (``tile``, ``keys``, ``mosaic``) are safe from any thread.
    """

    def __init__(self, site, group):
        self.site, self.group = site, group
        self.replica = _native.MapReplica()
        self.updates = self.bytes = self.base_queries = 0
        self._lock = threading.Lock()
        self._subscriber = site.session.declare_subscriber(_native.key_map_group(site.site, group),
                                                           self._on_sample)
        site._subscribers.append(self._subscriber)

    def _on_sample(self, sample):
        data = sample.payload.to_bytes()
        try:
            with self._lock:
                self.replica.apply(data)
                self.updates += 1
                self.bytes += len(data)
        except ValueError as e:
            self.site._failed(sample.key_expr, e)

    def sync(self, timeout_s=QUERY_TIMEOUT_S):
        """Queries the hub for every pending tile; returns how many tiles it took."""
        with self._lock:
            pending = self.replica.pending()
            extents = [self.replica.extent_m(ix, iy) for ix, iy, _ in pending]
            spec = self.replica.spec
        taken = 0
        layers = _native.map_group_layers(self.group)
        # The overview is the map resampled to its own cells; the other groups are at the map's.
        resolution_m = spec[0] if spec is not None and self.group == "overview" else 0.0
        for extent in extents:
            self.base_queries += 1
            data = self.site.query_bytes(extent, layers=layers, resolution_m=resolution_m,
                                         timeout_s=timeout_s)
            if data is not None:
                with self._lock:
                    taken += self.replica.apply_reply(data)
        return taken

    def tile(self, ix, iy):
        """The full tile (ix, iy) as a ``MapTile`` (layers as tile_cells x tile_cells arrays), or None."""
        with self._lock:
            return self.replica.tile(ix, iy)

    def revision(self, ix, iy):
        """The revision held for tile (ix, iy), 0 for none."""
        with self._lock:
            return self.replica.revision(ix, iy)

    def keys(self):
        """The (ix, iy) of every tile held."""
        with self._lock:
            return self.replica.keys()

    def mosaic(self, layer="height_m"):
        """``(array, (min_x_m, min_y_m))``: the layer over every tile held (row = y from the south), or
        None before the first tile."""
        with self._lock:
            return self.replica.mosaic(layer)

    def __len__(self):
        with self._lock:
            return len(self.replica)
