//! [`read_landxml`]: the TIN surfaces of a LandXML file, in metres.

use super::{LandXmlError, TinSurface};
use quick_xml::events::{BytesStart, Event};
use quick_xml::{Reader, XmlVersion};
use std::collections::HashMap;

/// Metres per `linearUnit`; LandXML's `foot` is the international foot.
fn metres_per(unit: &str) -> Option<f64> {
    Some(match unit {
        "meter" => 1.0,
        "millimeter" => 1e-3,
        "centimeter" => 1e-2,
        "kilometer" => 1e3,
        "foot" | "internationalFoot" => 0.3048,
        "USSurveyFoot" => 1200.0 / 3937.0,
        "inch" => 0.0254,
        "mile" => 1609.344,
        _ => return None,
    })
}

/// A surface being read: point ids to indices, and faces as the ids written.
#[derive(Default)]
struct Pending {
    surface: TinSurface,
    ids: HashMap<String, u32>,
    faces: Vec<[String; 3]>,
}

impl Pending {
    /// Resolves face ids to point indices.
    fn finish(self) -> Result<TinSurface, LandXmlError> {
        let Pending {
            mut surface,
            ids,
            faces,
        } = self;
        for (k, face) in faces.iter().enumerate() {
            let mut t = [0u32; 3];
            for (slot, id) in t.iter_mut().zip(face) {
                *slot = *ids.get(id).ok_or_else(|| LandXmlError::MissingPoint {
                    surface: surface.name.clone(),
                    face: k + 1,
                    id: id.clone(),
                })?;
            }
            surface.triangles.push(t);
        }
        Ok(surface)
    }
}

/// The `<P>` or `<F>` being read.
enum Inside {
    Point { id: String, text: String },
    Face { visible: bool, text: String },
}

/// The reader's state between XML events.
#[derive(Default)]
struct State {
    unit_m: Option<f64>,
    done: Vec<TinSurface>,
    current: Option<Pending>,
    inside: Option<Inside>,
    in_pnts: bool,
    in_faces: bool,
}

/// An attribute's value, entities resolved.
fn attr(e: &BytesStart<'_>, key: &str, line: usize) -> Result<Option<String>, LandXmlError> {
    let bad = |reason: String| LandXmlError::Xml { line, reason };
    let Some(a) = e.try_get_attribute(key).map_err(|e| bad(e.to_string()))? else {
        return Ok(None);
    };
    let value = a.normalized_value(XmlVersion::Implicit1_0);
    Ok(Some(value.map_err(|e| bad(e.to_string()))?.into_owned()))
}

impl State {
    fn start(&mut self, e: &BytesStart<'_>, line: usize) -> Result<(), LandXmlError> {
        match e.local_name().as_ref() {
            "Metric" | "Imperial" => {
                if let Some(unit) = attr(e, "linearUnit", line)? {
                    let metres = metres_per(&unit).ok_or(LandXmlError::UnknownUnit { unit })?;
                    self.unit_m = Some(metres);
                }
            }
            "Surface" => {
                let mut pending = Pending::default();
                pending.surface.name = attr(e, "name", line)?.unwrap_or_default();
                self.current = Some(pending);
            }
            "Definition" => {
                let surf_type = attr(e, "surfType", line)?.unwrap_or_else(|| "TIN".into());
                if !surf_type.eq_ignore_ascii_case("TIN") {
                    let surface = self.current.as_ref().map(|p| p.surface.name.clone());
                    let surface = surface.unwrap_or_default();
                    return Err(LandXmlError::UnsupportedSurface { surface, surf_type });
                }
            }
            "Pnts" => self.in_pnts = self.current.is_some(),
            "Faces" => self.in_faces = self.current.is_some(),
            "P" if self.in_pnts => {
                let id = attr(e, "id", line)?.unwrap_or_default();
                self.inside = Some(Inside::Point {
                    id,
                    text: String::new(),
                });
            }
            "F" if self.in_faces => {
                let visible = attr(e, "i", line)?.is_none_or(|i| i.trim() != "1");
                self.inside = Some(Inside::Face {
                    visible,
                    text: String::new(),
                });
            }
            _ => {}
        }
        Ok(())
    }

    fn end(&mut self, local_name: &str, line: usize) -> Result<(), LandXmlError> {
        match local_name {
            "Pnts" => self.in_pnts = false,
            "Faces" => self.in_faces = false,
            "P" | "F" => {
                if let (Some(pending), Some(element)) = (self.current.as_mut(), self.inside.take())
                {
                    finish_element(pending, element, line)?;
                }
            }
            "Surface" => {
                let finished = self.current.take().map(Pending::finish).transpose()?;
                self.done.extend(finished);
            }
            _ => {}
        }
        Ok(())
    }
}

