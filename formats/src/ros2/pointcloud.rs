//! `sensor_msgs/msg/PointCloud2`: packed point records described by a list of `PointField`s.
//!
//! [`PointCloud2::from_xyzi`] packs `x y z [intensity] [t]` as `FLOAT32`, the layout of common
//! lidar drivers, with `t` the time of each point in seconds after `header.stamp_ns`.
//! [`PointCloud2::to_xyzi`] reads those fields back by name from any layout: any numeric
//! datatype, either byte order, organised (`height > 1`) or not, padded rows or not.

use super::cdr::{read_seq, write_seq, CdrError, CdrReader, CdrSerde, CdrWriter};
use super::geometry::Header;
use super::point_time::PointOptions;
use super::{definitions, Ros2Message};

/// `sensor_msgs/msg/PointField`: one named field inside each point record.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct PointField {
    /// Field name, e.g. `x`, `intensity`, `t`.
    pub name: String,
    /// Byte offset of the field inside a point record.
    pub offset: u32,
    /// One of the datatype constants, e.g. [`PointField::FLOAT32`].
    pub datatype: u8,
    /// Number of values of `datatype` in the field (1 for scalars).
    pub count: u32,
}

impl PointField {
    /// Datatype `int8`.
    pub const INT8: u8 = 1;
    /// Datatype `uint8`.
    pub const UINT8: u8 = 2;
    /// Datatype `int16`.
    pub const INT16: u8 = 3;
    /// Datatype `uint16`.
    pub const UINT16: u8 = 4;
    /// Datatype `int32`.
    pub const INT32: u8 = 5;
    /// Datatype `uint32`.
    pub const UINT32: u8 = 6;
    /// Datatype `float32`.
    pub const FLOAT32: u8 = 7;
    /// Datatype `float64`.
    pub const FLOAT64: u8 = 8;

    /// Bytes of one value of `datatype`, `None` for an unknown datatype.
    pub fn datatype_size(datatype: u8) -> Option<usize> {
        match datatype {
            1 | 2 => Some(1),
            3 | 4 => Some(2),
            5..=7 => Some(4),
            8 => Some(8),
            _ => None,
        }
    }
}

impl CdrSerde for PointField {
    fn write_cdr(&self, w: &mut CdrWriter) {
        w.string(&self.name);
        w.u32(self.offset);
        w.u8(self.datatype);
        w.u32(self.count);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(PointField {
            name: r.string()?,
            offset: r.u32()?,
            datatype: r.u8()?,
            count: r.u32()?,
        })
    }
}

/// `sensor_msgs/msg/PointCloud2`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct PointCloud2 {
    /// Stamp (start of the sweep for a lidar) and the sensor's frame.
    pub header: Header,
    /// Rows; 1 for an unorganised cloud.
    pub height: u32,
    /// Points per row.
    pub width: u32,
    /// The layout of one point record.
    pub fields: Vec<PointField>,
    /// Byte order of `data`.
    pub is_bigendian: bool,
    /// Bytes per point record.
    pub point_step: u32,
    /// Bytes per row (at least `width * point_step`).
    pub row_step: u32,
    /// The point records, row by row.
    pub data: Vec<u8>,
    /// True when no point is NaN or infinite.
    pub is_dense: bool,
}

/// Points read back from a [`PointCloud2`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct XyziPoints {
    /// `x y z` in the header's frame, metres.
    pub xyz: Vec<[f32; 3]>,
    /// The `intensity` field, when the cloud has one.
    pub intensity: Option<Vec<f32>>,
    /// Each point's time, seconds after `header.stamp_ns`, when the cloud has a time field.
    pub time_offset_s: Option<Vec<f32>>,
}

/// Why points could not be packed into or read from a [`PointCloud2`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PointCloudError {
    /// A per-point column has a different length from the points.
    #[error("`{field}` has {got} values for {points} points")]
    LengthMismatch {
        /// The column (`intensity` or `t`).
        field: &'static str,
        /// Number of points.
        points: usize,
        /// Number of values given.
        got: usize,
    },
    /// The cloud does not fit the `u32` sizes of the message.
    #[error("{points} points do not fit a PointCloud2 (u32 byte counts)")]
    TooLarge {
        /// Number of points.
        points: usize,
    },
    /// A field needed (`x`, `y` or `z`) is not in the cloud.
    #[error("PointCloud2 has no field `{name}`")]
    MissingField {
        /// The missing field.
        name: String,
    },
    /// A field has an unknown datatype, count 0, or lies outside the point record.
    #[error("PointCloud2 field `{name}` is unusable: {reason}")]
    BadField {
        /// The field.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// `height`, `width`, `point_step` and `row_step` contradict each other.
    #[error("PointCloud2 layout is inconsistent: {reason}")]
    BadLayout {
        /// What contradicts what.
        reason: String,
    },
    /// `data` is shorter than `height`, `row_step` and `point_step` require.
    #[error("PointCloud2 data holds {got} bytes but its layout needs {expected}")]
    DataLength {
        /// Bytes the layout needs.
        expected: u64,
        /// Bytes present.
        got: u64,
    },
}

