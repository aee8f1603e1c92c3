//! What the map costs the wire, for the demo's and the replay's summaries: the hub's map-update traffic per
//! layer group (`hub/map/<group>/*`, put only while subscribed).

use sitetwin_fusion_hub::GroupTraffic;
use sitetwin_proto::msg::MapGroup;

/// `{"elevation": {"bytes", "messages", "cells", "skipped"}, ...}`.
pub fn by_group_json(traffic: &[GroupTraffic; 4]) -> serde_json::Value {
    MapGroup::ALL
        .into_iter()
        .zip(traffic)
        .map(|(g, t)| {
            let v = serde_json::json!({
                "bytes": t.bytes,
                "messages": t.messages,
                "cells": t.cells,
                "skipped": t.skipped,
            });
            (g.name().to_string(), v)
        })
        .collect::<serde_json::Map<_, _>>()
        .into()
}

/// `surface 1.2 MB in 300 messages, ...` for the groups that went out.
pub fn by_group_text(traffic: &[GroupTraffic; 4]) -> String {
    let parts: Vec<String> = MapGroup::ALL
        .into_iter()
        .zip(traffic)
        .filter(|(_, t)| t.messages > 0)
        .map(|(g, t)| {
            format!(
                "{} {:.2} MB in {} messages",
                g.name(),
                t.bytes as f64 / 1e6,
                t.messages
            )
        })
        .collect();
    match parts.is_empty() {
        true => "no subscriber".into(),
        false => parts.join(", "),
    }
}