/// Reads every TIN `<Surface>` of a LandXML document, converting coordinates to metres and
/// points from `northing easting elevation` to `[x east, y north, z up]`. Invisible faces
/// (`i="1"`) are skipped; `<P>` and `<F>` elements outside a surface's `<Pnts>`/`<Faces>` are
/// not looked at. Element names match with or without a namespace prefix.
///
/// # Errors
/// A [`LandXmlError`] naming the line or surface for malformed XML, bad numbers, missing or
/// unknown units, non-TIN surfaces, duplicate point ids, faces naming missing points, and a
/// file with no surface.
pub fn read_landxml(xml: &str) -> Result<Vec<TinSurface>, LandXmlError> {
    let mut reader = Reader::from_str(xml);
    let line_at = |pos: u64| {
        let upto = xml.as_bytes().get(..pos as usize).unwrap_or(xml.as_bytes());
        1 + upto.iter().filter(|&&b| b == b'\n').count()
    };
    let mut state = State::default();
    loop {
        let event = reader.read_event().map_err(|e| LandXmlError::Xml {
            line: line_at(reader.error_position()),
            reason: e.to_string(),
        })?;
        let line = line_at(reader.buffer_position());
        match event {
            Event::Start(e) => state.start(&e, line)?,
            Event::Empty(e) => {
                state.start(&e, line)?;
                state.end(e.local_name().as_ref(), line)?;
            }
            Event::Text(t) => {
                if let Some(Inside::Point { text, .. } | Inside::Face { text, .. }) =
                    &mut state.inside
                {
                    text.push_str(&t.xml_content(XmlVersion::Implicit1_0));
                }
            }
            Event::CData(c) => {
                if let Some(Inside::Point { text, .. } | Inside::Face { text, .. }) =
                    &mut state.inside
                {
                    text.push_str(&c.into_inner());
                }
            }
            Event::End(e) => state.end(e.local_name().as_ref(), line)?,
            Event::Eof => break,
            _ => {}
        }
    }
    let unit_m = state.unit_m.ok_or(LandXmlError::MissingUnits)?;
    let mut done = state.done;
    if done.is_empty() {
        return Err(LandXmlError::NoSurface);
    }
    if unit_m != 1.0 {
        done.iter_mut()
            .flat_map(|s| s.points_m.iter_mut().flatten())
            .for_each(|v| *v *= unit_m);
    }
    Ok(done)
}

/// Adds a finished `<P>` or `<F>` to the surface.
fn finish_element(pending: &mut Pending, element: Inside, line: usize) -> Result<(), LandXmlError> {
    let bad = |element, text: &str, reason: &str| LandXmlError::BadNumber {
        line,
        element,
        text: text.trim().to_owned(),
        reason: reason.to_owned(),
    };
    match element {
        Inside::Point { id, text } => {
            let values: Vec<&str> = text.split_whitespace().collect();
            let [n, e, z] = values.as_slice() else {
                return Err(bad("P", &text, "expected `northing easting elevation`"));
            };
            let mut nez = [0.0f64; 3];
            for (v, s) in nez.iter_mut().zip([n, e, z]) {
                *v = s.parse().map_err(|_| bad("P", &text, "not a number"))?;
                if !v.is_finite() {
                    return Err(bad("P", &text, "not finite"));
                }
            }
            let index = u32::try_from(pending.surface.points_m.len())
                .map_err(|_| bad("P", &text, "more points than u32 indices"))?;
            if pending.ids.insert(id.clone(), index).is_some() {
                let surface = pending.surface.name.clone();
                return Err(LandXmlError::DuplicatePointId { surface, id });
            }
            pending.surface.points_m.push([nez[1], nez[0], nez[2]]);
        }
        Inside::Face { visible, text } => {
            let ids: Vec<&str> = text.split_whitespace().collect();
            let [a, b, c] = ids.as_slice() else {
                return Err(bad("F", &text, "expected three point ids"));
            };
            if visible {
                pending.faces.push([a, b, c].map(|s| s.to_string()));
            }
        }
    }
    Ok(())
}

