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

#[cfg(test)]
mod tests {
    use super::*;
    use sitetwin_analytics::AnalyticsConfig;
    use sitetwin_edge_agent::EdgeConfig;
    use sitetwin_fusion_hub::HubConfig;

    fn deploy(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../deploy")
            .join(name)
    }

    #[test]
    fn deploy_examples_parse_and_state_the_defaults() -> anyhow::Result<()> {
        assert_eq!(
            load::<EdgeConfig>(Some(&deploy("edge.toml")))?,
            EdgeConfig::default()
        );
        assert_eq!(
            load::<HubConfig>(Some(&deploy("hub.toml")))?,
            HubConfig::default()
        );
        assert_eq!(
            load::<AnalyticsConfig>(Some(&deploy("analytics.toml")))?,
            AnalyticsConfig::default()
        );
        assert_eq!(load::<EdgeConfig>(None)?, EdgeConfig::default());
        Ok(())
    }

    #[test]
    fn a_partial_table_keeps_the_other_defaults() -> anyhow::Result<()> {
        // Regression: `[grid]` with only cell_size_m was rejected for the missing tile_cells.
        let hub: HubConfig = toml::from_str("[grid]\ncell_size_m = 0.1\n")?;
        assert_eq!(
            (hub.grid.cell_size_m, hub.grid.tile_cells),
            (0.1, HubConfig::default().grid.tile_cells)
        );
        let hub: HubConfig = toml::from_str("[fusion.noise]\nangular_sigma_rad = 0.002\n")?;
        assert_eq!(hub.fusion.noise.angular_sigma_rad, 0.002);
        assert_eq!(
            hub.fusion.gate_sigma,
            HubConfig::default().fusion.gate_sigma
        );
        let edge: EdgeConfig =
            toml::from_str("[sim.lidar]\nrange_noise_m = 0.01\n[zenoh]\nmode = \"peer\"\n")?;
        assert_eq!(
            edge.sim.lidar.h_fov_deg,
            EdgeConfig::default().sim.lidar.h_fov_deg
        );
        assert_eq!(edge.zenoh.connect, EdgeConfig::default().zenoh.connect);
        Ok(())
    }

    #[test]
    fn every_security_profile_file_is_a_valid_zenoh_config_of_its_mode() -> anyhow::Result<()> {
        let mut seen = 0;
        for profile in ["dev", "site", "hardened"] {
            for entry in std::fs::read_dir(deploy("security").join(profile))? {
                let path = entry?.path();
                if path.extension().and_then(|e| e.to_str()) != Some("json5") {
                    continue;
                }
                let cfg = zenoh::Config::from_file(&path)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                let mode = cfg.get_json("mode").map_err(|e| anyhow::anyhow!("{e}"))?;
                let router = path.file_name().is_some_and(|n| n == "router.json5");
                let want = if router { "\"router\"" } else { "\"client\"" };
                assert_eq!(mode, want, "{}", path.display());
                seen += 1;
            }
        }
        assert_eq!(
            seen,
            1 + 5 + 6,
            "router and client files of dev, site, hardened"
        );
        Ok(())
    }

    #[test]
    fn unknown_keys_are_rejected_with_the_file_name() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("typo.toml");
        std::fs::write(&path, "site = \"a\"\nsorce = \"b\"\n")?;
        let err = load::<EdgeConfig>(Some(&path)).expect_err("typo must be rejected");
        let text = format!("{err:#}");
        assert!(
            text.contains("typo.toml") && text.contains("sorce"),
            "{text}"
        );
        Ok(())
    }
}
