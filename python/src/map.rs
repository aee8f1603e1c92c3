//! The hub's map tiles (full, in a query reply; or compact updates on `hub/map/<group>/*`) as numpy
//! arrays, and a replica that applies them the way `sitetwin_proto::msg::MapReplica` does.

use crate::decode_error;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use sitetwin_core::elevation::SiteRect;
use sitetwin_core::grid::TileKey;
use sitetwin_proto::msg::{self, Applied, LayerData, MapLayer, MapQuery, MapQueryReply};
use sitetwin_proto::WireMessage;
use std::collections::BTreeMap;

/// One tile of one layer group.
///
/// A full tile (`base_revision` None: a query reply, a replica's tile) has each layer as a
/// (tile_cells, tile_cells) array, row = y, column = x, NaN (floats) or 0 where unobserved. An update
/// lists `cells` (row-major indexes, ascending, uint32) and each layer holds one value per listed cell;
/// it applies on `base_revision` (0: the empty tile).
#[pyclass(frozen, module = "sitetwin_client")]
pub struct MapTile {
    /// Site name.
    #[pyo3(get)]
    site: String,
    /// Layer group (`elevation`, `surface`, `detail`, `overview`; a query reply's tiles: `elevation`).
    #[pyo3(get)]
    group: String,
    /// Tile column.
    #[pyo3(get)]
    ix: i32,
    /// Tile row.
    #[pyo3(get)]
    iy: i32,
    /// Cell edge, m.
    #[pyo3(get)]
    cell_size_m: f64,
    /// Cells along a tile edge.
    #[pyo3(get)]
    tile_cells: u32,
    /// Capture time of the newest point in the tile (or in the listed cells), ns since the Unix epoch.
    #[pyo3(get)]
    stamp_ns: i64,
    /// The tile's revision.
    #[pyo3(get)]
    revision: u64,
    /// The revision an update applies on; None for a full tile.
    #[pyo3(get)]
    base_revision: Option<u64>,
    /// The listed cells of an update; None for a full tile.
    #[pyo3(get)]
    cells: Option<Py<PyArray1<u32>>>,
    /// Layer name (`height_m`, `variance_m2`, `count`, `last_update_ns`, …) → values.
    #[pyo3(get)]
    layers: Py<PyDict>,
    /// The sources `last_source` indexes.
    #[pyo3(get)]
    source_names: Vec<String>,
}

#[pymethods]
impl MapTile {
    /// The tile's site rectangle `(min_x_m, min_y_m, max_x_m, max_y_m)`.
    fn extent_m(&self) -> (f64, f64, f64, f64) {
        extent(self.ix, self.iy, self.cell_size_m, self.tile_cells)
    }

    fn __repr__(&self) -> String {
        format!(
            "MapTile(group={:?}, ix={}, iy={}, revision={}, base_revision={:?})",
            self.group, self.ix, self.iy, self.revision, self.base_revision
        )
    }
}

fn extent(ix: i32, iy: i32, cell_size_m: f64, tile_cells: u32) -> (f64, f64, f64, f64) {
    let size = cell_size_m * f64::from(tile_cells);
    let (x, y) = (f64::from(ix) * size, f64::from(iy) * size);
    (x, y, x + size, y + size)
}

fn layer_array<'py>(
    py: Python<'py>,
    data: &LayerData,
    side: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    fn shaped<'py, T: numpy::Element>(
        py: Python<'py>,
        v: &[T],
        side: Option<usize>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let a = PyArray1::from_slice(py, v);
        Ok(match side {
            Some(n) => a.reshape([n, n])?.into_any(),
            None => a.into_any(),
        })
    }
    match data {
        LayerData::F32(v) => shaped(py, v, side),
        LayerData::U32(v) => shaped(py, v, side),
        LayerData::I64(v) => shaped(py, v, side),
    }
}

/// The Python view of a decoded tile.
pub(crate) fn to_py(py: Python<'_>, t: &msg::MapTile) -> PyResult<MapTile> {
    let side = t.spec.tile_cells as usize;
    let layers = PyDict::new(py);
    for l in &t.layers {
        let full = t.delta.is_none() && l.data.len() == side * side;
        layers.set_item(&l.name, layer_array(py, &l.data, full.then_some(side))?)?;
    }
    Ok(MapTile {
        site: t.site.clone(),
        group: t.layer.clone(),
        ix: t.key.ix,
        iy: t.key.iy,
        cell_size_m: t.spec.cell_size_m,
        tile_cells: t.spec.tile_cells,
        stamp_ns: t.stamp_ns,
        revision: t.revision,
        base_revision: t.delta.as_ref().map(|d| d.base_revision),
        cells: t
            .delta
            .as_ref()
            .map(|d| PyArray1::from_slice(py, &d.cells).unbind()),
        layers: layers.unbind(),
        source_names: t.source_names.clone(),
    })
}