/// The EPSG code a LandXML document's `<CoordinateSystem epsgCode="…">` declares, if any (LandXML 1.2).
///
/// # Errors
/// [`LandXmlError::Xml`] for malformed XML or an `epsgCode` that is not a positive integer.
pub fn landxml_epsg(xml: &str) -> Result<Option<u32>, LandXmlError> {
    let mut reader = Reader::from_str(xml);
    let line_at = |pos: u64| {
        let upto = xml.as_bytes().get(..pos as usize).unwrap_or(xml.as_bytes());
        1 + upto.iter().filter(|&&b| b == b'\n').count()
    };
    loop {
        let event = reader.read_event().map_err(|e| LandXmlError::Xml {
            line: line_at(reader.error_position()),
            reason: e.to_string(),
        })?;
        match event {
            Event::Start(e) | Event::Empty(e) if e.local_name().as_ref() == "CoordinateSystem" => {
                let line = line_at(reader.buffer_position());
                let Some(text) = attr(&e, "epsgCode", line)? else {
                    return Ok(None);
                };
                let text = text.trim();
                return text
                    .parse::<u32>()
                    .map(Some)
                    .map_err(|_| LandXmlError::Xml {
                        line,
                        reason: format!("CoordinateSystem epsgCode {text:?} is not an EPSG code"),
                    });
            }
            Event::Eof => return Ok(None),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles over a 100 ft x 50 ft rectangle, written by hand as a survey tool would:
    /// a namespace prefix, a comment, CDATA, a non-contiguous id, an invisible third face.
    const FEET: &str = r#"<?xml version="1.0"?>
<lx:LandXML xmlns:lx="http://www.landxml.org/schema/LandXML-1.2" version="1.2">
  <lx:Units><lx:Imperial linearUnit="USSurveyFoot" areaUnit="squareFoot" volumeUnit="cubicYard"/></lx:Units>
  <lx:Surfaces>
    <lx:Surface name="EG &amp; topsoil">
      <lx:Definition surfType="TIN">
        <lx:Pnts>
          <lx:P id="1">0 0 100</lx:P>
          <lx:P id="2">0 100 102</lx:P>
          <!-- top edge -->
          <lx:P id="7">50 100 104</lx:P>
          <lx:P id="4"><![CDATA[50.0 0.0]]> 101.5</lx:P>
        </lx:Pnts>
        <lx:Faces>
          <lx:F>1 2 7</lx:F>
          <lx:F n="0 0 1">1 7 4</lx:F>
          <lx:F i="1">2 7 4</lx:F>
        </lx:Faces>
      </lx:Definition>
    </lx:Surface>
  </lx:Surfaces>
</lx:LandXML>"#;

    #[test]
    fn hand_written_feet_file_reads_in_metres() {
        let surfaces = read_landxml(FEET).expect("reads");
        let s = &surfaces[0];
        let ft = 1200.0 / 3937.0;
        assert_eq!(s.name, "EG & topsoil");
        assert_eq!(s.points_m[1], [100.0 * ft, 0.0, 102.0 * ft]);
        assert_eq!(s.points_m[2], [100.0 * ft, 50.0 * ft, 104.0 * ft]);
        assert_eq!(s.triangles, [[0, 1, 2], [0, 2, 3]]);
        // Centre of the rectangle, on the shared edge: half-way between z(0,0) and z(100,50).
        let z = s.height_at(50.0 * ft, 25.0 * ft).expect("inside");
        assert!((z - 102.0 * ft).abs() < 1e-9, "{z}");
    }

    #[test]
    fn malformed_files_are_typed_errors() {
        let with = |from: &str, to: &str| read_landxml(&FEET.replace(from, to));
        let e = with(">1 7 4<", ">1 7 9<");
        assert!(matches!(e, Err(LandXmlError::MissingPoint { face: 2, ref id, .. }) if id == "9"));
        let e = with("0 100 102", "0 1OO 102");
        assert!(
            matches!(
                e,
                Err(LandXmlError::BadNumber {
                    line: 9,
                    element: "P",
                    ..
                })
            ),
            "{e:?}"
        );
        let e = with("0 100 102", "0 100");
        assert!(matches!(
            e,
            Err(LandXmlError::BadNumber { element: "P", .. })
        ));
        assert!(matches!(
            with("\"USSurveyFoot\"", "\"chain\""),
            Err(LandXmlError::UnknownUnit { .. })
        ));
        assert!(matches!(
            with("linearUnit", "lu"),
            Err(LandXmlError::MissingUnits)
        ));
        assert!(matches!(
            with("\"TIN\"", "\"grid\""),
            Err(LandXmlError::UnsupportedSurface { .. })
        ));
        assert!(matches!(
            with("id=\"7\"", "id=\"2\""),
            Err(LandXmlError::DuplicatePointId { .. })
        ));
        assert!(matches!(
            with("</lx:Pnts>", "</lx:Pts>"),
            Err(LandXmlError::Xml { .. })
        ));
        let empty = "<LandXML><Units><Metric linearUnit=\"meter\"/></Units></LandXML>";
        assert_eq!(read_landxml(empty), Err(LandXmlError::NoSurface));
    }

    #[test]
    fn the_declared_crs_is_read_and_a_bad_code_refused() {
        let doc = |cs: &str| {
            format!("<LandXML>{cs}<Units><Metric linearUnit=\"meter\"/></Units></LandXML>")
        };
        assert_eq!(
            landxml_epsg(&doc("<CoordinateSystem epsgCode=\"6677\"/>")),
            Ok(Some(6677))
        );
        assert_eq!(
            landxml_epsg(&doc("<CoordinateSystem name=\"local\"/>")),
            Ok(None)
        );
        assert_eq!(landxml_epsg(&doc("")), Ok(None));
        assert!(landxml_epsg(&doc("<CoordinateSystem epsgCode=\"JGD\"/>"))
            .is_err_and(|e| e.to_string().contains("JGD")));
    }
}
