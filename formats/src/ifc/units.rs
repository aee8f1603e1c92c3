//! The length unit of an IFC file: the `IfcProject`'s `UnitsInContext`, an `IfcSIUnit` with
//! any SI prefix or an `IfcConversionBasedUnit` (feet, inches) resolved to metres.

use super::read::Model;
use super::step::Value;
use super::IfcError;

/// Conversion-based units referring to conversion-based units deeper than this are a cycle.
const MAX_UNIT_DEPTH: usize = 8;

/// The factor of an SI prefix (`.MILLI.` → 1e-3), `None` for a name that is not one.
pub(crate) fn si_prefix_factor(prefix: &str) -> Option<f64> {
    let factor = match prefix {
        "EXA" => 1e18,
        "PETA" => 1e15,
        "TERA" => 1e12,
        "GIGA" => 1e9,
        "MEGA" => 1e6,
        "KILO" => 1e3,
        "HECTO" => 1e2,
        "DECA" => 1e1,
        "DECI" => 1e-1,
        "CENTI" => 1e-2,
        "MILLI" => 1e-3,
        "MICRO" => 1e-6,
        "NANO" => 1e-9,
        "PICO" => 1e-12,
        "FEMTO" => 1e-15,
        "ATTO" => 1e-18,
        _ => return None,
    };
    Some(factor)
}

impl Model {
    /// Metres per length unit of the file: the `.LENGTHUNIT.` of the project's
    /// `IfcUnitAssignment`, else of the first `IfcUnitAssignment`, else the first `IfcSIUnit`
    /// length unit anywhere; metres when the file names none.
    pub(crate) fn length_unit_m(&self) -> Result<f64, IfcError> {
        let project = self.first("IFCPROJECT");
        let assignment = match project {
            Some((id, e)) => self.reference(id, e, 8)?,
            None => None,
        };
        let assignment = assignment.or(self.first("IFCUNITASSIGNMENT").map(|(id, _)| id));
        let units = match assignment {
            Some(id) => {
                let e = self.get(id, &["IFCUNITASSIGNMENT"])?;
                self.refs(id, e, 0)?
            }
            None => self.ids_of("IFCSIUNIT"),
        };
        for unit in units {
            let Some(e) = self.entities.get(&unit) else {
                continue;
            };
            if e.args.get(1) == Some(&Value::Enum("LENGTHUNIT".into())) {
                return self.unit_m(unit, 0);
            }
        }
        Ok(1.0)
    }

    /// Metres per `unit`: an `IfcSIUnit` in metres with its prefix, or an
    /// `IfcConversionBasedUnit` as its `IfcMeasureWithUnit` value times the unit it refers to.
    fn unit_m(&self, unit: u64, depth: usize) -> Result<f64, IfcError> {
        let bad = |reason: String| IfcError::BadEntity {
            entity: unit,
            reason,
        };
        if depth > MAX_UNIT_DEPTH {
            return Err(bad("conversion-based units nest too deep (a cycle?)".into()));
        }
        let e = self.get(
            unit,
            &[
                "IFCSIUNIT",
                "IFCCONVERSIONBASEDUNIT",
                "IFCCONVERSIONBASEDUNITWITHOFFSET",
            ],
        )?;
        if e.name == "IFCSIUNIT" {
            if e.args.get(3) != Some(&Value::Enum("METRE".into())) {
                return Err(bad(format!(
                    "length unit is {:?}, not METRE",
                    e.args.get(3)
                )));
            }
            return match self.arg(unit, e, 2)? {
                Value::Null => Ok(1.0),
                Value::Enum(p) => {
                    si_prefix_factor(p).ok_or_else(|| bad(format!("unknown SI prefix {p}")))
                }
                other => Err(bad(format!("prefix is {other:?}"))),
            };
        }
        let measure = self
            .reference(unit, e, 3)?
            .ok_or_else(|| bad("conversion-based unit has no ConversionFactor".into()))?;
        let m = self.get(measure, &["IFCMEASUREWITHUNIT"])?;
        let value = self.num(measure, m, 0)?;
        let of = self
            .reference(measure, m, 1)?
            .ok_or_else(|| bad("IfcMeasureWithUnit has no UnitComponent".into()))?;
        let factor = value * self.unit_m(of, depth + 1)?;
        match factor.is_finite() && factor > 0.0 {
            true => Ok(factor),
            false => Err(bad(format!("conversion factor {factor} m is not positive"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_si_prefix_is_known() {
        let names = [
            "EXA", "PETA", "TERA", "GIGA", "MEGA", "KILO", "HECTO", "DECA", "DECI", "CENTI",
            "MILLI", "MICRO", "NANO", "PICO", "FEMTO", "ATTO",
        ];
        let factors: Vec<f64> = names.iter().filter_map(|p| si_prefix_factor(p)).collect();
        assert_eq!(factors.len(), names.len());
        assert!(factors.windows(2).all(|w| w[0] > w[1]));
        assert_eq!(si_prefix_factor("MILLI"), Some(1e-3));
        assert_eq!(si_prefix_factor("MILLIS"), None);
    }
}