/// Decodes the bytes of one `MapTile` sample (`hub/map/<group>/<ix>_<iy>`). Raises `DecodeError`.
#[pyfunction]
pub fn decode_map_tile(py: Python<'_>, data: &[u8]) -> PyResult<MapTile> {
    let tile = py
        .detach(|| msg::MapTile::decode(data))
        .map_err(decode_error)?;
    to_py(py, &tile)
}

/// Decodes a `MapQueryReply` (the answer of a `get` on `hub/map/query`) into its full tiles.
#[pyfunction]
pub fn decode_map_query_reply(py: Python<'_>, data: &[u8]) -> PyResult<Vec<MapTile>> {
    let reply = py
        .detach(|| MapQueryReply::decode(data))
        .map_err(decode_error)?;
    reply.tiles.iter().map(|t| to_py(py, t)).collect()
}

/// The payload of a region query: the cells of the rectangle (site frame, m; max exclusive) at
/// `resolution_m` (0: the map's own cells; else a whole multiple of them), with `layers` (names as in
/// the tiles, e.g. `height_m`; None: all).
#[pyfunction]
#[pyo3(signature = (min_x_m, min_y_m, max_x_m, max_y_m, layers=None, resolution_m=0.0))]
pub fn encode_map_query<'py>(
    py: Python<'py>,
    min_x_m: f64,
    min_y_m: f64,
    max_x_m: f64,
    max_y_m: f64,
    layers: Option<Vec<String>>,
    resolution_m: f64,
) -> PyResult<Bound<'py, PyBytes>> {
    let layers = layers
        .unwrap_or_default()
        .iter()
        .map(|name| {
            MapLayer::parse(name).ok_or_else(|| {
                let known = MapLayer::ALL.map(|l| l.tile_name()).join(", ");
                PyValueError::new_err(format!("no map layer {name:?}; the layers are {known}"))
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    if !(min_x_m < max_x_m && min_y_m < max_y_m) {
        return Err(PyValueError::new_err(format!(
            "the rectangle ({min_x_m}, {min_y_m})–({max_x_m}, {max_y_m}) is empty"
        )));
    }
    let query = MapQuery {
        bbox: SiteRect {
            min_x_m,
            min_y_m,
            max_x_m,
            max_y_m,
        },
        layers,
        resolution_m,
    };
    Ok(PyBytes::new(py, &query.encode()))
}

/// A layer over many tiles and the site position of its south-west corner.
type Mosaic<'py> = (Bound<'py, PyArray2<f64>>, (f64, f64));

/// A copy of one layer group of the hub's map, rebuilt from its updates (and query replies for the
/// bases an update needs), as `sitetwin_proto::msg::MapReplica` does it.
#[pyclass(module = "sitetwin_client")]
#[derive(Default)]
pub struct MapReplica {
    inner: msg::MapReplica,
    /// Tiles an update could not apply on, with the newest base revision one needed.
    pending: BTreeMap<(i32, i32), u64>,
}

fn applied_name(a: Applied) -> &'static str {
    match a {
        Applied::Taken => "taken",
        Applied::Stale => "stale",
        Applied::NeedsBase { .. } => "needs_base",
    }
}

#[pymethods]
impl MapReplica {
    #[new]
    fn new() -> Self {
        Self::default()
    }

    /// Applies the bytes of one `MapTile` sample; returns `"taken"`, `"stale"` (not newer than what is
    /// held) or `"needs_base"` (it applies on a revision not held: `pending()` lists the tile for a
    /// region query). Raises `DecodeError` for bytes that are not a tile.
    fn apply(&mut self, py: Python<'_>, data: &[u8]) -> PyResult<&'static str> {
        let tile = py
            .detach(|| msg::MapTile::decode(data))
            .map_err(decode_error)?;
        Ok(applied_name(self.take(&tile)))
    }

    /// Applies every tile of a `MapQueryReply`'s bytes (at the map's resolution); returns how many
    /// were taken.
    fn apply_reply(&mut self, py: Python<'_>, data: &[u8]) -> PyResult<usize> {
        let reply = py
            .detach(|| MapQueryReply::decode(data))
            .map_err(decode_error)?;
        Ok(reply
            .tiles
            .iter()
            .filter(|t| self.take(t) == Applied::Taken)
            .count())
    }

    /// The tiles updates could not apply on, as `(ix, iy, base_revision)`, and forgets them: query
    /// each tile's extent (`extent_m`) and `apply_reply` the answer.
    fn pending(&mut self) -> Vec<(i32, i32, u64)> {
        let held = &self.inner;
        std::mem::take(&mut self.pending)
            .into_iter()
            .filter(|&((ix, iy), base)| {
                held.get(TileKey { ix, iy }).map_or(0, |t| t.revision) < base
            })
            .map(|((ix, iy), base)| (ix, iy, base))
            .collect()
    }

    /// The extent `(min_x_m, min_y_m, max_x_m, max_y_m)` of tile (ix, iy) on the replica's grid; None
    /// before the first tile.
    fn extent_m(&self, ix: i32, iy: i32) -> Option<(f64, f64, f64, f64)> {
        self.inner
            .spec()
            .map(|s| extent(ix, iy, s.cell_size_m, s.tile_cells))
    }

    /// The full tile (ix, iy), or None.
    fn tile(&self, py: Python<'_>, ix: i32, iy: i32) -> PyResult<Option<MapTile>> {
        self.inner
            .get(TileKey { ix, iy })
            .map(|t| to_py(py, t))
            .transpose()
    }

    /// The revision held for tile (ix, iy); 0 for none.
    fn revision(&self, ix: i32, iy: i32) -> u64 {
        self.inner.get(TileKey { ix, iy }).map_or(0, |t| t.revision)
    }

    /// The keys `(ix, iy)` of the tiles held, ascending.
    fn keys(&self) -> Vec<(i32, i32)> {
        let mut keys: Vec<_> = self.inner.tiles().map(|t| (t.key.ix, t.key.iy)).collect();
        keys.sort_unstable();
        keys
    }

    /// The grid `(cell_size_m, tile_cells)` of the tiles held; None before the first.
    #[getter]
    fn spec(&self) -> Option<(f64, u32)> {
        self.inner.spec().map(|s| (s.cell_size_m, s.tile_cells))
    }

    /// Cells with a height (`height_m` not NaN), over every tile held.
    fn observed_cells(&self) -> usize {
        self.inner
            .tiles()
            .filter_map(|t| match t.layer("height_m") {
                Some(LayerData::F32(h)) => Some(h.iter().filter(|v| v.is_finite()).count()),
                _ => None,
            })
            .sum()
    }

    /// One layer over every tile held as one float64 array, row = y from the south, column = x from the
    /// west, NaN where no tile or no value; with the site position of its south-west corner:
    /// `(array, (min_x_m, min_y_m))`. None before the first tile.
    #[pyo3(signature = (layer="height_m"))]
    fn mosaic<'py>(&self, py: Python<'py>, layer: &str) -> PyResult<Option<Mosaic<'py>>> {
        let (Some(spec), Some(keys)) = (self.inner.spec(), self.key_range()) else {
            return Ok(None);
        };
        let n = spec.tile_cells as usize;
        let ((x0, y0), (x1, y1)) = keys;
        let cols = (x1 - x0 + 1) as usize * n;
        let rows = (y1 - y0 + 1) as usize * n;
        let mut out = vec![f64::NAN; rows * cols];
        for t in self.inner.tiles() {
            let Some(data) = t.layer(layer) else { continue };
            let (tx, ty) = ((t.key.ix - x0) as usize * n, (t.key.iy - y0) as usize * n);
            for cell in 0..n * n {
                let v = match data {
                    LayerData::F32(v) => v.get(cell).map(|&x| f64::from(x)),
                    LayerData::U32(v) => v.get(cell).map(|&x| f64::from(x)),
                    LayerData::I64(v) => v.get(cell).map(|&x| x as f64),
                };
                let (r, c) = (ty + cell / n, tx + cell % n);
                out[r * cols + c] = v.unwrap_or(f64::NAN);
            }
        }
        let (min_x, min_y, _, _) = extent(x0, y0, spec.cell_size_m, spec.tile_cells);
        Ok(Some((
            PyArray1::from_vec(py, out).reshape([rows, cols])?,
            (min_x, min_y),
        )))
    }

    /// Tiles held.
    fn __len__(&self) -> usize {
        self.inner.tiles().count()
    }
}

impl MapReplica {
    fn take(&mut self, tile: &msg::MapTile) -> Applied {
        let applied = self.inner.apply(tile);
        if let Applied::NeedsBase { base, .. } = applied {
            let e = self.pending.entry((tile.key.ix, tile.key.iy)).or_default();
            *e = (*e).max(base);
        }
        applied
    }

    fn key_range(&self) -> Option<((i32, i32), (i32, i32))> {
        self.inner.tiles().fold(None, |r, t| {
            let (x, y) = (t.key.ix, t.key.iy);
            Some(match r {
                None => ((x, y), (x, y)),
                Some(((a, b), (c, d))) => ((a.min(x), b.min(y)), (c.max(x), d.max(y))),
            })
        })
    }
}
