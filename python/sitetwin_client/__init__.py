"""Live clients of a sitetwin site.

The native part (``sitetwin_client._native``, Rust through PyO3) decodes what a client cannot decode from the
``.proto`` files alone: cloud payloads (the codecs of ``sitetwin-proto``) and the hub's compact map
updates, into numpy arrays; it also builds the site's keys. ``sitetwin_client.Site`` wraps the Zenoh
subscriptions (``eclipse-zenoh``)::

    import sitetwin_client as sitetwin
    with sitetwin.Site.connect("tcp/127.0.0.1:7447", "demo") as site:
        site.on_clouds(lambda f: print(f.source, f.seq, f.xyz_site().mean(axis=0)))
        surface = site.live_map("surface")
        ...
        surface.sync()                       # fetch the tiles an update could not apply on
        heights, (x0, y0) = surface.mosaic("height_m")

The import name is not ``sitetwin``: that is the protobuf package (``sitetwin.v1``) that protoc generates
from proto/, which a client may use beside this one.

Decoders raise ``sitetwin_client.DecodeError`` (a ``ValueError``) for bytes that are not what they should be.
proto/README.md documents every key, message and byte layout.
"""
from ._native import (
    SCHEMA_MAJOR,
    SCHEMA_MINOR,
    CloudFrame,
    DecodeError,
    MapReplica,
    MapTile,
    decode_cloud_frame,
    decode_map_query_reply,
    decode_map_tile,
    encode_cloud_frame,
    encode_map_query,
    key_analytics,
    key_edge_clouds,
    key_map_group,
    key_map_query,
    key_site_clouds,
    map_group_layers,
    message_json,
)
from .live import LiveMap, Site, message

__all__ = [
    "SCHEMA_MAJOR", "SCHEMA_MINOR", "CloudFrame", "DecodeError", "LiveMap", "MapReplica", "MapTile",
    "Site", "decode_cloud_frame", "decode_map_query_reply", "decode_map_tile", "encode_cloud_frame",
    "encode_map_query",
    "key_analytics", "key_edge_clouds", "key_map_group", "key_map_query", "key_site_clouds", "map_group_layers",
    "message",
    "message_json",
]
