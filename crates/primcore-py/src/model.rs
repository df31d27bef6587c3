//! `HmmModel`: a fitted model, its parameters, decoding and serialisation.

use crate::prelude::*;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
};
use primcore::decode::{Beam, PathDecoder};
use primcore::hmm::Model;
use primcore::interrupt::Interrupt;
use primcore::serial::ModelParts;
use primcore::Result as CoreResult;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The merged HMM (a fitted primcore model).
#[pyclass(module = "primitives._primcore", frozen)]
pub(crate) struct HmmModel {
    pub(crate) inner: Model,
    /// The model compiled for decoding, on the first `decode` (the model never changes).
    decoder: std::sync::OnceLock<primcore::decode::ModelDecoder>,
}

impl HmmModel {
    pub(crate) fn new(inner: Model) -> Self {
        HmmModel {
            inner,
            decoder: std::sync::OnceLock::new(),
        }
    }

    /// The compiled decoder, built once.
    fn decoder(&self) -> CoreResult<&primcore::decode::ModelDecoder> {
        if let Some(d) = self.decoder.get() {
            return Ok(d);
        }
        let built = primcore::decode::ModelDecoder::new(&self.inner)?;
        Ok(self.decoder.get_or_init(|| built))
    }
}

#[pymethods]
impl HmmModel {
    #[getter]
    fn n_states(&self) -> usize {
        self.inner.n_states()
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.d
    }

