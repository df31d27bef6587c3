//! Online recognition: `StreamSpec` (compiled once) and `OnlineStream` (one per stream).

use crate::prelude::*;
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;

/// A stream recogniser's fixed part (primcore::stream::StreamSpec), shared by its streams.
#[pyclass(module = "primitives._primcore", frozen)]
pub(crate) struct StreamSpec {
    pub(crate) inner: std::sync::Arc<primcore::stream::StreamSpec>,
}

pub(crate) type RawEvent = (&'static str, i64, u64, u64, f64, u64);

pub(crate) fn events_to_py(events: Vec<primcore::stream::Event>) -> Vec<RawEvent> {
    events
        .into_iter()
        .map(|e| {
            let kind = match e.kind {
                primcore::stream::EventKind::Primitive => "primitive",
                primcore::stream::EventKind::Action => "action",
            };
            let id = if e.id == u32::MAX { -1 } else { e.id as i64 };
            (kind, id, e.start, e.stop, e.logprob, e.observed)
        })
        .collect()
}

#[pymethods]
impl StreamSpec {
    /// A new, empty stream.
    fn open(&self) -> OnlineStream {
        OnlineStream {
            inner: primcore::stream::OnlineDecoder::new(std::sync::Arc::clone(&self.inner)),
        }
    }

    /// The offline reference decoding of a whole stream: (kind, id, start, stop, ln p).
    #[allow(clippy::type_complexity)]
    fn decode_offline(
        &self,
        py: Python<'_>,
        x: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Vec<RawEvent>> {
        let (data, t) = frames_of(&x)?;
        let spec = std::sync::Arc::clone(&self.inner);
        let ev = run(py, || primcore::stream::decode_offline(spec, data, t))?;
        Ok(events_to_py(ev))
    }
}

/// One live stream (primcore::stream::OnlineDecoder).
#[pyclass(module = "primitives._primcore")]
pub(crate) struct OnlineStream {
    pub(crate) inner: primcore::stream::OnlineDecoder,
}

#[pymethods]
impl OnlineStream {
    /// Feeds (T, d) frames; returns the events decided meanwhile.
    #[allow(clippy::type_complexity)]
    fn push(&mut self, py: Python<'_>, x: PyReadonlyArray2<'_, f64>) -> PyResult<Vec<RawEvent>> {
        let (data, t) = frames_of(&x)?;
        let inner = &mut self.inner;
        let ev = run(py, || inner.push(data, t))?;
        Ok(events_to_py(ev))
    }

    /// Decides the remaining frames and ends the stream.
    #[allow(clippy::type_complexity)]
    fn close(&mut self, py: Python<'_>) -> PyResult<Vec<RawEvent>> {
        let inner = &mut self.inner;
        let ev = run(py, || inner.close())?;
        Ok(events_to_py(ev))
    }

    #[getter]
    fn frames(&self) -> u64 {
        self.inner.frames()
    }

    #[getter]
    fn decided(&self) -> u64 {
        self.inner.decided()
    }
}
