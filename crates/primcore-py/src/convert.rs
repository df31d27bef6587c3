//! Conversions between NumPy arrays / Python dicts and the core's argument types.

use crate::prelude::*;
use numpy::{
    IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use primcore::covering::{CoverConfig, Covering};
use primcore::seq::Seq;
use primcore::serial::{ChainParts, SegmentParts};
use primcore::{PrimError, Result as CoreResult};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A decoded state path as a NumPy int64 array.
pub(crate) fn path_array(py: Python<'_>, path: Vec<usize>) -> Bound<'_, PyArray1<i64>> {
    path.into_iter()
        .map(|s| s as i64)
        .collect::<Vec<_>>()
        .into_pyarray(py)
}

/// Borrows C-contiguous float64 (T, d) arrays as row-major slices.
pub(crate) fn slices<'a>(
    arrays: &'a [PyReadonlyArray2<'_, f64>],
) -> PyResult<Vec<(&'a [f64], usize, usize)>> {
    arrays
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let shape = a.shape();
            let s = a.as_slice().map_err(|_| {
                raise(
                    Class::InvalidInput,
                    format!("sequence {i}: array must be C-contiguous float64"),
                )
            })?;
            Ok((s, shape[0], shape[1]))
        })
        .collect()
}

pub(crate) fn seqs<'a>(raw: &[(&'a [f64], usize, usize)]) -> CoreResult<Vec<Seq<'a>>> {
    raw.iter()
        .enumerate()
        .map(|(i, (s, t, d))| {
            Seq::new(s, *t, *d).map_err(|e| PrimError::InvalidSequence {
                index: i,
                problem: e.to_string(),
            })
        })
        .collect()
}

/// The covering parameters as the Python side passes them: one mapping with the keys
/// covering, alpha, segment_frames, noise, min_covar, smooth_window, arc_step.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub(crate) struct CoverArgs {
    pub(crate) covering: String,
    pub(crate) alpha: f64,
    pub(crate) segment_frames: usize,
    pub(crate) noise: Vec<f64>,
    pub(crate) min_covar: f64,
    pub(crate) smooth_window: usize,
    pub(crate) arc_step: f64,
    #[pyo3(default)]
    pub(crate) max_frames: usize,
}

impl CoverArgs {
    pub(crate) fn config(self, n_augment: usize, seed: u64) -> PyResult<CoverConfig> {
        let covering = match self.covering.as_str() {
            "arclength" => Covering::ArcLength { alpha: self.alpha },
            "equal" => Covering::Equal {
                frames: self.segment_frames,
            },
            other => {
                return Err(raise(
                    Class::InvalidInput,
                    format!(
                        "invalid parameter `covering`: {other:?}; use \"arclength\" or \"equal\""
                    ),
                ))
            }
        };
        Ok(CoverConfig {
            covering,
            noise: self.noise,
            min_covar: self.min_covar,
            n_augment,
            seed,
            smooth_window: self.smooth_window,
            arc_step: self.arc_step,
            max_frames: self.max_frames,
        })
    }
}

/// Stored covering chains: d, lens, frames, starts, means (flat), covs (flat).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub(crate) struct ChainArgs<'py> {
    pub(crate) d: usize,
    pub(crate) lens: Vec<usize>,
    pub(crate) frames: Vec<usize>,
    pub(crate) starts: Vec<usize>,
    pub(crate) means: PyReadonlyArray1<'py, f64>,
    pub(crate) covs: PyReadonlyArray1<'py, f64>,
}

impl ChainArgs<'_> {
    pub(crate) fn parts(&self) -> PyResult<ChainParts> {
        let vecf = |a: &PyReadonlyArray1<'_, f64>| {
            a.to_vec()
                .map_err(|e| raise(Class::ModelFormat, e.to_string()))
        };
        Ok(ChainParts {
            d: self.d,
            lens: self.lens.clone(),
            frames: self.frames.clone(),
            starts: self.starts.clone(),
            means: vecf(&self.means)?,
            covs: vecf(&self.covs)?,
        })
    }
}

pub(crate) fn chains_dict(py: Python<'_>, p: ChainParts) -> PyResult<Py<PyDict>> {
    let out = PyDict::new(py);
    out.set_item("d", p.d)?;
    out.set_item("lens", p.lens)?;
    out.set_item("frames", p.frames)?;
    out.set_item("starts", p.starts)?;
    out.set_item("means", p.means.into_pyarray(py))?;
    out.set_item("covs", p.covs.into_pyarray(py))?;
    Ok(out.unbind())
}

/// Stored segment statistics: d, lens, n, means (flat), scatter (flat).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub(crate) struct SegmentArgs<'py> {
    pub(crate) d: usize,
    pub(crate) lens: Vec<usize>,
    pub(crate) n: PyReadonlyArray1<'py, f64>,
    pub(crate) means: PyReadonlyArray1<'py, f64>,
    pub(crate) scatter: PyReadonlyArray1<'py, f64>,
}

impl SegmentArgs<'_> {
    pub(crate) fn parts(&self) -> PyResult<SegmentParts> {
        let vecf = |a: &PyReadonlyArray1<'_, f64>| {
            a.to_vec()
                .map_err(|e| raise(Class::ModelFormat, e.to_string()))
        };
        Ok(SegmentParts {
            d: self.d,
            lens: self.lens.clone(),
            n: vecf(&self.n)?,
            means: vecf(&self.means)?,
            scatter: vecf(&self.scatter)?,
        })
    }
}

pub(crate) fn segments_dict(py: Python<'_>, p: SegmentParts) -> PyResult<Py<PyDict>> {
    let out = PyDict::new(py);
    out.set_item("d", p.d)?;
    out.set_item("lens", p.lens)?;
    out.set_item("n", p.n.into_pyarray(py))?;
    out.set_item("means", p.means.into_pyarray(py))?;
    out.set_item("scatter", p.scatter.into_pyarray(py))?;
    Ok(out.unbind())
}

pub(crate) fn frames_of<'a>(x: &'a PyReadonlyArray2<'_, f64>) -> PyResult<(&'a [f64], usize)> {
    let t = x.shape()[0];
    let s = x.as_slice().map_err(|_| {
        raise(
            Class::InvalidInput,
            "frames must be a C-contiguous float64 (T, d) array".into(),
        )
    })?;
    Ok((s, t))
}