    /// Means (N, d); for mixture states the moment-matched mean.
    fn means<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let d = self.inner.d;
        let v: Vec<f64> = self
            .inner
            .states
            .iter()
            .flat_map(|s| s.moments().0)
            .collect();
        PyArray1::from_vec(py, v).reshape([self.inner.n_states(), d])
    }

    /// Covariances (N, d, d); for mixture states the moment-matched covariance.
    fn covars<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let d = self.inner.d;
        let mut v = Vec::with_capacity(self.inner.n_states() * d * d);
        for s in &self.inner.states {
            let c = s.moments().1;
            for r in 0..d {
                for k in 0..d {
                    v.push(c[(r, k)]);
                }
            }
        }
        PyArray1::from_vec(py, v).reshape([self.inner.n_states(), d, d])
    }

    /// Transition probabilities in COO form: (rows, cols, probabilities).
    #[allow(clippy::type_complexity)]
    fn transitions<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<f64>>,
    ) {
        let (mut r, mut c, mut p) = (Vec::new(), Vec::new(), Vec::new());
        for (i, row) in self.inner.transition_rows().into_iter().enumerate() {
            for (j, pr) in row {
                r.push(i as i64);
                c.push(j as i64);
                p.push(pr);
            }
        }
        (r.into_pyarray(py), c.into_pyarray(py), p.into_pyarray(py))
    }

    /// Start probabilities (N,).
    fn startprob<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut v = vec![0.0; self.inner.n_states()];
        for (i, p) in self.inner.start_probs() {
            v[i] = p;
        }
        v.into_pyarray(py)
    }

    /// Label set (sequence types) of every state.
    fn labels(&self) -> Vec<Vec<usize>> {
        self.inner
            .states
            .iter()
            .map(|s| s.labels.iter().copied().collect())
            .collect()
    }

    /// Viterbi decoding: (ln P(x, path), state per frame) for each sequence, in parallel;
    /// `beam` (nats) prunes states that far below the best (infinite: exact).
    #[pyo3(signature = (xs, beam=f64::INFINITY))]
    fn decode<'py>(
        &self,
        py: Python<'py>,
        xs: Vec<PyReadonlyArray2<'py, f64>>,
        beam: f64,
    ) -> PyResult<Vec<(f64, Bound<'py, PyArray1<i64>>)>> {
        let beam = Beam::new(beam).map_err(PyPrimError)?;
        let raw = slices(&xs)?;
        let one = |stop: &dyn Interrupt| {
            primcore::fit::decode_many_compiled(self.decoder()?, &seqs(&raw)?, beam, stop)
        };
        let out = if raw.len() > 1 {
            run_watched(py, one)?
        } else {
            run_interruptible(py, one)?
        };
        Ok(out
            .into_iter()
            .map(|d| (d.logprob, path_array(py, d.path)))
            .collect())
    }

    /// Decoding constrained to the given valid state paths: for each sequence
    /// (index of the best path or -1, ln P(x, path), state per frame). Emissions are
    /// evaluated only for the decoding states alive at each frame; `beam` (nats) prunes the
    /// states that far below the best (infinite: exact).
    #[pyo3(signature = (xs, paths, beam=f64::INFINITY))]
    #[allow(clippy::type_complexity)]
    fn decode_paths<'py>(
        &self,
        py: Python<'py>,
        xs: Vec<PyReadonlyArray2<'py, f64>>,
        paths: Vec<Vec<usize>>,
        beam: f64,
    ) -> PyResult<Vec<(i64, f64, Bound<'py, PyArray1<i64>>)>> {
        let dec = run(py, || PathDecoder::new(&self.inner, &paths))?;
        ValidPathDecoder { inner: dec }.decode(py, xs, beam)
    }

    /// The stream recogniser of `paths` (see primcore::stream): `prior` ln prior per path,
    /// `state_prim` (primitive, position) per state, p_continue, beam (nats), max_lag (frames).
    #[pyo3(signature = (paths, prior, state_prim, *, p_continue, beam, max_lag))]
    #[allow(clippy::too_many_arguments)]
    fn stream_spec(
        &self,
        py: Python<'_>,
        paths: Vec<Vec<usize>>,
        prior: Option<Vec<f64>>,
        state_prim: Vec<(u32, u32)>,
        p_continue: f64,
        beam: f64,
        max_lag: usize,
    ) -> PyResult<StreamSpec> {
        let inner = run(py, || {
            let dec = match prior {
                None => PathDecoder::new(&self.inner, &paths),
                Some(p) => PathDecoder::with_prior(&self.inner, &paths, p),
            }?;
            primcore::stream::StreamSpec::new(dec, state_prim, p_continue, beam, max_lag)
        })?;
        Ok(StreamSpec {
            inner: std::sync::Arc::new(inner),
        })
    }

    /// The grammar-constrained decoder for `paths`, compiled once (see ValidPathDecoder);
    /// `prior`: ln prior probability of each path, for maximum a posteriori decoding.
    #[pyo3(signature = (paths, prior=None))]
    fn path_decoder(
        &self,
        py: Python<'_>,
        paths: Vec<Vec<usize>>,
        prior: Option<Vec<f64>>,
    ) -> PyResult<ValidPathDecoder> {
        let inner = run(py, || match prior {
            None => PathDecoder::new(&self.inner, &paths),
            Some(p) => PathDecoder::with_prior(&self.inner, &paths, p),
        })?;
        Ok(ValidPathDecoder { inner })
    }

    /// Approximate recognition (Sec. 5.5.1): for each sequence the pieces
    /// (start, stop, matched states) it splits into.
    #[pyo3(signature = (xs, cover, *, theta, shift_cols, origin, floors=None))]
    #[allow(clippy::type_complexity, clippy::too_many_arguments)]
    fn approximate<'py>(
        &self,
        py: Python<'py>,
        xs: Vec<PyReadonlyArray2<'py, f64>>,
        cover: CoverArgs,
        theta: f64,
        shift_cols: Vec<usize>,
        origin: Vec<f64>,
        floors: Option<Vec<f64>>,
    ) -> PyResult<Vec<Vec<(usize, usize, Vec<usize>)>>> {
        let cover = cover.config(0, 0)?;
        let cfg = primcore::recognise::ApproxConfig {
            cover,
            theta,
            floors,
            shift_cols,
            origin,
        };
        let raw = slices(&xs)?;
        let model = &self.inner;
        run_interruptible(py, |stop| {
            seqs(&raw)?
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    primcore::seq::validate(std::slice::from_ref(s), 1)
                        .and_then(|_| primcore::recognise::approximate_with(model, *s, &cfg, stop))
                        .map(|ps| {
                            ps.into_iter()
                                .map(|p| (p.start, p.stop, p.states))
                                .collect()
                        })
                        .map_err(|e| e.for_sequence(i))
                })
                .collect::<CoreResult<Vec<_>>>()
        })
    }

    /// Merges more sequences into a copy of the model (the original is unchanged):
    /// (new model, new id of every old state, assigned state paths, new-type flags, types).
    #[pyo3(signature = (xs, cover, *, n_augment, seed, theta))]
    #[allow(clippy::type_complexity)]
    fn partial_fit<'py>(
        &self,
        py: Python<'py>,
        xs: Vec<PyReadonlyArray2<'py, f64>>,
        cover: CoverArgs,
        n_augment: usize,
        seed: u64,
        theta: f64,
    ) -> PyResult<(
        HmmModel,
        Vec<usize>,
        Vec<Vec<usize>>,
        Vec<bool>,
        Vec<Vec<usize>>,
    )> {
        let cover = cover.config(n_augment, seed)?;
        let raw = slices(&xs)?;
        let model = &self.inner;
        let up = run_interruptible(py, |stop| {
            primcore::fit::partial_fit_with(model, &seqs(&raw)?, &cover, theta, stop)
        })?;
        Ok((
            HmmModel::new(up.model),
            up.renumber,
            up.paths,
            up.outcomes.iter().map(|o| o.new_type).collect(),
            up.outcomes
                .iter()
                .map(|o| o.types.iter().copied().collect())
                .collect(),
        ))
    }

    /// Plain arrays of the model (for pickling and saving).
    fn to_parts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.to_parts();
        let out = PyDict::new(py);
        out.set_item("d", p.d)?;
        out.set_item("rule", p.rule)?;
        out.set_item("min_covar", p.min_covar)?;
        out.set_item("n_types", p.n_types)?;
        out.set_item("state_n", p.state_n)?;
        out.set_item("state_labels", p.state_labels)?;
        out.set_item("rank", p.rank)?;
        out.set_item("comp_state", p.comp_state)?;
        out.set_item("comp_weight", p.comp_weight.into_pyarray(py))?;
        out.set_item("comp_mean", p.comp_mean.into_pyarray(py))?;
        out.set_item("comp_cov", p.comp_cov.into_pyarray(py))?;
        out.set_item("trans", p.trans)?;
        out.set_item("start", p.start)?;
        Ok(out)
    }

    /// Rebuilds a model from `to_parts` output; damaged parts raise ModelFormatError.
    #[staticmethod]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (*, d, rule, min_covar, n_types, state_n, state_labels, rank, comp_state, comp_weight, comp_mean, comp_cov, trans, start))]
    fn from_parts(
        py: Python<'_>,
        d: usize,
        rule: String,
        min_covar: f64,
        n_types: usize,
        state_n: Vec<usize>,
        state_labels: Vec<Vec<usize>>,
        rank: Vec<usize>,
        comp_state: Vec<usize>,
        comp_weight: PyReadonlyArray1<'_, f64>,
        comp_mean: PyReadonlyArray1<'_, f64>,
        comp_cov: PyReadonlyArray1<'_, f64>,
        trans: Vec<(usize, usize, f64)>,
        start: Vec<(usize, f64)>,
    ) -> PyResult<HmmModel> {
        let vecf = |a: &PyReadonlyArray1<'_, f64>| {
            a.to_vec()
                .map_err(|e| raise(Class::ModelFormat, e.to_string()))
        };
        let parts = ModelParts {
            d,
            rule,
            min_covar,
            n_types,
            state_n,
            state_labels,
            rank,
            comp_state,
            comp_weight: vecf(&comp_weight)?,
            comp_mean: vecf(&comp_mean)?,
            comp_cov: vecf(&comp_cov)?,
            trans,
            start,
        };
        let inner = run(py, || Model::from_parts(&parts))?;
        Ok(HmmModel::new(inner))
    }
}
