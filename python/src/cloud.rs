//! `CloudFrame`s (edge clouds in their sensor frame, the hub's in the site frame) as numpy arrays.

use crate::decode_error;
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use sitetwin_core::Iso3;
use sitetwin_core::PointCloud;
use sitetwin_proto::codec::CodecId;
use sitetwin_proto::codec::CodecSpec;
use sitetwin_proto::msg;
use sitetwin_proto::WireMessage;

/// One decoded LiDAR frame: the frame's header and its points.
///
/// `xyz` is an (N, 3) float32 array in `frame_id`'s frame (the sensor for `edge/*/cloud`, `site` for
/// `hub/cloud/*`), `intensity` N float32 values or None, `site_from_sensor` the edge's 4×4 estimate of the
/// sensor's pose in the site frame at `stamp_ns` (None when the frame has none).
#[pyclass(frozen, module = "sitetwin_client")]
pub struct CloudFrame {
    /// Site name.
    #[pyo3(get)]
    site: String,
    /// Source (edge) name.
    #[pyo3(get)]
    source: String,
    /// The frame the points are in.
    #[pyo3(get)]
    frame_id: String,
    /// Per-source sequence number.
    #[pyo3(get)]
    seq: u64,
    /// Capture time, ns since the Unix epoch.
    #[pyo3(get)]
    stamp_ns: i64,
    /// Wall clock when the edge sent it, ns since the Unix epoch.
    #[pyo3(get)]
    sent_unix_ns: i64,
    /// The payload's codec (`QUANT_PREDICT_HUFFMAN`, `QUANT_DELTA_ZSTD`).
    #[pyo3(get)]
    codec: &'static str,
    /// The codec's quantisation step, m: each coordinate is within half of it.
    #[pyo3(get)]
    resolution_m: f64,
    /// Payload bytes (what the frame cost on the wire, less its header).
    #[pyo3(get)]
    payload_bytes: usize,
    /// Points, (N, 3) float32, m.
    #[pyo3(get)]
    xyz: Py<PyArray2<f32>>,
    /// Intensity per point, or None.
    #[pyo3(get)]
    intensity: Option<Py<PyArray1<f32>>>,
    site_from_sensor: Option<Iso3>,
}

#[pymethods]
impl CloudFrame {
    /// The edge's `site_from_sensor` as a 4×4 float64 matrix, or None.
    #[getter]
    fn site_from_sensor<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let Some(pose) = self.site_from_sensor else {
            return Ok(None);
        };
        let m = pose.to_homogeneous();
        let rows: Vec<Vec<f64>> = (0..4)
            .map(|r| (0..4).map(|c| m[(r, c)]).collect())
            .collect();
        Ok(Some(PyArray2::from_vec2(py, &rows)?))
    }

    /// The points in the site frame, (N, 3) float64: `xyz` moved by `site_from_sensor` (the points as
    /// they are when the frame is already in the site frame). Raises `ValueError` for a sensor-frame
    /// cloud without a pose.
    fn xyz_site<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let pose = match (self.site_from_sensor, self.frame_id.as_str()) {
            (Some(p), _) => p,
            (None, "site") => Iso3::identity(),
            (None, frame) => {
                return Err(PyValueError::new_err(format!(
                    "frame {} of {} is in frame {frame:?} and carries no site_from_sensor",
                    self.seq, self.source
                )))
            }
        };
        let xyz = self.xyz.bind(py).readonly();
        let flat = xyz.as_slice()?;
        let mut out = Vec::with_capacity(flat.len());
        for p in flat.chunks_exact(3) {
            let q = pose * nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            out.extend([q.x, q.y, q.z]);
        }
        PyArray1::from_vec(py, out).reshape([flat.len() / 3, 3])
    }

    /// Points in the frame.
    fn __len__(&self, py: Python<'_>) -> usize {
        self.xyz.bind(py).shape()[0]
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "CloudFrame(source={:?}, seq={}, stamp_ns={}, frame_id={:?}, points={})",
            self.source,
            self.seq,
            self.stamp_ns,
            self.frame_id,
            self.__len__(py)
        )
    }
}

/// Decodes the bytes of one `CloudFrame` sample (`edge/<source>/cloud` or `hub/cloud/<source>`), payload
/// included. Raises `DecodeError` for bytes that are not a frame of this schema major, or whose payload
/// does not decode to the points the header announces.
#[pyfunction]
pub fn decode_cloud_frame(py: Python<'_>, data: &[u8]) -> PyResult<CloudFrame> {
    let frame = msg::CloudFrame::decode(data).map_err(decode_error)?;
    let cloud = py
        .detach(|| frame.points())
        .map_err(|e| decode_error(format!("frame {} of {}: {e}", frame.seq, frame.source)))?;
    let n = cloud.xyz.len();
    let flat: Vec<f32> = cloud.xyz.iter().flatten().copied().collect();
    let xyz = PyArray1::from_vec(py, flat).reshape([n, 3])?.unbind();
    let intensity = cloud.intensity.map(|v| PyArray1::from_vec(py, v).unbind());
    Ok(CloudFrame {
        codec: match frame.codec.id {
            CodecId::QuantDeltaZstd => "QUANT_DELTA_ZSTD",
            CodecId::QuantPredictHuffman => "QUANT_PREDICT_HUFFMAN",
        },
        resolution_m: frame.codec.resolution_m,
        payload_bytes: frame.payload.len(),
        site: frame.site,
        source: frame.source,
        frame_id: frame.frame_id,
        seq: frame.seq,
        stamp_ns: frame.stamp_ns,
        sent_unix_ns: frame.sent_unix_ns,
        xyz,
        intensity,
        site_from_sensor: frame.site_from_sensor,
    })
}

