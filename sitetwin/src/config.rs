//! Loading service configs: TOML, strict (`deny_unknown_fields`), defaults when no file is given.

use anyhow::Context;
use serde::de::DeserializeOwned;
use std::path::Path;

/// Reads a TOML config, or returns the defaults when `path` is `None`.
pub fn load<T: DeserializeOwned + Default>(path: Option<&Path>) -> anyhow::Result<T> {
    let Some(path) = path else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading config {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("parsing config {}", path.display()))
}
