//! A [`SurfaceGrid`] as a GeoTIFF 1.0 raster: one Float32 band of heights, NaN where the snapshot has
//! no cell (GDAL's nodata tag says so), rows from north to south, georeferenced in the site frame.
//!
//! Tags beyond baseline TIFF (written with image-rs's `tiff` encoder):
//! - ModelPixelScaleTag (33550): `(cell, cell, 0)`;
//! - ModelTiepointTag (33922): raster `(0, 0)` — the upper-left corner of the upper-left pixel — at
//!   `(west edge, north edge, 0)`;
//! - GeoKeyDirectoryTag (34735) with GeoAsciiParamsTag (34737): a projected model, raster type
//!   PixelIsArea, and either the site's EPSG code (a site with `[site_crs]`: the raster in the grid
//!   itself, shifted back by the site origin, heights orthometric) or a user-defined projected CRS and
//!   projection (the site's local east–north frame, which no EPSG code names) in metres;
//! - GDAL_NODATA (42113): `nan`.

use super::grid::SurfaceGrid;
use anyhow::Context;
use std::io::Cursor;
use tiff::encoder::compression::DeflateLevel;
use tiff::encoder::{colortype, Compression, TiffEncoder};
use tiff::tags::Tag;

/// GeoTIFF key ids and values (GeoTIFF 1.0 spec §6.2–6.3).
mod geokey {
    pub const MODEL_TYPE: u16 = 1024;
    pub const RASTER_TYPE: u16 = 1025;
    pub const CITATION: u16 = 1026;
    pub const PROJECTED_CS_TYPE: u16 = 3072;
    pub const PCS_CITATION: u16 = 3073;
    pub const PROJECTION: u16 = 3074;
    pub const PROJ_LINEAR_UNITS: u16 = 3076;
    pub const MODEL_TYPE_PROJECTED: u16 = 1;
    pub const RASTER_PIXEL_IS_AREA: u16 = 1;
    pub const USER_DEFINED: u16 = 32767;
    pub const LINEAR_METER: u16 = 9001;
    /// Where a key's value is: in the key itself (0) or in GeoAsciiParamsTag.
    pub const IN_KEY: u16 = 0;
    pub const ASCII_PARAMS: u16 = 34737;
}

/// The citation of the site frame, in GeoAsciiParamsTag.
const SITE_FRAME: &str = "sitetwin site frame (local east, north, up; metres)";

/// The GeoKeyDirectoryTag values and the GeoAsciiParamsTag text they point into: the grid of `epsg`,
/// or the site's local frame.
fn geo_keys(epsg: Option<u16>) -> (Vec<u16>, String) {
    use geokey::*;
    let keys: Vec<[u16; 4]>;
    let ascii;
    match epsg {
        Some(code) => {
            let citation = format!("EPSG:{code} (sitetwin site grid)");
            let len = (citation.len() + 1) as u16;
            ascii = format!("{citation}|");
            keys = vec![
                [MODEL_TYPE, IN_KEY, 1, MODEL_TYPE_PROJECTED],
                [RASTER_TYPE, IN_KEY, 1, RASTER_PIXEL_IS_AREA],
                [CITATION, ASCII_PARAMS, len, 0],
                [PROJECTED_CS_TYPE, IN_KEY, 1, code],
            ];
        }
        None => {
            let len = (SITE_FRAME.len() + 1) as u16;
            ascii = format!("{SITE_FRAME}|{SITE_FRAME}|");
            keys = vec![
                [MODEL_TYPE, IN_KEY, 1, MODEL_TYPE_PROJECTED],
                [RASTER_TYPE, IN_KEY, 1, RASTER_PIXEL_IS_AREA],
                [CITATION, ASCII_PARAMS, len, 0],
                [PROJECTED_CS_TYPE, IN_KEY, 1, USER_DEFINED],
                [PCS_CITATION, ASCII_PARAMS, len, len],
                [PROJECTION, IN_KEY, 1, USER_DEFINED],
                [PROJ_LINEAR_UNITS, IN_KEY, 1, LINEAR_METER],
            ];
        }
    }
    // Header: directory version 1, key revision 1.0, number of keys.
    let mut dir = vec![1, 1, 0, keys.len() as u16];
    dir.extend(keys.iter().flatten());
    (dir, ascii)
}