impl PointCloud2 {
    /// Packs points as `FLOAT32` fields `x y z`, then `intensity` when given, then `t` (seconds
    /// after `header.stamp_ns`) when given: one row, dense, little endian.
    ///
    /// # Errors
    /// [`PointCloudError::LengthMismatch`] when a column's length differs from `xyz`'s, and
    /// [`PointCloudError::TooLarge`] past `u32` byte counts.
    pub fn from_xyzi(
        header: Header,
        xyz: &[[f32; 3]],
        intensity: Option<&[f32]>,
        time_offset_s: Option<&[f32]>,
    ) -> Result<Self, PointCloudError> {
        let points = xyz.len();
        let mut names = vec!["x", "y", "z"];
        let mut columns = Vec::new();
        for (name, column) in [("intensity", intensity), ("t", time_offset_s)] {
            let Some(column) = column else { continue };
            if column.len() != points {
                let got = column.len();
                return Err(PointCloudError::LengthMismatch {
                    field: name,
                    points,
                    got,
                });
            }
            names.push(name);
            columns.push(column);
        }
        let point_step = 4 * names.len();
        let too_large = PointCloudError::TooLarge { points };
        let width = u32::try_from(points).map_err(|_| too_large.clone())?;
        let row_step = points
            .checked_mul(point_step)
            .and_then(|b| u32::try_from(b).ok())
            .ok_or(too_large)?;
        let mut data = Vec::with_capacity(row_step as usize);
        for (i, p) in xyz.iter().enumerate() {
            p.iter()
                .chain(columns.iter().map(|c| &c[i]))
                .for_each(|v| data.extend_from_slice(&v.to_le_bytes()));
        }
        let fields = (0u32..)
            .zip(names)
            .map(|(k, name)| PointField {
                name: name.to_owned(),
                offset: 4 * k,
                datatype: PointField::FLOAT32,
                count: 1,
            })
            .collect();
        Ok(PointCloud2 {
            header,
            height: 1,
            width,
            fields,
            is_bigendian: false,
            point_step: point_step as u32,
            row_step,
            data,
            is_dense: true,
        })
    }

    /// Reads `x y z`, intensity and per-point time where present, with the default
    /// [`PointOptions`]: see [`PointCloud2::to_points`].
    ///
    /// # Errors
    /// As [`PointCloud2::to_points`].
    pub fn to_xyzi(&self) -> Result<XyziPoints, PointCloudError> {
        self.to_points(&PointOptions::default())
    }

    /// Reads `x y z`, the intensity and the per-point time from every point, converting any
    /// numeric datatype (the first value of a field with `count > 1`). NaN points stay in place
    /// (`is_dense` false); dropping them is the caller's choice.
    ///
    /// Intensity is the first field found among [`PointOptions::intensity_fields`]; time the
    /// first among [`PointOptions::time_fields`], converted to seconds after `header.stamp_ns`
    /// by [`PointOptions::time_unit`] (see [`TimeUnit::resolve`]).
    ///
    /// # Errors
    /// [`PointCloudError::MissingField`] without `x`, `y` or `z`; [`PointCloudError::BadField`]
    /// for a field that cannot be read; [`PointCloudError::DataLength`] when `data` is short.
    pub fn to_points(&self, options: &PointOptions) -> Result<XyziPoints, PointCloudError> {
        let required = |name: &str| {
            self.column(name)?
                .ok_or_else(|| PointCloudError::MissingField { name: name.into() })
        };
        let (x, y, z) = (required("x")?, required("y")?, required("z")?);
        let first_of =
            |names: &[String]| -> Result<Option<(&PointField, Vec<f64>)>, PointCloudError> {
                for name in names {
                    if let (Some(field), Some(values)) = (
                        self.fields.iter().find(|f| &f.name == name),
                        self.column(name)?,
                    ) {
                        return Ok(Some((field, values)));
                    }
                }
                Ok(None)
            };
        let intensity = first_of(&options.intensity_fields)?
            .map(|(_, v)| v.into_iter().map(|v| v as f32).collect());
        let time_offset_s = first_of(&options.time_fields)?.map(|(field, values)| {
            options
                .time_unit
                .resolve(&values, field.datatype, self.header.stamp_ns)
        });
        Ok(XyziPoints {
            xyz: x
                .iter()
                .zip(&y)
                .zip(&z)
                .map(|((x, y), z)| [*x as f32, *y as f32, *z as f32])
                .collect(),
            intensity,
            time_offset_s,
        })
    }

