//! `sitetwin_client._native`: what a Python client of a site cannot do without this repository's code — decode a
//! cloud payload (the codecs of `sitetwin-proto`), decode and apply the hub's compact map updates, build the
//! site's keys — as numpy arrays. The `sitetwin` package (python/sitetwin_client/) re-exports it and wraps the
//! Zenoh subscriptions (`sitetwin_client.Site`).
//!
//! Every decoder takes the bytes of one Zenoh sample and raises `sitetwin_client.DecodeError` (a `ValueError`)
//! naming what is wrong, never crashing the interpreter.

mod cloud;
mod map;

use pyo3::prelude::*;

pyo3::create_exception!(
    sitetwin_client,
    DecodeError,
    pyo3::exceptions::PyValueError,
    "Bytes that are not a valid sitetwin message of the expected kind."
);

/// A decoding failure as a Python `DecodeError` carrying the message.
pub(crate) fn decode_error(e: impl std::fmt::Display) -> PyErr {
    DecodeError::new_err(e.to_string())
}

/// A key builder's refusal (a name with `/` or a wildcard) as a `ValueError`.
fn key_error(e: sitetwin_proto::keys::KeyError) -> PyErr {
    pyo3::exceptions::PyValueError::new_err(e.to_string())
}

/// `sitetwin/v1/<site>/edge/*/cloud`: every edge's clouds, sensor frame (`CloudFrame`).
#[pyfunction]
fn key_edge_clouds(site: &str) -> PyResult<String> {
    use sitetwin_proto::keys::{edge_all, EdgeTopic};
    edge_all(site, EdgeTopic::Cloud).map_err(key_error)
}

/// `sitetwin/v1/<site>/hub/cloud/*`: the hub's registered clouds, site frame (`CloudFrame`); the hub
/// puts them only while someone subscribes.
#[pyfunction]
fn key_site_clouds(site: &str) -> PyResult<String> {
    sitetwin_proto::keys::hub_site_cloud_all(site).map_err(key_error)
}

/// `sitetwin/v1/<site>/hub/map/<group>/*`: the map updates of one layer group (`elevation`, `surface`,
/// `detail`, `overview`).
#[pyfunction]
fn key_map_group(site: &str, group: &str) -> PyResult<String> {
    if sitetwin_proto::msg::MapGroup::parse(group).is_none() {
        let groups = sitetwin_proto::msg::MapGroup::ALL
            .map(|g| g.name())
            .join(", ");
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "no map group {group:?}; the groups are {groups}"
        )));
    }
    sitetwin_proto::keys::hub_map_group(site, group).map_err(key_error)
}

/// The tile layers a map group's updates carry (`surface`: `height_m`, `variance_m2`, `count`,
/// `last_update_ns`).
#[pyfunction]
fn map_group_layers(group: &str) -> PyResult<Vec<&'static str>> {
    sitetwin_proto::msg::MapGroup::parse(group)
        .map(|g| g.layers().to_vec())
        .ok_or_else(|| no_group(group))
}

fn no_group(group: &str) -> PyErr {
    let groups = sitetwin_proto::msg::MapGroup::ALL
        .map(|g| g.name())
        .join(", ");
    pyo3::exceptions::PyValueError::new_err(format!(
        "no map group {group:?}; the groups are {groups}"
    ))
}

/// `sitetwin/v1/<site>/hub/map/query`: the hub's region queryable (`encode_map_query`).
#[pyfunction]
fn key_map_query(site: &str) -> PyResult<String> {
    sitetwin_proto::keys::hub_map_query(site).map_err(key_error)
}

/// `sitetwin/v1/<site>/analytics/**`: every analytics key (a `get` answers the newest of each).
#[pyfunction]
fn key_analytics(site: &str) -> PyResult<String> {
    sitetwin_proto::keys::analytics_prefix(site)
        .map(|p| format!("{p}**"))
        .map_err(key_error)
}

/// The message `name` (`GradingSample`, `LoadVolume`, … as in the .proto files) in `data`, as proto3's
/// canonical JSON text (field names as in the schema, 64-bit integers as strings).
#[pyfunction]
fn message_json(name: &str, data: &[u8]) -> PyResult<String> {
    let json = sitetwin_proto::json::to_json(name, data).map_err(decode_error)?;
    String::from_utf8(json).map_err(decode_error)
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SCHEMA_MAJOR", sitetwin_proto::SCHEMA_MAJOR)?;
    m.add("SCHEMA_MINOR", sitetwin_proto::SCHEMA_MINOR)?;
    m.add("DecodeError", m.py().get_type::<DecodeError>())?;
    m.add_class::<cloud::CloudFrame>()?;
    m.add_function(wrap_pyfunction!(cloud::decode_cloud_frame, m)?)?;
    m.add_function(wrap_pyfunction!(cloud::encode_cloud_frame, m)?)?;
    m.add_class::<map::MapTile>()?;
    m.add_class::<map::MapReplica>()?;
    m.add_function(wrap_pyfunction!(map::decode_map_tile, m)?)?;
    m.add_function(wrap_pyfunction!(map::decode_map_query_reply, m)?)?;
    m.add_function(wrap_pyfunction!(map::encode_map_query, m)?)?;
    for f in [
        wrap_pyfunction!(key_edge_clouds, m)?,
        wrap_pyfunction!(key_site_clouds, m)?,
        wrap_pyfunction!(key_map_group, m)?,
        wrap_pyfunction!(key_map_query, m)?,
        wrap_pyfunction!(key_analytics, m)?,
        wrap_pyfunction!(map_group_layers, m)?,
        wrap_pyfunction!(message_json, m)?,
    ] {
        m.add_function(f)?;
    }
    Ok(())
}
