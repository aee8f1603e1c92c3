//! LandXML 1.2 TIN surfaces: the design and as-built terrain that civil tools exchange.
//!
//! Concepts:
//! - A [`TinSurface`] is points in site metres (`x` east, `y` north, `z` up) and triangles of
//!   0-based point indices, counter-clockwise seen from above when built by [`grid_tin`].
//! - In the file, `<P id="k">northing easting elevation</P>` lists each point — **y x z**
//!   order — with 1-based ids, and `<F>a b c</F>` each face by those ids.
//! - [`write_landxml`] writes metres; [`read_landxml`] converts the file's `linearUnit`
//!   (`meter`, `millimeter`, `centimeter`, `kilometer`, `foot`, `USSurveyFoot`, `inch`, `mile`)
//!   to metres and skips invisible faces (`i="1"`).
//! - [`TinSurface::height_at`] and [`TinGrid`] give the surface height under a point.
//!
//! ```
//! use sitetwin_formats::landxml::{grid_tin, read_landxml, write_landxml};
//!
//! let pad = grid_tin("pad", 0.0, 0.0, 10.0, 4.0, 2.0, |x, _y| 100.0 + 0.01 * x);
//! let xml = write_landxml(std::slice::from_ref(&pad), 0)?;
//! let back = read_landxml(&xml)?;
//! assert_eq!(back, vec![pad.clone()]);
//! assert!((pad.height_at(5.0, 1.0).unwrap_or(f64::NAN) - 100.05).abs() < 1e-9);
//! # Ok::<(), sitetwin_formats::landxml::LandXmlError>(())
//! ```

mod read;
mod tin;

pub use read::{landxml_epsg, read_landxml};
pub use tin::TinGrid;

use std::fmt::Write as _;

/// A triangulated surface in site metres.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TinSurface {
    /// The surface's name, e.g. `"design_pad"`.
    pub name: String,
    /// Vertices `[x east, y north, z up]`, metres.
    pub points_m: Vec<[f64; 3]>,
    /// Triangles as 0-based indices into `points_m`.
    pub triangles: Vec<[u32; 3]>,
}

/// What is wrong with a LandXML file, or with a surface given to the writer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LandXmlError {
    /// The text is not well-formed XML.
    #[error("LandXML line {line}: malformed XML: {reason}")]
    Xml {
        /// 1-based line.
        line: usize,
        /// What the XML parser found.
        reason: String,
    },
    /// A point or face holds something other than its numbers.
    #[error("LandXML line {line}: bad <{element}> `{text}`: {reason}")]
    BadNumber {
        /// 1-based line.
        line: usize,
        /// `P` or `F`.
        element: &'static str,
        /// The element's text.
        text: String,
        /// What is wrong with it.
        reason: String,
    },
    /// No `<Units>` with a `linearUnit`: coordinates cannot be read without knowing them.
    #[error("LandXML has no <Units> with a linearUnit")]
    MissingUnits,
    /// A `linearUnit` this reader does not know.
    #[error("LandXML linearUnit `{unit}` is not supported")]
    UnknownUnit {
        /// The unit as written.
        unit: String,
    },
    /// A surface definition other than a TIN (e.g. `surfType="grid"`).
    #[error("surface `{surface}` has surfType `{surf_type}`, only TIN is supported")]
    UnsupportedSurface {
        /// The surface.
        surface: String,
        /// The type found.
        surf_type: String,
    },
    /// Two points of a surface share an id.
    #[error("surface `{surface}`: point id `{id}` appears twice")]
    DuplicatePointId {
        /// The surface.
        surface: String,
        /// The id.
        id: String,
    },
    /// A face names a point id the surface does not have.
    #[error("surface `{surface}`: face {face} references missing point `{id}`")]
    MissingPoint {
        /// The surface.
        surface: String,
        /// 1-based face number within the surface.
        face: usize,
        /// The missing id.
        id: String,
    },
    /// The file holds no surface.
    #[error("LandXML holds no <Surface>")]
    NoSurface,
    /// Writer input: a triangle index past the end of `points_m`.
    #[error("surface `{surface}`: triangle {triangle} uses point {index} of {points}")]
    TriangleOutOfRange {
        /// The surface.
        surface: String,
        /// 0-based triangle.
        triangle: usize,
        /// The bad index.
        index: u32,
        /// Number of points.
        points: usize,
    },
    /// Writer input: a NaN or infinite coordinate.
    #[error("surface `{surface}`: point {point} is not finite")]
    NonFinite {
        /// The surface.
        surface: String,
        /// 0-based point.
        point: usize,
    },
}

/// Writes `surfaces` as a LandXML 1.2 document in metres, stamped `written_utc_s` (seconds
/// since the Unix epoch) in its `date` and `time` attributes. Coordinates are written with the
/// shortest digits that read back to the same `f64`.
///
/// # Errors
/// [`LandXmlError::TriangleOutOfRange`] and [`LandXmlError::NonFinite`] for bad input.
pub fn write_landxml(surfaces: &[TinSurface], written_utc_s: i64) -> Result<String, LandXmlError> {
    let (date, time) = crate::utc::date_time(written_utc_s);
    let mut out = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <LandXML xmlns=\"http://www.landxml.org/schema/LandXML-1.2\" \
         xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" \
         xsi:schemaLocation=\"http://www.landxml.org/schema/LandXML-1.2 \
         http://www.landxml.org/schema/LandXML-1.2/LandXML-1.2.xsd\" \
         version=\"1.2\" date=\"{date}\" time=\"{time}\">\n  <Units>\n    \
         <Metric linearUnit=\"meter\" areaUnit=\"squareMeter\" volumeUnit=\"cubicMeter\" \
         temperatureUnit=\"celsius\" pressureUnit=\"milliBars\" angularUnit=\"radians\" \
         directionUnit=\"radians\"/>\n  </Units>\n  \
         <Application name=\"sitetwin\" manufacturer=\"sitetwin\" version=\"{}\"/>\n  <Surfaces>\n",
        env!("CARGO_PKG_VERSION")
    );
    for s in surfaces {
        check(s)?;
        let _ = write!(
            out,
            "    <Surface name=\"{}\">\n      <Definition surfType=\"TIN\">\n        <Pnts>\n",
            escape(&s.name)
        );
        for (i, [x, y, z]) in s.points_m.iter().enumerate() {
            let _ = writeln!(out, "          <P id=\"{}\">{y} {x} {z}</P>", i + 1);
        }
        out.push_str("        </Pnts>\n        <Faces>\n");
        for [a, b, c] in &s.triangles {
            let _ = writeln!(out, "          <F>{} {} {}</F>", a + 1, b + 1, c + 1);
        }
        out.push_str("        </Faces>\n      </Definition>\n    </Surface>\n");
    }
    out.push_str("  </Surfaces>\n</LandXML>\n");
    Ok(out)
}

