//! rmw_zenoh's data key expressions, a foreign format: the only place in sitetwin that builds or
//! parses them (our own keys live in `sitetwin_proto::keys`).
//!
//! `<domain_id>/<topic>/<type>/<type_hash>`, as `TopicInfo::TopicInfo` in rmw_zenoh's
//! `rmw_zenoh_cpp/src/detail/liveliness_utils.cpp` builds it:
//! - `<topic>`: the fully qualified topic name with its leading (and a trailing) slash stripped;
//!   inner slashes are kept, so a namespaced topic spans several chunks (`0/robot/points/…`).
//!   Only the liveliness tokens (`@ros2_lv/…`) mangle `/` into `%`; data keys do not.
//! - `<type>`: the DDS-style type name, `sensor_msgs::msg::dds_::PointCloud2_`.
//! - `<type_hash>`: `RIHS01_<64 hex>` on Jazzy and later; `TypeHashNotSupported` on Humble,
//!   which has no type hashes.

/// What a Humble publisher writes in place of the type hash.
pub const HASH_NOT_SUPPORTED: &str = "TypeHashNotSupported";

/// The parts of one data key expression.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicKey {
    /// The ROS domain.
    pub domain_id: u32,
    /// The topic with its leading slash (`/tf`, `/robot/points`).
    pub topic: String,
    /// The ROS type name (`sensor_msgs/msg/PointCloud2`).
    pub ros_type: String,
    /// `RIHS01_…` or [`HASH_NOT_SUPPORTED`].
    pub type_hash: String,
}

/// `pkg/msg/Type` → `pkg::msg::dds_::Type_`.
pub fn dds_type_name(ros_type: &str) -> String {
    match ros_type.rsplit_once('/') {
        Some((package, name)) => format!("{}::dds_::{name}_", package.replace('/', "::")),
        None => ros_type.to_owned(),
    }
}

/// `pkg::msg::dds_::Type_` → `pkg/msg/Type`; `None` for a name not of that form.
pub fn ros_type_name(dds_type: &str) -> Option<String> {
    let (package, name) = dds_type.split_once("::dds_::")?;
    let name = name.strip_suffix('_')?;
    (!package.is_empty() && !name.is_empty())
        .then(|| format!("{}/{name}", package.replace("::", "/")))
}

/// The topic as rmw_zenoh puts it in a key: leading and trailing slashes stripped.
fn key_topic(topic: &str) -> &str {
    let topic = topic.strip_prefix('/').unwrap_or(topic);
    topic.strip_suffix('/').unwrap_or(topic)
}

/// The key a publisher of `ros_type` on `topic` writes to.
pub fn topic_key(domain_id: u32, topic: &str, ros_type: &str, type_hash: &str) -> String {
    format!(
        "{domain_id}/{}/{}/{type_hash}",
        key_topic(topic),
        dds_type_name(ros_type)
    )
}

/// The key expression matching every publisher on `topic`: any type (a pose topic may carry
/// `PoseStamped` or `Odometry`) and any hash (Humble's and Jazzy's alike).
pub fn subscription_key(domain_id: u32, topic: &str) -> String {
    format!("{domain_id}/{}/*/*", key_topic(topic))
}

/// The key expression a late joiner queries for the samples rmw_zenoh's transient-local
/// publishers keep: zenoh-ext's `AdvancedPublisher` cache answers on
/// `<topic key>/@adv/pub/<zid>/<eid>/<meta>`, and its `AdvancedSubscriber` asks
/// `<subscription key>/@adv/**` (`zenoh-ext/src/advanced_cache.rs`, `advanced_subscriber.rs`).
pub fn cache_query_key(domain_id: u32, topic: &str) -> String {
    format!("{}/@adv/**", subscription_key(domain_id, topic))
}

/// Splits a data key; `None` when it is not of rmw_zenoh's form.
pub fn parse_key(key: &str) -> Option<TopicKey> {
    let (domain, rest) = key.split_once('/')?;
    let (rest, type_hash) = rest.rsplit_once('/')?;
    let (topic, dds_type) = rest.rsplit_once('/')?;
    if topic.is_empty() || type_hash.is_empty() {
        return None;
    }
    Some(TopicKey {
        domain_id: domain.parse().ok()?,
        topic: format!("/{topic}"),
        ros_type: ros_type_name(dds_type)?,
        type_hash: type_hash.to_owned(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_written_as_rmw_zenoh_writes_them() {
        assert_eq!(
            topic_key(0, "/chatter", "std_msgs/msg/String", HASH_NOT_SUPPORTED),
            "0/chatter/std_msgs::msg::dds_::String_/TypeHashNotSupported"
        );
        let hash = format!("RIHS01_{}", "ab".repeat(32));
        let key = topic_key(7, "/robot/points/", "sensor_msgs/msg/PointCloud2", &hash);
        assert_eq!(
            key,
            format!("7/robot/points/sensor_msgs::msg::dds_::PointCloud2_/{hash}")
        );
        assert_eq!(
            parse_key(&key),
            Some(TopicKey {
                domain_id: 7,
                topic: "/robot/points".into(),
                ros_type: "sensor_msgs/msg/PointCloud2".into(),
                type_hash: hash,
            })
        );
        assert_eq!(subscription_key(0, "/tf_static"), "0/tf_static/*/*");
        assert_eq!(cache_query_key(0, "/tf_static"), "0/tf_static/*/*/@adv/**");
    }

    #[test]
    fn foreign_keys_are_refused() {
        assert_eq!(parse_key("@ros2_lv/0"), None);
        assert_eq!(parse_key("0/points"), None);
        assert_eq!(parse_key("x/points/sensor_msgs::msg::dds_::Imu_/h"), None);
        assert_eq!(ros_type_name("sensor_msgs/msg/Imu"), None);
    }
}
