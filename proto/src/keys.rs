//! Every Zenoh key expression of sitetwin. A key string anywhere else in the code base is a bug.
//!
//! Layout: `sitetwin/v1/<site>/<service>/...`; see `proto/README.md` for rates and message types.

use sitetwin_core::grid::TileKey;

/// First two chunks of every key.
pub const ROOT: &str = "sitetwin/v1";

/// Topics an edge agent publishes under `sitetwin/v1/<site>/edge/<source>/<topic>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EdgeTopic {
    /// `CloudFrame`.
    Cloud,
    /// `CloudChunk`: pieces of a `CloudFrame` too large to send whole.
    CloudChunk,
    /// `MachinePose`.
    Pose,
    /// `JointState`.
    Joints,
    /// `SensorCalibration` the edge uses.
    Calibration,
    /// `Health`.
    Health,
    /// `TruckTag`: a reader at the stand's approach names the next truck.
    TruckTag,
}

impl EdgeTopic {
    /// The last chunk of the key.
    pub fn as_str(self) -> &'static str {
        match self {
            EdgeTopic::Cloud => "cloud",
            EdgeTopic::CloudChunk => "cloud_chunk",
            EdgeTopic::Pose => "pose",
            EdgeTopic::Joints => "joints",
            EdgeTopic::Calibration => "calibration",
            EdgeTopic::Health => "health",
            EdgeTopic::TruckTag => "truck_tag",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        [
            Self::Cloud,
            Self::CloudChunk,
            Self::Pose,
            Self::Joints,
            Self::Calibration,
            Self::Health,
            Self::TruckTag,
        ]
        .into_iter()
        .find(|t| t.as_str() == s)
    }
}

/// A name used as one key chunk (site, source, layer) is not acceptable.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    /// The name is empty, too long, or has characters other than `A-Z a-z 0-9 _ - .`.
    #[error("invalid {what} name {name:?}: use 1–64 characters of A-Z a-z 0-9 _ - .")]
    BadName {
        /// Which chunk ("site", "source", "layer", ...).
        what: &'static str,
        /// The offending name.
        name: String,
    },
    /// The key is not one sitetwin publishes.
    #[error("not a sitetwin v1 key: {0:?}")]
    Unknown(String),
    /// The name would make the key match another key family's wildcard.
    #[error("{what} name {name:?} is reserved in this key (it would match `**/{name}`)")]
    Reserved {
        /// Which chunk.
        what: &'static str,
        /// The offending name.
        name: String,
    },
}

/// Checks that `name` can be one key chunk.
pub fn check_name(what: &'static str, name: &str) -> Result<(), KeyError> {
    let ok = (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'));
    if ok {
        Ok(())
    } else {
        Err(KeyError::BadName {
            what,
            name: name.to_string(),
        })
    }
}

/// `sitetwin/v1/<site>/edge/<source>/<topic>`.
pub fn edge(site: &str, source: &str, topic: EdgeTopic) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("source", source)?;
    Ok(format!("{ROOT}/{site}/edge/{source}/{}", topic.as_str()))
}

/// `sitetwin/v1/<site>/edge/*/<topic>`: one topic of every edge of a site.
pub fn edge_all(site: &str, topic: EdgeTopic) -> Result<String, KeyError> {
    check_name("site", site)?;
    Ok(format!("{ROOT}/{site}/edge/*/{}", topic.as_str()))
}

/// `sitetwin/v1/<site>/hub/map/<layer>/<ix>_<iy>`.
pub fn hub_map_tile(site: &str, layer: &str, tile: TileKey) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("layer", layer)?;
    Ok(format!(
        "{ROOT}/{site}/hub/map/{layer}/{}_{}",
        tile.ix, tile.iy
    ))
}

/// The JSON mirror's key of `key` (`sitetwin/v1/<site>/<rest>` → `sitetwin/v1/<site>/json/<rest>`), where
/// the message put on `key` goes again as canonical JSON (`crate::json`); `None` for a key outside
/// `sitetwin/v1/<site>/` or already a mirror key.
pub fn json_mirror(key: &str) -> Option<String> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let (site, rest) = rest.split_once('/')?;
    if check_name("site", site).is_err() || rest.is_empty() || rest.starts_with("json/") {
        return None;
    }
    Some(format!("{ROOT}/{site}/json/{rest}"))
}