/// Checks what the writer cannot express: bad indices, non-finite coordinates.
fn check(s: &TinSurface) -> Result<(), LandXmlError> {
    if let Some(point) = s
        .points_m
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(LandXmlError::NonFinite {
            surface: s.name.clone(),
            point,
        });
    }
    for (triangle, t) in s.triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= s.points_m.len()) {
            return Err(LandXmlError::TriangleOutOfRange {
                surface: s.name.clone(),
                triangle,
                index,
                points: s.points_m.len(),
            });
        }
    }
    Ok(())
}

/// `text` with the five XML special characters escaped.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Triangulates the rectangle `[x0_m, x0_m + width_m] × [y0_m, y0_m + height_m]` on a regular
/// grid with cells of at most `cell_m` (the spacing is shrunk so the grid ends exactly on the
/// rectangle's edges), with heights `z_m(x, y)`. Two counter-clockwise triangles per cell.
/// A non-positive or non-finite `cell_m` gives a single cell.
pub fn grid_tin(
    name: &str,
    x0_m: f64,
    y0_m: f64,
    width_m: f64,
    height_m: f64,
    cell_m: f64,
    z_m: impl Fn(f64, f64) -> f64,
) -> TinSurface {
    let cells = |extent: f64| match cell_m > 0.0 && cell_m.is_finite() {
        // Clamped so a tiny cell cannot ask for more vertices than u32 indices reach.
        true => (extent / cell_m).ceil().clamp(1.0, 60_000.0) as u32,
        false => 1,
    };
    let (nx, ny) = (cells(width_m), cells(height_m));
    let mut points_m = Vec::with_capacity(((nx + 1) * (ny + 1)) as usize);
    for j in 0..=ny {
        let y = y0_m + height_m * f64::from(j) / f64::from(ny);
        for i in 0..=nx {
            let x = x0_m + width_m * f64::from(i) / f64::from(nx);
            points_m.push([x, y, z_m(x, y)]);
        }
    }
    let mut triangles = Vec::with_capacity((2 * nx * ny) as usize);
    let at = |i: u32, j: u32| j * (nx + 1) + i;
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    TinSurface {
        name: name.to_owned(),
        points_m,
        triangles,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writer_puts_northing_first_and_ids_from_one() {
        let s = TinSurface {
            name: "a&b".into(),
            points_m: vec![[10.5, 20.25, 3.0], [11.0, 20.0, 3.5], [10.0, 21.0, 2.75]],
            triangles: vec![[0, 1, 2]],
        };
        let xml = write_landxml(std::slice::from_ref(&s), 1_709_210_096).expect("writes");
        assert!(xml.contains("<P id=\"1\">20.25 10.5 3</P>"), "{xml}");
        assert!(xml.contains("<F>1 2 3</F>"));
        assert!(xml.contains("<Surface name=\"a&amp;b\">"));
        assert!(xml.contains("date=\"2024-02-29\" time=\"12:34:56\""));
        assert!(xml.contains("linearUnit=\"meter\""));
        assert_eq!(read_landxml(&xml), Ok(vec![s]));
    }

    #[test]
    fn round_trip_keeps_every_bit() {
        let bumpy = grid_tin("bumpy", 1000.1, 2000.2, 7.0, 3.0, 0.9, |x, y| {
            (x * 0.37).sin() + y / 3.0
        });
        assert_eq!(
            (bumpy.points_m.len(), bumpy.triangles.len()),
            (9 * 5, 2 * 8 * 4)
        );
        assert_eq!(
            bumpy.points_m.last().map(|p| [p[0], p[1]]),
            Some([1007.1, 2003.2])
        );
        let flat = grid_tin("flat", 0.0, 0.0, 1.0, 1.0, 0.0, |_, _| 0.0);
        let xml = write_landxml(&[bumpy.clone(), flat.clone()], 0).expect("writes");
        assert_eq!(read_landxml(&xml), Ok(vec![bumpy, flat]));
    }

    #[test]
    fn writer_rejects_what_the_file_cannot_say() {
        let mut s = grid_tin("s", 0.0, 0.0, 1.0, 1.0, 1.0, |_, _| 0.0);
        s.triangles.push([0, 1, 4]);
        let e = write_landxml(&[s.clone()], 0);
        assert!(matches!(
            e,
            Err(LandXmlError::TriangleOutOfRange {
                triangle: 2,
                index: 4,
                ..
            })
        ));
        s.triangles.pop();
        s.points_m[1][2] = f64::NAN;
        assert!(matches!(
            write_landxml(&[s], 0),
            Err(LandXmlError::NonFinite { point: 1, .. })
        ));
    }
}