/// A 4×4 rigid transform as an isometry; refuses a matrix whose rotation is not orthonormal (1e-6) or
/// whose last row is not (0, 0, 0, 1).
fn isometry(m: &PyReadonlyArray2<'_, f64>) -> PyResult<Iso3> {
    let a = m.as_array();
    if a.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!(
            "site_from_sensor must be 4x4, not {:?}",
            a.shape()
        )));
    }
    let r = nalgebra::Matrix3::from_fn(|i, j| a[[i, j]]);
    let orthonormal = (r.transpose() * r - nalgebra::Matrix3::identity()).amax() < 1e-6
        && (r.determinant() - 1.0).abs() < 1e-6;
    let last_row = [a[[3, 0]], a[[3, 1]], a[[3, 2]], a[[3, 3]]] == [0.0, 0.0, 0.0, 1.0];
    if !orthonormal || !last_row || a.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(
            "site_from_sensor is not a rigid transform (orthonormal rotation, last row 0 0 0 1)",
        ));
    }
    let rotation = nalgebra::UnitQuaternion::from_matrix(&r);
    let translation = nalgebra::Translation3::new(a[[0, 3]], a[[1, 3]], a[[2, 3]]);
    Ok(Iso3::from_parts(translation, rotation))
}

/// The bytes of a `CloudFrame` holding `xyz` ((N, 3) float32, m, in `frame_id`) and `intensity` (N
/// float32 or None), compressed with `codec` at `resolution_m` (`intensity_bits` 8 or 0), for a source of
/// your own (a fixed LiDAR mast written in Python) to put on `edge/<source>/cloud`. `sent_unix_ns`
/// defaults to now. Raises `ValueError` for arrays of the wrong shape and points the codec cannot hold.
#[pyfunction]
#[pyo3(signature = (site, source, seq, stamp_ns, xyz, intensity=None, frame_id="sensor",
    resolution_m=0.01, intensity_bits=8, site_from_sensor=None, codec="QUANT_PREDICT_HUFFMAN",
    sent_unix_ns=None))]
#[allow(clippy::too_many_arguments)]
pub fn encode_cloud_frame<'py>(
    py: Python<'py>,
    site: &str,
    source: &str,
    seq: u64,
    stamp_ns: i64,
    xyz: PyReadonlyArray2<'py, f32>,
    intensity: Option<PyReadonlyArray1<'py, f32>>,
    frame_id: &str,
    resolution_m: f64,
    intensity_bits: u8,
    site_from_sensor: Option<PyReadonlyArray2<'py, f64>>,
    codec: &str,
    sent_unix_ns: Option<i64>,
) -> PyResult<Bound<'py, PyBytes>> {
    let a = xyz.as_array();
    if a.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "xyz must be (N, 3), not {:?}",
            a.shape()
        )));
    }
    let points: Vec<[f32; 3]> = a.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let intensity = match intensity {
        Some(i) if i.len() != points.len() => {
            return Err(PyValueError::new_err(format!(
                "{} intensities for {} points",
                i.len(),
                points.len()
            )))
        }
        Some(i) => Some(i.as_array().to_vec()),
        None => None,
    };
    let id = match codec {
        "QUANT_PREDICT_HUFFMAN" => CodecId::QuantPredictHuffman,
        "QUANT_DELTA_ZSTD" => CodecId::QuantDeltaZstd,
        other => {
            return Err(PyValueError::new_err(format!(
                "no codec {other:?}; the codecs are QUANT_PREDICT_HUFFMAN, QUANT_DELTA_ZSTD"
            )))
        }
    };
    let pose = site_from_sensor.as_ref().map(isometry).transpose()?;
    let spec = CodecSpec {
        id,
        resolution_m,
        intensity_bits,
    };
    let cloud = PointCloud {
        xyz: points,
        intensity,
    };
    let bytes = py
        .detach(|| {
            let mut frame = msg::CloudFrame::with_cloud(
                site, source, frame_id, seq, stamp_ns, &cloud, spec, pose,
            )?;
            frame.sent_unix_ns = sent_unix_ns.unwrap_or_else(unix_now_ns);
            Ok::<_, sitetwin_proto::codec::CodecError>(frame.encode())
        })
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(PyBytes::new(py, &bytes))
}

fn unix_now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}
