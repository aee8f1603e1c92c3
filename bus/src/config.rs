//! The `[zenoh]` section of service configs.

use crate::BusError;
use std::path::PathBuf;

/// Zenoh node role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Connects to routers only (the default for services).
    #[default]
    Client,
    /// Talks to peers directly.
    Peer,
    /// Routes for others.
    Router,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Mode::Client => "client",
            Mode::Peer => "peer",
            Mode::Router => "router",
        }
    }
}

/// How a service joins the Zenoh network. Defaults: client of a router on `tcp/127.0.0.1:7447`,
/// multicast scouting off.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohConfig {
    /// Node role.
    pub mode: Mode,
    /// Endpoints to connect to, e.g. `tcp/10.0.0.2:7447`.
    pub connect: Vec<String>,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// Multicast scouting (off by default: sites are explicit about their links).
    pub multicast_scouting: bool,
    /// A full Zenoh JSON5 configuration to start from (TLS, ACLs, ...); the fields above override it.
    pub config_file: Option<PathBuf>,
}

/// Default router endpoint.
pub const DEFAULT_ROUTER: &str = "tcp/127.0.0.1:7447";

impl Default for ZenohConfig {
    fn default() -> Self {
        Self {
            mode: Mode::Client,
            connect: vec![DEFAULT_ROUTER.to_string()],
            listen: Vec::new(),
            multicast_scouting: false,
            config_file: None,
        }
    }
}

impl ZenohConfig {
    /// A client of the router at `endpoint`.
    pub fn client_of(endpoint: &str) -> Self {
        Self {
            connect: vec![endpoint.to_string()],
            ..Self::default()
        }
    }

    /// A router listening on `endpoint`.
    pub fn router_on(endpoint: &str) -> Self {
        Self {
            mode: Mode::Router,
            connect: Vec::new(),
            listen: vec![endpoint.to_string()],
            ..Self::default()
        }
    }

    /// Builds the Zenoh configuration.
    pub fn to_zenoh(&self) -> Result<zenoh::Config, BusError> {
        let mut config = match &self.config_file {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| BusError::Config {
                what: path.display().to_string(),
                reason: e.to_string(),
            })?,
            None => zenoh::Config::default(),
        };
        let mut set = |key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| BusError::Config {
                    what: format!("{key} = {value}"),
                    reason: e.to_string(),
                })
        };
        set("mode", json_string(self.mode.as_str()))?;
        set(
            "scouting/multicast/enabled",
            self.multicast_scouting.to_string(),
        )?;
        if !self.connect.is_empty() || self.config_file.is_none() {
            set("connect/endpoints", json_list(&self.connect))?;
        }
        if !self.listen.is_empty() || self.config_file.is_none() {
            set("listen/endpoints", json_list(&self.listen))?;
        }
        // Block congestion control must backpressure, not drop: zenoh closes a transport (losing what is
        // queued) when a blocking message waits 5 s for a batch, which a consumer busy with a burst (the
        // hub with seven sources, analytics writing a file) can exceed. Wait a minute instead.
        set(
            "transport/link/tx/queue/congestion_control/block/wait_before_close",
            BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
        )?;
        // Clients keep retrying their router forever instead of failing at start: a site link may come
        // up after the service.
        if self.mode == Mode::Client {
            set("connect/timeout_ms", "-1".to_string())?;
        }
        Ok(config)
    }

    /// Opens a session.
    pub async fn open(&self) -> Result<zenoh::Session, BusError> {
        let config = self.to_zenoh()?;
        zenoh::open(config)
            .await
            .map_err(|e| BusError::Open(e.to_string()))
    }
}

/// How long a blocked sender waits for its link before zenoh gives the transport up, µs.
pub const BLOCK_WAIT_BEFORE_CLOSE_US: u64 = 60_000_000;

fn json_string(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| json_string(s)).collect();
    format!("[{}]", quoted.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_build_a_client_config() {
        let config = ZenohConfig::default().to_zenoh();
        assert!(config.is_ok(), "{:?}", config.err());
    }

    #[test]
    fn bad_endpoints_are_reported_with_the_setting() {
        let bad = ZenohConfig {
            connect: vec!["not an endpoint".into()],
            ..ZenohConfig::default()
        };
        match bad.to_zenoh() {
            Err(BusError::Config { what, .. }) => {
                assert!(what.contains("connect/endpoints"), "{what}")
            }
            other => panic!("expected a config error, got {other:?}"),
        }
    }
}