/// `sitetwin/v1/<site>/analytics/`: the prefix of every analytics key; analytics answers a `get` on
/// `<prefix>**` (or any key under it) with the newest message of each matching key.
pub fn analytics_prefix(site: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    Ok(format!("{ROOT}/{site}/analytics/"))
}

/// `sitetwin/v1/<site>/hub/map/<group>/*`: every tile of one layer group (`elevation`, `surface`,
/// `detail`; see [`crate::msg::MapGroup`]).
pub fn hub_map_group(site: &str, group: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("layer", group)?;
    Ok(format!("{ROOT}/{site}/hub/map/{group}/*"))
}

/// `sitetwin/v1/<site>/hub/map/<group>/probe`: never put on; the hub declares a publisher on it to learn
/// whether anyone subscribes to a group's tiles (`hub/map/<group>/*` matches it) before it has a tile's
/// own subscribers.
pub fn hub_map_probe(site: &str, group: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("layer", group)?;
    Ok(format!("{ROOT}/{site}/hub/map/{group}/probe"))
}

/// `sitetwin/v1/<site>/hub/map/*/*`: every tile of every layer.
pub fn hub_map_all(site: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    Ok(format!("{ROOT}/{site}/hub/map/*/*"))
}

/// `sitetwin/v1/<site>/hub/map/query`: the hub's queryable answering a [`crate::msg::MapQuery`] with a
/// [`crate::msg::MapQueryReply`] (or an error reply).
pub fn hub_map_query(site: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    Ok(format!("{ROOT}/{site}/hub/map/query"))
}

/// `sitetwin/v1/<site>/hub/cloud/<source>`: `<source>`'s registered, voxel-filtered clouds in the site frame
/// (`CloudFrame` with `frame_id` "site"). The source `health` is refused: its key would match
/// [`health_all`].
pub fn hub_site_cloud(site: &str, source: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("source", source)?;
    if source == "health" {
        return Err(KeyError::Reserved {
            what: "source",
            name: source.to_string(),
        });
    }
    Ok(format!("{ROOT}/{site}/hub/cloud/{source}"))
}

/// `sitetwin/v1/<site>/hub/cloud/*`: every source's site-frame clouds.
pub fn hub_site_cloud_all(site: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    Ok(format!("{ROOT}/{site}/hub/cloud/*"))
}

/// `sitetwin/v1/<site>/hub/ack/<source>`: the hub's [`crate::msg::FrameAck`]s for one edge's clouds.
pub fn hub_ack(site: &str, source: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("source", source)?;
    Ok(format!("{ROOT}/{site}/hub/ack/{source}"))
}

/// `sitetwin/v1/<site>/<service>/health` for the site services (`hub`, `analytics`).
pub fn service_health(site: &str, service: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("service", service)?;
    Ok(format!("{ROOT}/{site}/{service}/health"))
}

/// `sitetwin/v1/<site>/**/health`: health of every service and edge of a site.
pub fn health_all(site: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    Ok(format!("{ROOT}/{site}/**/health"))
}

/// `sitetwin/v1/<site>/analytics/<kind>/<subject>`.
pub fn analytics(site: &str, kind: &str, subject: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("kind", kind)?;
    check_name("subject", subject)?;
    Ok(format!("{ROOT}/{site}/analytics/{kind}/{subject}"))
}

/// `sitetwin/v1/<site>/analytics/grading/<design>/<machine>`: a design's `GradingSample` per machine.
pub fn grading(site: &str, design: &str, machine: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("design", design)?;
    check_name("machine", machine)?;
    Ok(format!(
        "{ROOT}/{site}/analytics/grading/{design}/{machine}"
    ))
}

/// `sitetwin/v1/<site>/analytics/grading_status/<design>`: a design's `GradingStatusGrid`.
pub fn grading_status(site: &str, design: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("design", design)?;
    Ok(format!("{ROOT}/{site}/analytics/grading_status/{design}"))
}

/// `sitetwin/v1/<site>/analytics/grading/**`: every design's samples.
pub fn grading_all(site: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    Ok(format!("{ROOT}/{site}/analytics/grading/**"))
}

/// `sitetwin/v1/<site>/analytics/columns/<column>`: a column's `ColumnProgress` after each scan epoch.
pub fn column(site: &str, column: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("column", column)?;
    Ok(format!("{ROOT}/{site}/analytics/columns/{column}"))
}

/// `sitetwin/v1/<site>/analytics/columns/*`: every column's progress.
pub fn columns_all(site: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    Ok(format!("{ROOT}/{site}/analytics/columns/*"))
}