/// The GeoTIFF file of `grid` (site frame), deflate-compressed: in `site_crs`'s grid when given.
pub fn geotiff_bytes(
    grid: &SurfaceGrid,
    site_crs: Option<&sitetwin_core::crs::SiteCrs>,
) -> anyhow::Result<Vec<u8>> {
    let epsg = site_crs
        .map(|c| {
            u16::try_from(c.epsg).with_context(|| {
                format!("EPSG:{} does not fit a GeoTIFF key (at most 65535)", c.epsg)
            })
        })
        .transpose()?;
    let [e0, n0, h0] = site_crs.map_or([0.0; 3], |c| {
        [c.origin_easting_m, c.origin_northing_m, c.origin_height_m]
    });
    let (width, height) = (
        u32::try_from(grid.cols).context("raster width")?,
        u32::try_from(grid.rows).context("raster height")?,
    );
    let pixels: Vec<f32> = grid.z_m.iter().map(|&z| (z + h0) as f32).collect();
    let half = grid.cell_m / 2.0;
    let tiepoint = [
        0.0,
        0.0,
        0.0,
        grid.west_centre_m - half + e0,
        grid.north_centre_m + half + n0,
        0.0,
    ];
    let (keys, ascii) = geo_keys(epsg);
    let mut out = Cursor::new(Vec::new());
    let mut tiff = TiffEncoder::new(&mut out)
        .context("TIFF header")?
        .with_compression(Compression::Deflate(DeflateLevel::Balanced));
    let mut image = tiff
        .new_image::<colortype::Gray32Float>(width, height)
        .context("TIFF image")?;
    let dir = image.encoder();
    dir.write_tag(
        Tag::ModelPixelScaleTag,
        &[grid.cell_m, grid.cell_m, 0.0][..],
    )?;
    dir.write_tag(Tag::ModelTiepointTag, &tiepoint[..])?;
    dir.write_tag(Tag::GeoKeyDirectoryTag, &keys[..])?;
    dir.write_tag(Tag::GeoAsciiParamsTag, ascii.as_str())?;
    dir.write_tag(Tag::GdalNodata, "nan")?;
    image.write_data(&pixels).context("TIFF pixels")?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tiff::decoder::{Decoder, DecodingResult};

    #[test]
    fn tags_and_pixels_read_back_with_the_tiff_decoder() -> anyhow::Result<()> {
        let cells = [[0.25, 1.75, 10.0], [0.75, 1.75, 11.0], [0.25, 0.25, 12.0]];
        let grid = SurfaceGrid::from_cells(&cells)?;
        let bytes = geotiff_bytes(&grid, None)?;
        let mut d = Decoder::new(Cursor::new(bytes))?;
        assert_eq!(d.dimensions()?, (2, 4));
        let scale = d.get_tag_f64_vec(Tag::ModelPixelScaleTag)?;
        assert_eq!(scale, vec![0.5, 0.5, 0.0]);
        let tie = d.get_tag_f64_vec(Tag::ModelTiepointTag)?;
        assert_eq!(tie, vec![0.0, 0.0, 0.0, 0.0, 2.0, 0.0]);
        let keys = d.get_tag_u16_vec(Tag::GeoKeyDirectoryTag)?;
        assert_eq!(&keys[..4], &[1, 1, 0, 7]);
        assert_eq!(&keys[8..12], &[1025, 0, 1, 1], "PixelIsArea");
        assert_eq!(d.get_tag_ascii_string(Tag::GdalNodata)?, "nan");
        let DecodingResult::F32(px) = d.read_image()? else {
            anyhow::bail!("not Float32");
        };
        assert_eq!(px[0..2], [10.0, 11.0]);
        assert_eq!(px[6], 12.0);
        assert!(px[2..6].iter().all(|v| v.is_nan()) && px[7].is_nan());
        Ok(())
    }
}
