//! `ValidPathDecoder`: decoding constrained to the valid state paths.

use crate::prelude::*;
use numpy::{PyArray1, PyReadonlyArray2};
use primcore::decode::{Beam, PathDecoder};
use primcore::interrupt::Interrupt;
use pyo3::prelude::*;

/// The grammar-constrained decoder of a model and a set of valid state paths
/// (primcore::decode::PathDecoder), compiled once and reused for every call.
#[pyclass(module = "primitives._primcore", frozen)]
pub(crate) struct ValidPathDecoder {
    pub(crate) inner: PathDecoder,
}

#[pymethods]
impl ValidPathDecoder {
    #[getter]
    pub(crate) fn n_nodes(&self) -> usize {
        self.inner.n_nodes()
    }

    /// For each (T, d) sequence: (index of the best valid path or -1, ln P(x, path), HMM
    /// state per frame). `beam` (nats) prunes decoding states that far below the best and
    /// evaluates emissions only for the states alive (infinite: exact).
    #[pyo3(signature = (xs, beam=f64::INFINITY))]
    #[allow(clippy::type_complexity)]
    pub(crate) fn decode<'py>(
        &self,
        py: Python<'py>,
        xs: Vec<PyReadonlyArray2<'py, f64>>,
        beam: f64,
    ) -> PyResult<Vec<(i64, f64, Bound<'py, PyArray1<i64>>)>> {
        let beam = Beam::new(beam).map_err(PyPrimError)?;
        let raw = slices(&xs)?;
        let dec = &self.inner;
        let one = |stop: &dyn Interrupt| {
            let ss = seqs(&raw)?;
            primcore::batch::par_map(
                ss.len(),
                |i| {
                    primcore::seq::validate(std::slice::from_ref(&ss[i]), 1)
                        .and_then(|_| dec.decode(ss[i], beam))
                        .map_err(|e| e.for_sequence(i))
                },
                stop,
            )
        };
        // a thread per call costs ~50 us: batches only, and only when there is real work
        let frames: usize = raw.iter().map(|r| r.1).sum();
        let out = if raw.len() > 1 && frames * dec.n_nodes() > 1 << 20 {
            run_watched(py, one)?
        } else {
            run_interruptible(py, one)?
        };
        Ok(out
            .into_iter()
            .map(|r| match r {
                Some((w, d)) => (w as i64, d.logprob, path_array(py, d.path)),
                None => (-1, f64::NEG_INFINITY, path_array(py, Vec::new())),
            })
            .collect())
    }
}