    /// The values of field `name` for every point, `None` when there is no such field.
    fn column(&self, name: &str) -> Result<Option<Vec<f64>>, PointCloudError> {
        let Some(field) = self.fields.iter().find(|f| f.name == name) else {
            return Ok(None);
        };
        let bad = |reason: String| PointCloudError::BadField {
            name: name.into(),
            reason,
        };
        let size = PointField::datatype_size(field.datatype)
            .ok_or_else(|| bad(format!("unknown datatype {}", field.datatype)))?;
        if field.count == 0 {
            return Err(bad("count 0".into()));
        }
        let (offset, step) = (field.offset as usize, self.point_step as usize);
        if offset + size > step {
            let end = offset + size;
            return Err(bad(format!(
                "bytes {offset}..{end} outside point_step {step}"
            )));
        }
        let (rows, cols) = (self.height as usize, self.width as usize);
        let row_step = self.row_step as usize;
        let row_bytes = cols.saturating_mul(step);
        if rows > 1 && row_step < row_bytes {
            return Err(PointCloudError::BadLayout {
                reason: format!("row_step {row_step} < width {cols} * point_step {step}"),
            });
        }
        // Bytes the last point's record ends at; no record can lie past it.
        let expected = match (rows, cols) {
            (0, _) | (_, 0) => 0,
            _ => (rows - 1)
                .saturating_mul(row_step)
                .saturating_add(row_bytes),
        };
        if self.data.len() < expected {
            let got = self.data.len() as u64;
            return Err(PointCloudError::DataLength {
                expected: expected as u64,
                got,
            });
        }
        // rows * cols <= expected <= data.len(): the allocation is bounded by the input.
        let mut out = Vec::with_capacity(rows * cols);
        for r in 0..rows {
            for c in 0..cols {
                let at = r * row_step + c * step + offset;
                out.push(self.value(&self.data[at..at + size], field.datatype));
            }
        }
        Ok(Some(out))
    }

    /// One value of a known `datatype` from exactly its bytes, as `f64` (exact for every type).
    fn value(&self, raw: &[u8], datatype: u8) -> f64 {
        let mut b = [0u8; 8];
        b[..raw.len()].copy_from_slice(raw);
        if self.is_bigendian {
            b[..raw.len()].reverse();
        }
        let [b0, b1, b2, b3, ..] = b;
        match datatype {
            PointField::INT8 => f64::from(b0 as i8),
            PointField::UINT8 => f64::from(b0),
            PointField::INT16 => f64::from(i16::from_le_bytes([b0, b1])),
            PointField::UINT16 => f64::from(u16::from_le_bytes([b0, b1])),
            PointField::INT32 => f64::from(i32::from_le_bytes([b0, b1, b2, b3])),
            PointField::UINT32 => f64::from(u32::from_le_bytes([b0, b1, b2, b3])),
            PointField::FLOAT32 => f64::from(f32::from_le_bytes([b0, b1, b2, b3])),
            _ => f64::from_le_bytes(b),
        }
    }
}

impl CdrSerde for PointCloud2 {
    fn write_cdr(&self, w: &mut CdrWriter) {
        self.header.write_cdr(w);
        w.u32(self.height);
        w.u32(self.width);
        write_seq(w, &self.fields);
        w.bool(self.is_bigendian);
        w.u32(self.point_step);
        w.u32(self.row_step);
        w.seq_len(self.data.len());
        w.bytes(&self.data);
        w.bool(self.is_dense);
    }
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read_cdr(r)?;
        let (height, width) = (r.u32()?, r.u32()?);
        // Smallest field: empty name (5), offset, datatype, count.
        let fields = read_seq(r, 5 + 4 + 1 + 4)?;
        let is_bigendian = r.bool()?;
        let (point_step, row_step) = (r.u32()?, r.u32()?);
        let n = r.seq_len(1)?;
        let data = r.take(n)?.to_vec();
        Ok(PointCloud2 {
            header,
            height,
            width,
            fields,
            is_bigendian,
            point_step,
            row_step,
            data,
            is_dense: r.bool()?,
        })
    }
}