/// A key chunk for an id that may hold anything (an IFC Name like `Stütze 'B'`, a GlobalId with `$`):
/// every byte outside `[A-Za-z0-9_.-]` becomes `_`, cut to 64 bytes; empty becomes `_`.
pub fn chunk_for(id: &str) -> String {
    let mut out: String = id
        .chars()
        .map(|c| match c {
            'A'..='Z' | 'a'..='z' | '0'..='9' | '_' | '-' | '.' => c,
            _ => '_',
        })
        .take(64)
        .collect();
    if out.is_empty() {
        out.push('_');
    }
    out
}

/// What a loading key carries, under `sitetwin/v1/<site>/analytics/loading/<topic>/<subject>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadingTopic {
    /// `ExcavationPoint`, per machine.
    ExcavationPoint,
    /// `LoadingPoint`, per truck.
    LoadingPoint,
    /// `TruckState`, per truck.
    Truck,
    /// `LoadVolume`, per truck.
    Volume,
    /// `LoadingEvent` of kind `TruckCompleted`, once per load, per truck.
    Complete,
    /// Every `LoadingEvent`, per truck.
    Events,
}

impl LoadingTopic {
    /// The key chunk.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::ExcavationPoint => "excavation_point",
            Self::LoadingPoint => "loading_point",
            Self::Truck => "truck",
            Self::Volume => "volume",
            Self::Complete => "complete",
            Self::Events => "events",
        }
    }
}

/// `sitetwin/v1/<site>/analytics/loading/<topic>/<subject>`: the machine (excavation point) or truck id.
pub fn loading(site: &str, topic: LoadingTopic, subject: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    check_name("subject", subject)?;
    Ok(format!(
        "{ROOT}/{site}/analytics/loading/{}/{subject}",
        topic.as_str()
    ))
}

/// `sitetwin/v1/<site>/analytics/loading/**`: everything a task manager needs from the loading analysis.
pub fn loading_all(site: &str) -> Result<String, KeyError> {
    check_name("site", site)?;
    Ok(format!("{ROOT}/{site}/analytics/loading/**"))
}

/// What a received key names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ParsedKey {
    /// An edge topic.
    Edge {
        /// Site name.
        site: String,
        /// Source name.
        source: String,
        /// Topic.
        topic: EdgeTopic,
    },
    /// A map tile.
    MapTile {
        /// Site name.
        site: String,
        /// Layer group.
        layer: String,
        /// Tile index.
        tile: TileKey,
    },
    /// The hub's map queryable.
    MapQuery {
        /// Site name.
        site: String,
    },
    /// One source's site-frame clouds from the hub.
    SiteCloud {
        /// Site name.
        site: String,
        /// Source of the cloud.
        source: String,
    },
    /// The hub's acknowledgements for one source.
    HubAck {
        /// Site name.
        site: String,
        /// Source acknowledged.
        source: String,
    },
    /// A site service's health.
    ServiceHealth {
        /// Site name.
        site: String,
        /// Service name.
        service: String,
    },
}

