//! CRS text and linear units from the LAS projection VLRs (WKT and GeoTIFF keys).

/// The CRS text and best-effort linear units named by `header`'s VLRs and EVLRs.
pub(super) fn crs_and_units(header: &::las::Header) -> (Option<String>, Option<String>) {
    let wkt = header
        .all_vlrs()
        .find(|v| v.user_id == "LASF_Projection" && v.record_id == 2112);
    let wkt = wkt.map(|v| {
        String::from_utf8_lossy(&v.data)
            .trim_end_matches(['\0', ' ', '\n'])
            .to_string()
    });
    let keys = header
        .all_vlrs()
        .find(|v| v.user_id == "LASF_Projection" && v.record_id == 34735)
        .map(|v| geo_keys(&v.data));
    let crs = wkt.clone().or_else(|| keys.as_ref().map(|k| summarize(k)));
    let units = wkt.as_deref().and_then(wkt_units).or_else(|| {
        let code = keys.as_ref()?.iter().find(|k| k.0 == 3076)?.1;
        Some(units_of_epsg(code).map_or_else(|| format!("EPSG unit {code}"), str::to_string))
    });
    (crs, units)
}

/// The EPSG code `header`'s VLRs name: a GeoTIFF ProjectedCSTypeGeoKey (3072, not user-defined), else the
/// last `AUTHORITY["EPSG","…"]` of the WKT (in WKT 1 the outermost CRS's own comes last).
pub(super) fn epsg_of(header: &::las::Header) -> Option<u32> {
    let keyed = header
        .all_vlrs()
        .find(|v| v.user_id == "LASF_Projection" && v.record_id == 34735)
        .and_then(|v| {
            geo_keys(&v.data)
                .into_iter()
                .find(|k| k.0 == 3072 && k.1 != 32767)
        })
        .map(|k| u32::from(k.1));
    keyed.or_else(|| {
        let wkt = header
            .all_vlrs()
            .find(|v| v.user_id == "LASF_Projection" && v.record_id == 2112)?;
        wkt_epsg(&String::from_utf8_lossy(&wkt.data))
    })
}

/// The last `AUTHORITY["EPSG","…"]` (or WKT 2's `ID["EPSG",…]`) code in `wkt`.
fn wkt_epsg(wkt: &str) -> Option<u32> {
    let at = wkt
        .rfind("AUTHORITY[\"EPSG\"")
        .or_else(|| wkt.rfind("ID[\"EPSG\""))?;
    let rest = &wkt[at..];
    let digits: String = rest
        .split(',')
        .nth(1)?
        .chars()
        .filter(char::is_ascii_digit)
        .collect();
    digits.parse().ok()
}

/// GeoTIFF GeoKeyDirectory entries `(key id, value)` stored inline (TIFF tag location 0).
fn geo_keys(data: &[u8]) -> Vec<(u16, u16)> {
    let words: Vec<u16> = data
        .chunks_exact(2)
        .map(|b| u16::from_le_bytes([b[0], b[1]]))
        .collect();
    let count = words.get(3).map_or(0, |&n| usize::from(n));
    words
        .get(4..)
        .unwrap_or_default()
        .chunks_exact(4)
        .take(count)
        .filter(|e| e[1] == 0)
        .map(|e| (e[0], e[3]))
        .collect()
}

fn summarize(keys: &[(u16, u16)]) -> String {
    let mut s = format!("GeoTIFF keys present: {} inline keys", keys.len());
    for (id, name) in [
        (3072, "ProjectedCSTypeGeoKey"),
        (2048, "GeographicTypeGeoKey"),
    ] {
        if let Some((_, code)) = keys.iter().find(|k| k.0 == id && k.1 != 32767) {
            s.push_str(&format!(", {name} EPSG:{code}"));
        }
    }
    s
}