impl Ros2Message for PointCloud2 {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/PointCloud2";
    const DEFINITION: &'static str = definitions::POINT_CLOUD2;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> PointCloud2 {
        let xyz = [[1.0, 2.0, 3.0], [-4.5, 0.25, 1e-3]];
        PointCloud2::from_xyzi(
            Header::new(9, "lidar"),
            &xyz,
            Some(&[10.0, 200.0]),
            Some(&[0.0, 0.05]),
        )
        .expect("packs")
    }

    #[test]
    fn from_xyzi_builds_the_driver_layout_and_reads_back() {
        let cloud = sample();
        let names: Vec<_> = cloud
            .fields
            .iter()
            .map(|f| (f.name.as_str(), f.offset))
            .collect();
        assert_eq!(
            names,
            [("x", 0), ("y", 4), ("z", 8), ("intensity", 12), ("t", 16)]
        );
        assert!(cloud
            .fields
            .iter()
            .all(|f| f.datatype == PointField::FLOAT32 && f.count == 1));
        assert_eq!(
            (cloud.height, cloud.width, cloud.point_step, cloud.row_step),
            (1, 2, 20, 40)
        );
        assert_eq!(&cloud.data[20..24], &(-4.5f32).to_le_bytes());
        let back = cloud.to_xyzi().expect("reads");
        assert_eq!(back.xyz, [[1.0, 2.0, 3.0], [-4.5, 0.25, 1e-3]]);
        assert_eq!(back.intensity, Some(vec![10.0, 200.0]));
        assert_eq!(back.time_offset_s, Some(vec![0.0, 0.05]));
        let decoded = PointCloud2::decode_cdr(&cloud.encode_cdr()).expect("decodes");
        assert_eq!(decoded, cloud);
        let bare =
            PointCloud2::from_xyzi(Header::default(), &[[1.0; 3]], None, None).expect("packs");
        assert_eq!((bare.point_step, bare.fields.len()), (12, 3));
        assert_eq!(bare.to_xyzi().expect("reads").intensity, None);
    }

    #[test]
    fn to_xyzi_reads_other_layouts() {
        // Organised 2x1, big endian, padded rows, float64 xyz and uint16 intensity.
        let mut data = Vec::new();
        for (p, i) in [([1.0f64, 2.0, 3.0], 7u16), ([4.0, 5.0, 6.0], 65535)] {
            p.iter()
                .for_each(|v| data.extend_from_slice(&v.to_be_bytes()));
            data.extend_from_slice(&i.to_be_bytes());
            data.extend_from_slice(&[0; 6]); // row padding
        }
        let field = |name: &str, offset, datatype| PointField {
            name: name.into(),
            offset,
            datatype,
            count: 1,
        };
        let cloud = PointCloud2 {
            height: 2,
            width: 1,
            fields: vec![
                field("intensity", 24, PointField::UINT16),
                field("x", 0, PointField::FLOAT64),
                field("y", 8, PointField::FLOAT64),
                field("z", 16, PointField::FLOAT64),
            ],
            is_bigendian: true,
            point_step: 26,
            row_step: 32,
            data,
            ..PointCloud2::default()
        };
        let back = cloud.to_xyzi().expect("reads");
        assert_eq!(back.xyz, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        assert_eq!(back.intensity, Some(vec![7.0, 65535.0]));
    }

    #[test]
    fn bad_clouds_are_typed_errors() {
        let short = PointCloud2::from_xyzi(Header::default(), &[[0.0; 3]; 2], Some(&[1.0]), None);
        assert!(matches!(
            short,
            Err(PointCloudError::LengthMismatch {
                field: "intensity",
                points: 2,
                got: 1
            })
        ));
        let mut cloud = sample();
        cloud.data.pop();
        assert_eq!(
            cloud.to_xyzi(),
            Err(PointCloudError::DataLength {
                expected: 40,
                got: 39
            })
        );
        let mut cloud = sample();
        cloud.fields[3].offset = 18;
        assert!(matches!(
            cloud.to_xyzi(),
            Err(PointCloudError::BadField { .. })
        ));
        cloud.fields.remove(1);
        assert_eq!(
            cloud.to_xyzi(),
            Err(PointCloudError::MissingField { name: "y".into() })
        );
        let bytes = sample().encode_cdr();
        assert!(PointCloud2::decode_cdr(&bytes[..bytes.len() - 2]).is_err());
    }
}