/// Parses a concrete key (no wildcards) published by sitetwin.
pub fn parse(key: &str) -> Result<ParsedKey, KeyError> {
    let unknown = || KeyError::Unknown(key.to_string());
    let rest = key
        .strip_prefix(ROOT)
        .and_then(|r| r.strip_prefix('/'))
        .ok_or_else(unknown)?;
    let chunks: Vec<&str> = rest.split('/').collect();
    let parsed = match chunks.as_slice() {
        [site, "edge", source, topic] => ParsedKey::Edge {
            site: site.to_string(),
            source: source.to_string(),
            topic: EdgeTopic::parse(topic).ok_or_else(unknown)?,
        },
        [site, "hub", "map", layer, tile] => {
            let (ix, iy) = tile.split_once('_').ok_or_else(unknown)?;
            ParsedKey::MapTile {
                site: site.to_string(),
                layer: layer.to_string(),
                tile: TileKey {
                    ix: ix.parse().map_err(|_| unknown())?,
                    iy: iy.parse().map_err(|_| unknown())?,
                },
            }
        }
        [site, "hub", "map", "query"] => ParsedKey::MapQuery {
            site: site.to_string(),
        },
        [site, "hub", "cloud", source] => ParsedKey::SiteCloud {
            site: site.to_string(),
            source: source.to_string(),
        },
        [site, "hub", "ack", source] => ParsedKey::HubAck {
            site: site.to_string(),
            source: source.to_string(),
        },
        [site, service, "health"] => ParsedKey::ServiceHealth {
            site: site.to_string(),
            service: service.to_string(),
        },
        _ => return Err(unknown()),
    };
    Ok(parsed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip_through_parse() {
        let k = edge("site-a", "ex_1", EdgeTopic::Cloud).unwrap_or_default();
        assert_eq!(k, "sitetwin/v1/site-a/edge/ex_1/cloud");
        assert_eq!(
            parse(&k),
            Ok(ParsedKey::Edge {
                site: "site-a".into(),
                source: "ex_1".into(),
                topic: EdgeTopic::Cloud
            })
        );
        let t = hub_map_tile("s", "elevation", TileKey { ix: -3, iy: 12 }).unwrap_or_default();
        assert_eq!(t, "sitetwin/v1/s/hub/map/elevation/-3_12");
        assert!(matches!(
            parse(&t),
            Ok(ParsedKey::MapTile {
                tile: TileKey { ix: -3, iy: 12 },
                ..
            })
        ));
        let a = hub_ack("s", "ex_1").unwrap_or_default();
        assert_eq!(a, "sitetwin/v1/s/hub/ack/ex_1");
        assert_eq!(
            parse(&a),
            Ok(ParsedKey::HubAck {
                site: "s".into(),
                source: "ex_1".into()
            })
        );
        assert!(matches!(
            parse("sitetwin/v1/s/hub/health"),
            Ok(ParsedKey::ServiceHealth { .. })
        ));
        let q = hub_map_query("s").unwrap_or_default();
        assert_eq!(q, "sitetwin/v1/s/hub/map/query");
        assert_eq!(parse(&q), Ok(ParsedKey::MapQuery { site: "s".into() }));
        let c = hub_site_cloud("s", "ex_1").unwrap_or_default();
        assert_eq!(c, "sitetwin/v1/s/hub/cloud/ex_1");
        assert_eq!(
            parse(&c),
            Ok(ParsedKey::SiteCloud {
                site: "s".into(),
                source: "ex_1".into()
            })
        );
        assert_eq!(
            hub_site_cloud_all("s").unwrap_or_default(),
            "sitetwin/v1/s/hub/cloud/*"
        );
    }

    #[test]
    fn column_keys_and_chunks_for_any_id() {
        assert_eq!(
            column("s", "CA1").unwrap_or_default(),
            "sitetwin/v1/s/analytics/columns/CA1"
        );
        assert_eq!(chunk_for("Stütze 'B'"), "St_tze__B_");
        assert_eq!(
            chunk_for("2O2Fr$t4X7Zf8NOew3FLOH"),
            "2O2Fr_t4X7Zf8NOew3FLOH"
        );
        assert_eq!(chunk_for(""), "_");
        assert!(column("s", &chunk_for(&"é".repeat(80))).is_ok());
        assert!(column("s", "a/b").is_err());
    }

    #[test]
    fn loading_keys_sit_under_analytics_loading_and_match_its_wildcard() {
        let k = loading("s", LoadingTopic::Volume, "truck1").unwrap_or_default();
        assert_eq!(k, "sitetwin/v1/s/analytics/loading/volume/truck1");
        let e = loading("s", LoadingTopic::ExcavationPoint, "ex1").unwrap_or_default();
        assert_eq!(e, "sitetwin/v1/s/analytics/loading/excavation_point/ex1");
        assert_eq!(
            loading_all("s").unwrap_or_default(),
            "sitetwin/v1/s/analytics/loading/**"
        );
        assert!(loading("s", LoadingTopic::Truck, "a/b").is_err());
    }

    #[test]
    fn a_site_cloud_of_a_source_named_health_is_refused() {
        assert!(matches!(
            hub_site_cloud("s", "health"),
            Err(KeyError::Reserved { .. })
        ));
    }

    #[test]
    fn names_that_would_change_the_key_shape_are_rejected() {
        for bad in ["", "a/b", "*", "**", "a$b", "x?", &"n".repeat(65)] {
            assert!(edge(bad, "src", EdgeTopic::Pose).is_err(), "{bad:?}");
            assert!(edge("site", bad, EdgeTopic::Pose).is_err(), "{bad:?}");
        }
        assert!(parse("other/v1/s/edge/x/cloud").is_err());
        assert!(parse("sitetwin/v1/s/edge/x/sound").is_err());
        assert!(parse("sitetwin/v1/s/hub/map/e/1-2").is_err());
    }
}