fn units_of_epsg(code: u16) -> Option<&'static str> {
    match code {
        9001 => Some("metres"),
        9002 => Some("international feet"),
        9003 => Some("US survey feet"),
        _ => None,
    }
}

/// Best-effort linear unit of a WKT CRS: the last `UNIT["name", factor ...]` that is not angular.
fn wkt_units(wkt: &str) -> Option<String> {
    let unit = wkt
        .match_indices("UNIT[")
        .filter_map(|(i, _)| {
            let mut parts = wkt[i + 5..].splitn(3, [',', ']']);
            let name = parts.next()?.trim().trim_matches('"').to_string();
            let factor = parts.next()?.trim().parse::<f64>().ok();
            Some((name, factor))
        })
        .filter(|(name, _)| {
            let n = name.to_ascii_lowercase();
            !(n.contains("degree")
                || n.contains("radian")
                || n.contains("grad")
                || n.contains("arc"))
        })
        .last()?;
    let n = unit.0.to_ascii_lowercase();
    let near = |f: f64| unit.1.is_some_and(|u| (u - f).abs() < 1e-9);
    Some(
        if n.contains("us") && n.contains("f") || near(1200.0 / 3937.0) {
            "US survey feet".to_string()
        } else if n.contains("foot") || n.contains("feet") || near(0.3048) {
            "international feet".to_string()
        } else if n.starts_with("met") || near(1.0) {
            "metres".to_string()
        } else {
            unit.0
        },
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::{read_cloud_bytes, Format};

    #[test]
    fn geotiff_keys_without_wkt_are_summarised() {
        let mut builder = ::las::Builder::from((1, 2));
        let keys: [u16; 12] = [1, 1, 0, 2, 3072, 0, 1, 2992, 3076, 0, 1, 9002];
        builder.vlrs.push(::las::Vlr {
            user_id: "LASF_Projection".into(),
            record_id: 34735,
            description: "GeoKeyDirectoryTag".into(),
            data: keys.iter().flat_map(|k| k.to_le_bytes()).collect(),
        });
        let mut writer = ::las::Writer::new(
            std::io::Cursor::new(Vec::new()),
            builder.into_header().unwrap(),
        )
        .unwrap();
        let point = ::las::Point {
            x: 1000.25,
            y: 2000.5,
            z: 3.0,
            intensity: 7,
            ..Default::default()
        };
        writer.write_point(point).unwrap();
        let bytes = writer.into_inner().unwrap().into_inner();
        let l = read_cloud_bytes(&bytes, Format::Las).unwrap();
        assert_eq!(
            l.crs.as_deref(),
            Some("GeoTIFF keys present: 2 inline keys, ProjectedCSTypeGeoKey EPSG:2992")
        );
        assert_eq!(l.units.as_deref(), Some("international feet"));
        assert_eq!(
            (l.origin, l.cloud.xyz.clone()),
            ([1000.0, 2000.0, 3.0], vec![[0.25, 0.5, 0.0]])
        );
        assert_eq!(l.cloud.intensity, Some(vec![7.0]));
    }

    #[test]
    fn wkt_unit_names_are_recognised() {
        let us = r#"PROJCS["x",GEOGCS["y",UNIT["degree",0.0174]],UNIT["US survey foot",0.3048006096012192]]"#;
        assert_eq!(wkt_units(us).as_deref(), Some("US survey feet"));
        let m = r#"PROJCS["UTM 10N",GEOGCS["WGS 84",UNIT["degree",0.0174]],UNIT["metre",1,AUTHORITY["EPSG","9001"]]]"#;
        assert_eq!(wkt_units(m).as_deref(), Some("metres"));
        assert_eq!(
            wkt_units(r#"PROJCRS["a",LENGTHUNIT["foot",0.3048]]"#).as_deref(),
            Some("international feet")
        );
        assert_eq!(wkt_units(r#"GEOGCS["WGS 84",UNIT["degree",0.0174]]"#), None);
    }
}
