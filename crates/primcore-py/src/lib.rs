//! `primitives._primcore`: pyo3 glue over primcore. Each function converts arguments,
//! releases the GIL around the core call, catches panics, and converts results; no
//! algorithm lives here.

mod error;

use error::{raise, Class, PyPrimError};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use primcore::covering::{CoverConfig, Covering};
use primcore::fit::{FitConfig, Fitted};
use primcore::hmm::Model;
use primcore::interrupt::Interrupt;
use primcore::pool::PoolConfig;
use primcore::profile::ProfileConfig;
use primcore::seq::Seq;
use primcore::serial::{ChainParts, ModelParts, SegmentParts};
use primcore::viterbi::{Beam, PathDecoder};
use primcore::{PrimError, Result as CoreResult};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Checks for Ctrl-C from inside a detached computation, at most every 20 ms; keeps the
/// `KeyboardInterrupt` raised by the signal handler to re-raise it afterwards.
struct Signals {
    last: Mutex<Instant>,
    error: Mutex<Option<PyErr>>,
}

impl Signals {
    fn new() -> Self {
        Self {
            last: Mutex::new(Instant::now()),
            error: Mutex::new(None),
        }
    }
}

impl Interrupt for Signals {
    fn interrupted(&self) -> bool {
        match self.last.lock() {
            Ok(mut last) if last.elapsed() >= Duration::from_millis(20) => *last = Instant::now(),
            _ => return false,
        }
        Python::attach(|py| match py.check_signals() {
            Ok(()) => false,
            Err(e) => {
                if let Ok(mut slot) = self.error.lock() {
                    *slot = Some(e);
                }
                true
            }
        })
    }
}

/// [`run`] for long computations that can be interrupted with Ctrl-C: `f` gets the
/// [`Interrupt`] to ask, and an interruption re-raises the `KeyboardInterrupt`.
fn run_interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&dyn Interrupt) -> CoreResult<T> + Send,
) -> PyResult<T> {
    let signals = Signals::new();
    match detached(py, || f(&signals)) {
        Ok(v) => Ok(v),
        Err(Failure::Core(PrimError::Interrupted)) => {
            match signals.error.lock().ok().and_then(|mut s| s.take()) {
                Some(kbd) => Err(kbd),
                None => Err(Failure::Core(PrimError::Interrupted).into()),
            }
        }
        Err(e) => Err(e.into()),
    }
}

/// An interrupt flag worker threads can read; set by the thread that watches the signals.
struct Flag(std::sync::atomic::AtomicBool);

impl Interrupt for Flag {
    fn interrupted(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// [`run_interruptible`] for work spread over threads (primcore::batch): Python handles
/// signals only on the main thread, so `f` runs on a helper thread while this thread checks
/// for Ctrl-C every 10 ms and raises the flag the workers poll.
fn run_watched<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&dyn Interrupt) -> CoreResult<T> + Send,
) -> PyResult<T> {
    let flag = Flag(std::sync::atomic::AtomicBool::new(false));
    let mut kbd: Option<PyErr> = None;
    let out = run(py, || {
        std::thread::scope(|scope| {
            let watcher = std::thread::current();
            let flag = &flag;
            let worker = scope.spawn(move || {
                let r = catch_unwind(AssertUnwindSafe(|| f(flag)));
                watcher.unpark(); // wake the watcher now rather than at its next tick
                r
            });
            while !worker.is_finished() {
                std::thread::park_timeout(Duration::from_millis(10));
                if worker.is_finished() {
                    break;
                }
                if kbd.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        kbd = Some(e);
                        flag.0.store(true, std::sync::atomic::Ordering::Relaxed);
                    }
                }
            }
            match worker.join() {
                Ok(Ok(r)) => r,
                // re-raise the worker's panic here, where `run` catches it
                Ok(Err(p)) | Err(p) => std::panic::resume_unwind(p),
            }
        })
    });
    match (out, kbd) {
        (Err(_), Some(k)) => Err(k),
        (other, _) => other,
    }
}

/// What a detached core call can end with besides a result.
enum Failure {
    Core(PrimError),
    /// A panic of the core, with its message: always a bug of ours.
    Panic(String),
}

impl From<Failure> for PyErr {
    fn from(f: Failure) -> PyErr {
        match f {
            Failure::Core(e) => PyPrimError(e).into(),
            Failure::Panic(what) => raise(
                Class::Primitives,
                format!(
                    "internal error in primitives ({what}); this is a bug, please report it \
                     with the call and the data that raised it"
                ),
            ),
        }
    }
}

/// Runs `f` without the GIL, catching a panic.
fn detached<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> CoreResult<T> + Send,
) -> Result<T, Failure> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(Failure::Core(e)),
        Err(p) => Err(Failure::Panic(
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown".into()),
        )),
    }
}

/// Runs `f` without the GIL and turns both core errors and panics into Python exceptions.
fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> CoreResult<T> + Send) -> PyResult<T> {
    detached(py, f).map_err(PyErr::from)
}

/// Borrows C-contiguous float64 (T, d) arrays as row-major slices.
fn slices<'a>(arrays: &'a [PyReadonlyArray2<'_, f64>]) -> PyResult<Vec<(&'a [f64], usize, usize)>> {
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

fn seqs<'a>(raw: &[(&'a [f64], usize, usize)]) -> CoreResult<Vec<Seq<'a>>> {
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

/// Parameters derived from the data (see primcore::defaults).
#[pyfunction]
#[pyo3(signature = (xs, alpha=None, noise=None))]
fn derive_defaults<'py>(
    py: Python<'py>,
    xs: Vec<PyReadonlyArray2<'py, f64>>,
    alpha: Option<f64>,
    noise: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let raw = slices(&xs)?;
    let d = run(py, || {
        let s = seqs(&raw)?;
        primcore::seq::validate(&s, 2)?;
        primcore::defaults::derive(&s, alpha, noise.as_deref())
    })?;
    let out = PyDict::new(py);
    out.set_item("noise_floor", d.noise_floor)?;
    out.set_item("smooth_window", d.smooth_window)?;
    out.set_item("arc_step", d.arc_step)?;
    out.set_item("alpha", d.alpha)?;
    out.set_item("noise", d.noise)?;
    out.set_item("segment_frames", d.segment_frames)?;
    out.set_item("arc_lengths", d.arc_lengths)?;
    Ok(out)
}

/// Symmetric KL divergence (Eq. 4.2) between two Gaussians, in nats.
#[pyfunction]
fn sym_kl(
    py: Python<'_>,
    mean_a: Vec<f64>,
    cov_a: PyReadonlyArray2<'_, f64>,
    mean_b: Vec<f64>,
    cov_b: PyReadonlyArray2<'_, f64>,
) -> PyResult<f64> {
    let d = mean_a.len();
    if mean_b.len() != d || cov_a.shape() != [d, d] || cov_b.shape() != [d, d] {
        return Err(raise(
            Class::InvalidInput,
            "means and covariances must share one dimension".into(),
        ));
    }
    let ca = nalgebra::DMatrix::from_row_slice(
        d,
        d,
        &cov_a
            .to_vec()
            .map_err(|e| raise(Class::InvalidInput, e.to_string()))?,
    );
    let cb = nalgebra::DMatrix::from_row_slice(
        d,
        d,
        &cov_b
            .to_vec()
            .map_err(|e| raise(Class::InvalidInput, e.to_string()))?,
    );
    run(py, || {
        let a = primcore::gaussian::Gaussian::new(mean_a, ca, 0.0)?;
        let b = primcore::gaussian::Gaussian::new(mean_b, cb, 0.0)?;
        Ok(primcore::kl::sym_kl(&a, &b))
    })
}

/// Longest substring common to strings of two different owners (None if there is none).
#[pyfunction]
#[pyo3(signature = (strings, owners=None))]
fn longest_common(
    py: Python<'_>,
    strings: Vec<Vec<u32>>,
    owners: Option<Vec<usize>>,
) -> PyResult<Option<Vec<u32>>> {
    let owners = owners.unwrap_or_else(|| (0..strings.len()).collect());
    if owners.len() != strings.len() {
        return Err(raise(
            Class::InvalidInput,
            "owners must have one entry per string".into(),
        ));
    }
    run(py, || {
        let refs: Vec<&[u32]> = strings.iter().map(|s| s.as_slice()).collect();
        Ok(primcore::lcs::longest_common(&refs, &owners))
    })
}

/// (primitives as state lists, shared flags, primitive path of every input path)
type ExtractionParts = (Vec<Vec<usize>>, Vec<bool>, Vec<Vec<usize>>);

/// Batch primitive extraction: (primitives as state lists, shared flags, primitive paths).
#[pyfunction]
fn extract_primitives(py: Python<'_>, paths: Vec<Vec<usize>>) -> PyResult<ExtractionParts> {
    run(py, || {
        let e = primcore::primitives::extract(&paths);
        Ok((e.primitives, e.shared, e.paths))
    })
}

/// The smoothing window (frames) the defaults give a data set of median length `t_med`
/// (primcore::defaults::smooth_window).
#[pyfunction]
fn smooth_window(t_med: usize) -> usize {
    primcore::defaults::smooth_window(t_med)
}

/// The thesis's LCS extraction (primcore::primitives::extract_lcs) of paths with owners
/// (action types): (primitives, shared flags, primitive paths).
#[pyfunction]
fn extract_primitives_lcs(
    py: Python<'_>,
    paths: Vec<Vec<usize>>,
    owners: Vec<usize>,
) -> PyResult<ExtractionParts> {
    run(py, || {
        let e = primcore::primitives::extract_lcs(&paths, &owners);
        Ok((e.primitives, e.shared, e.paths))
    })
}

/// Gaussian covering of one sequence: (means (K, d), covariances (K, d, d), frame counts).
#[pyfunction]
#[pyo3(signature = (x, cover, *, n_augment=0, seed=0))]
#[allow(clippy::type_complexity)]
fn cover<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    cover: CoverArgs,
    n_augment: usize,
    seed: u64,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray3<f64>>,
    Vec<usize>,
)> {
    let cfg = cover.config(n_augment, seed)?;
    let xs = [x];
    let raw = slices(&xs)?;
    let chain = run(py, || {
        let s = seqs(&raw)?;
        primcore::covering::cover(s[0], &cfg, 0)
    })?;
    let d = raw[0].2;
    let k = chain.states.len();
    let mut means = Vec::with_capacity(k * d);
    let mut covs = Vec::with_capacity(k * d * d);
    for g in &chain.states {
        means.extend_from_slice(g.mean());
        for r in 0..d {
            for c in 0..d {
                covs.push(g.cov()[(r, c)]);
            }
        }
    }
    Ok((
        PyArray1::from_vec(py, means).reshape([k, d])?,
        PyArray1::from_vec(py, covs).reshape([k, d, d])?,
        chain.frames,
    ))
}

/// The covering parameters as the Python side passes them: one mapping with the keys
/// covering, alpha, segment_frames, noise, min_covar, smooth_window, arc_step.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct CoverArgs {
    covering: String,
    alpha: f64,
    segment_frames: usize,
    noise: Vec<f64>,
    min_covar: f64,
    smooth_window: usize,
    arc_step: f64,
    #[pyo3(default)]
    max_frames: usize,
}

impl CoverArgs {
    fn config(self, n_augment: usize, seed: u64) -> PyResult<CoverConfig> {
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

/// The merged HMM (a fitted primcore model).
#[pyclass(module = "primitives._primcore", frozen)]
struct HmmModel {
    inner: Model,
}

/// What `fit_model` and `refit_model` return besides the model.
#[pyclass(module = "primitives._primcore", frozen, get_all)]
struct FitResult {
    model: Py<HmmModel>,
    theta: f64,
    paths: Vec<Vec<usize>>,
    logprob: Vec<f64>,
    new_type: Vec<bool>,
    types: Vec<Vec<usize>>,
    /// The covering chains as plain arrays (see `ChainArgs`).
    chains: Py<PyDict>,
}

/// Stored covering chains: d, lens, frames, starts, means (flat), covs (flat).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct ChainArgs<'py> {
    d: usize,
    lens: Vec<usize>,
    frames: Vec<usize>,
    starts: Vec<usize>,
    means: PyReadonlyArray1<'py, f64>,
    covs: PyReadonlyArray1<'py, f64>,
}

impl ChainArgs<'_> {
    fn parts(&self) -> PyResult<ChainParts> {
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

fn chains_dict(py: Python<'_>, p: ChainParts) -> PyResult<Py<PyDict>> {
    let out = PyDict::new(py);
    out.set_item("d", p.d)?;
    out.set_item("lens", p.lens)?;
    out.set_item("frames", p.frames)?;
    out.set_item("starts", p.starts)?;
    out.set_item("means", p.means.into_pyarray(py))?;
    out.set_item("covs", p.covs.into_pyarray(py))?;
    Ok(out.unbind())
}

fn fit_result(py: Python<'_>, fitted: Fitted, d: usize) -> PyResult<FitResult> {
    let chains = chains_dict(py, ChainParts::from_chains(d, &fitted.chains))?;
    Ok(FitResult {
        model: Py::new(
            py,
            HmmModel {
                inner: fitted.model,
            },
        )?,
        theta: fitted.theta,
        paths: fitted.paths,
        logprob: fitted.logprob,
        new_type: fitted.outcomes.iter().map(|o| o.new_type).collect(),
        types: fitted
            .outcomes
            .iter()
            .map(|o| o.types.iter().copied().collect())
            .collect(),
        chains,
    })
}

fn fit_config(
    cover: CoverArgs,
    n_augment: usize,
    seed: u64,
    theta: Option<f64>,
    merge: &str,
    online: bool,
) -> PyResult<FitConfig> {
    Ok(FitConfig {
        cover: cover.config(n_augment, seed)?,
        theta,
        rule: merge.parse().map_err(PyPrimError)?,
        online,
    })
}

/// Fits the merged model (covering, merging, decoding, pruning) without the GIL.
#[pyfunction]
#[pyo3(signature = (xs, cover, *, n_augment, seed, theta, merge, online=false))]
#[allow(clippy::too_many_arguments)]
fn fit_model<'py>(
    py: Python<'py>,
    xs: Vec<PyReadonlyArray2<'py, f64>>,
    cover: CoverArgs,
    n_augment: usize,
    seed: u64,
    theta: Option<f64>,
    merge: &str,
    online: bool,
) -> PyResult<FitResult> {
    let cfg = fit_config(cover, n_augment, seed, theta, merge, online)?;
    let raw = slices(&xs)?;
    let d = raw.first().map_or(0, |r| r.2);
    let fitted = run_interruptible(py, |stop| primcore::fit::fit_with(&seqs(&raw)?, &cfg, stop))?;
    fit_result(py, fitted, d)
}

/// Exact incremental fit (primcore::fit::refit_with): the online-detection model of the
/// stored chains plus the new sequences, as one fit of all of them would give.
#[pyfunction]
#[pyo3(signature = (chains, xs, cover, *, n_augment, seed, theta, merge))]
#[allow(clippy::too_many_arguments)]
fn refit_model<'py>(
    py: Python<'py>,
    chains: ChainArgs<'py>,
    xs: Vec<PyReadonlyArray2<'py, f64>>,
    cover: CoverArgs,
    n_augment: usize,
    seed: u64,
    theta: Option<f64>,
    merge: &str,
) -> PyResult<FitResult> {
    let cfg = fit_config(cover, n_augment, seed, theta, merge, true)?;
    let parts = chains.parts()?;
    let raw = slices(&xs)?;
    let fitted = run_interruptible(py, |stop| {
        let old = parts.to_chains()?;
        primcore::fit::refit_with(&old, &seqs(&raw)?, &cfg, stop)
    })?;
    fit_result(py, fitted, parts.d)
}

/// Ghost-marker spikes replaced by interpolation (primcore::despike): the repaired copy and
/// the number of frames replaced.
#[pyfunction]
#[pyo3(signature = (x, window=3))]
fn repair_spikes<'py>(
    py: Python<'py>,
    x: PyReadonlyArray2<'py, f64>,
    window: usize,
) -> PyResult<(Bound<'py, PyArray2<f64>>, usize)> {
    let (t, d) = (x.shape()[0], x.shape()[1]);
    let mut data = x
        .to_vec()
        .map_err(|e| raise(Class::InvalidInput, e.to_string()))?;
    let n = run(py, || {
        Ok(primcore::despike::repair_spikes(&mut data, t, d, window))
    })?;
    Ok((PyArray1::from_vec(py, data).reshape([t, d])?, n))
}

/// Stored segment statistics: d, lens, n, means (flat), scatter (flat).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct SegmentArgs<'py> {
    d: usize,
    lens: Vec<usize>,
    n: PyReadonlyArray1<'py, f64>,
    means: PyReadonlyArray1<'py, f64>,
    scatter: PyReadonlyArray1<'py, f64>,
}

impl SegmentArgs<'_> {
    fn parts(&self) -> PyResult<SegmentParts> {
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

fn segments_dict(py: Python<'_>, p: SegmentParts) -> PyResult<Py<PyDict>> {
    let out = PyDict::new(py);
    out.set_item("d", p.d)?;
    out.set_item("lens", p.lens)?;
    out.set_item("n", p.n.into_pyarray(py))?;
    out.set_item("means", p.means.into_pyarray(py))?;
    out.set_item("scatter", p.scatter.into_pyarray(py))?;
    Ok(out.unbind())
}

/// The frame and shape statistics of every covering segment of every sequence
/// (primcore::covering::cover_segments), as two segments mappings.
#[pyfunction]
fn cover_segments(
    py: Python<'_>,
    xs: Vec<PyReadonlyArray2<'_, f64>>,
    cover: CoverArgs,
) -> PyResult<(Py<PyDict>, Py<PyDict>, Vec<f64>)> {
    let cfg = cover.config(0, 0)?;
    let raw = slices(&xs)?;
    let d = raw.first().map_or(0, |r| r.2);
    let segs = run_interruptible(py, |stop| {
        primcore::covering::cover_all_segments(&seqs(&raw)?, &cfg, stop)
    })?;
    let mut frames = Vec::with_capacity(segs.len());
    let mut shapes = Vec::with_capacity(segs.len());
    let mut arcs = Vec::new();
    for (f, s, a) in segs {
        frames.push(f);
        shapes.push(s);
        arcs.extend(a);
    }
    Ok((
        segments_dict(py, SegmentParts::from_segments(d, &frames))?,
        segments_dict(py, SegmentParts::from_segments(d, &shapes))?,
        arcs,
    ))
}

/// What `fit_pooled` returns.
#[pyclass(module = "primitives._primcore", frozen, get_all)]
struct PooledResult {
    model: Py<HmmModel>,
    types: Vec<usize>,
    parents: Vec<usize>,
    theta: f64,
    paths: Vec<Vec<usize>>,
    type_paths: Vec<Vec<usize>>,
    loo: Vec<f64>,
    train: Vec<f64>,
    trans: Vec<f64>,
    floors: Vec<f64>,
    still: Vec<bool>,
}

/// The pooled model (primcore::pool::fit_pooled) of stored segment statistics and a type per
/// sequence.
#[pyfunction]
#[pyo3(signature = (segments, shapes, arcs, types, *, prior, shrink, min_covar, scale, theta, merge, share, split, iters=primcore::profile::ITERS))]
#[allow(clippy::too_many_arguments)]
fn fit_pooled(
    py: Python<'_>,
    segments: SegmentArgs<'_>,
    shapes: SegmentArgs<'_>,
    arcs: Vec<f64>,
    types: Vec<usize>,
    prior: Vec<f64>,
    shrink: f64,
    min_covar: f64,
    scale: Vec<f64>,
    theta: Option<f64>,
    merge: &str,
    share: bool,
    split: bool,
    iters: usize,
) -> PyResult<PooledResult> {
    let parts = segments.parts()?;
    let shape_parts = shapes.parts()?;
    let cfg = PoolConfig {
        profile: ProfileConfig {
            iters,
            ..ProfileConfig::new(prior, shrink, min_covar, scale)
        },
        theta,
        rule: merge.parse().map_err(PyPrimError)?,
        share,
        split,
    };
    let pooled = run_interruptible(py, |stop| {
        let segs = parts.to_segments()?;
        let shapes = shape_parts.to_segments()?;
        let arcs = primcore::pool::split_by_lens(&arcs, &parts.lens)?;
        primcore::pool::fit_pooled(&segs, &shapes, &arcs, &types, &cfg, stop)
    })?;
    Ok(PooledResult {
        model: Py::new(
            py,
            HmmModel {
                inner: pooled.model,
            },
        )?,
        types: pooled.types,
        parents: pooled.parents,
        theta: pooled.theta,
        paths: pooled.paths,
        type_paths: pooled.type_paths,
        loo: pooled.loo,
        train: pooled.train,
        trans: pooled.trans,
        floors: pooled.floors,
        still: pooled.still,
    })
}

/// Reads NLTK PCFG text (primcore::grammar::text): (rules, start symbol); errors name the line.
#[pyfunction]
fn parse_grammar_text(
    py: Python<'_>,
    text: &str,
) -> PyResult<(Vec<primcore::grammar::NamedRule>, String)> {
    run(py, || primcore::grammar::text::parse(text))
}

/// Validates stored segment statistics (for loading); returns the number of sequences.
/// Damaged parts raise ModelFormatError.
#[pyfunction]
fn check_segments(py: Python<'_>, segments: SegmentArgs<'_>) -> PyResult<usize> {
    let parts = segments.parts()?;
    run(py, || parts.to_segments().map(|s| s.len()))
}

/// Validates stored chains (for loading); returns their number. Damaged parts raise
/// ModelFormatError.
#[pyfunction]
fn check_chains(py: Python<'_>, chains: ChainArgs<'_>) -> PyResult<usize> {
    let parts = chains.parts()?;
    run(py, || parts.to_chains().map(|c| c.len()))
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
        let model = &self.inner;
        let one = |stop: &dyn Interrupt| {
            let ss = seqs(&raw)?;
            primcore::batch::par_map(
                ss.len(),
                |i| {
                    primcore::seq::validate(std::slice::from_ref(&ss[i]), 1)
                        .and_then(|_| primcore::fit::decode_beam_with(model, ss[i], beam, stop))
                        .map_err(|e| reindex(e, i))
                },
                stop,
            )
        };
        let out = if raw.len() > 1 {
            run_watched(py, one)?
        } else {
            run_interruptible(py, one)?
        };
        Ok(out
            .into_iter()
            .map(|d| {
                (
                    d.logprob,
                    d.path
                        .into_iter()
                        .map(|s| s as i64)
                        .collect::<Vec<_>>()
                        .into_pyarray(py),
                )
            })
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
                        .map_err(|e| reindex(e, i))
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
            HmmModel { inner: up.model },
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
        Ok(HmmModel { inner })
    }
}

/// A stream recogniser's fixed part (primcore::stream::StreamSpec), shared by its streams.
#[pyclass(module = "primitives._primcore", frozen)]
struct StreamSpec {
    inner: std::sync::Arc<primcore::stream::StreamSpec>,
}

type RawEvent = (&'static str, i64, u64, u64, f64, u64);

fn events_to_py(events: Vec<primcore::stream::Event>) -> Vec<RawEvent> {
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

fn frames_of<'a>(x: &'a PyReadonlyArray2<'_, f64>) -> PyResult<(&'a [f64], usize)> {
    let t = x.shape()[0];
    let s = x.as_slice().map_err(|_| {
        raise(
            Class::InvalidInput,
            "frames must be a C-contiguous float64 (T, d) array".into(),
        )
    })?;
    Ok((s, t))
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
struct OnlineStream {
    inner: primcore::stream::OnlineDecoder,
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

/// The grammar-constrained decoder of a model and a set of valid state paths
/// (primcore::viterbi::PathDecoder), compiled once and reused for every call.
#[pyclass(module = "primitives._primcore", frozen)]
struct ValidPathDecoder {
    inner: PathDecoder,
}

#[pymethods]
impl ValidPathDecoder {
    #[getter]
    fn n_nodes(&self) -> usize {
        self.inner.n_nodes()
    }

    /// For each (T, d) sequence: (index of the best valid path or -1, ln P(x, path), HMM
    /// state per frame). `beam` (nats) prunes decoding states that far below the best and
    /// evaluates emissions only for the states alive (infinite: exact).
    #[pyo3(signature = (xs, beam=f64::INFINITY))]
    #[allow(clippy::type_complexity)]
    fn decode<'py>(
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
                        .map_err(|e| reindex(e, i))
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
                Some((w, d)) => (
                    w as i64,
                    d.logprob,
                    d.path
                        .into_iter()
                        .map(|s| s as i64)
                        .collect::<Vec<_>>()
                        .into_pyarray(py),
                ),
                None => (-1, f64::NEG_INFINITY, Vec::<i64>::new().into_pyarray(py)),
            })
            .collect())
    }
}

/// A right-linear grammar compiled to a weighted automaton (primcore::grammar).
#[pyclass(module = "primitives._primcore", frozen)]
struct RightLinearGrammar {
    pcfg: primcore::grammar::Pcfg,
    automaton: primcore::grammar::RightLinear,
    /// terminal name -> id, built once
    index: std::collections::HashMap<String, u32>,
}

impl RightLinearGrammar {
    /// Token ids, or None when a token is not a terminal of the grammar.
    fn ids(&self, tokens: &[String]) -> Option<Vec<u32>> {
        tokens.iter().map(|t| self.index.get(t).copied()).collect()
    }
}

#[pymethods]
impl RightLinearGrammar {
    /// Compiles rules `(lhs, [(symbol, is_terminal), ...], probability)`; returns None when
    /// the grammar is not right-linear.
    #[staticmethod]
    #[pyo3(signature = (rules, start))]
    fn compile(
        py: Python<'_>,
        rules: Vec<primcore::grammar::NamedRule>,
        start: String,
    ) -> PyResult<Option<Self>> {
        run(py, || {
            let pcfg = primcore::grammar::Pcfg::from_named(&rules, Some(&start))?;
            let index = pcfg
                .terminals
                .iter()
                .enumerate()
                .map(|(i, t)| (t.clone(), i as u32))
                .collect();
            Ok(
                primcore::grammar::RightLinear::new(&pcfg).map(|automaton| Self {
                    pcfg,
                    automaton,
                    index,
                }),
            )
        })
    }

    /// Best derivation: (ln p, the nonterminal expanded at every token) or None.
    fn best(&self, py: Python<'_>, tokens: Vec<String>) -> PyResult<Option<(f64, Vec<String>)>> {
        let Some(ids) = self.ids(&tokens) else {
            return Ok(None);
        };
        let best = run(py, || self.automaton.best(&ids))?;
        Ok(best.map(|b| {
            let names = b
                .nonterminals
                .iter()
                .map(|&n| self.pcfg.nonterminals[n as usize].clone())
                .collect();
            (b.logprob, names)
        }))
    }

    /// ln of the best derivation's probability (-inf when not in the language).
    fn best_logprob(&self, py: Python<'_>, tokens: Vec<String>) -> PyResult<f64> {
        let Some(ids) = self.ids(&tokens) else {
            return Ok(f64::NEG_INFINITY);
        };
        run(py, || self.automaton.best_logprob(&ids))
    }

    /// ln of the total (inside) probability.
    fn inside(&self, py: Python<'_>, tokens: Vec<String>) -> PyResult<f64> {
        let Some(ids) = self.ids(&tokens) else {
            return Ok(f64::NEG_INFINITY);
        };
        run(py, || self.automaton.inside(&ids))
    }

    /// Next-terminal distribution after `prefix` ("</s>" for the end).
    fn next_symbols(&self, py: Python<'_>, prefix: Vec<String>) -> PyResult<Vec<(String, f64)>> {
        let Some(ids) = self.ids(&prefix) else {
            return Ok(Vec::new());
        };
        let out = run(py, || self.automaton.next_symbols(&ids))?;
        Ok(out
            .into_iter()
            .map(|(t, p)| {
                (
                    t.map_or_else(
                        || "</s>".to_string(),
                        |t| self.pcfg.terminals[t as usize].clone(),
                    ),
                    p,
                )
            })
            .collect())
    }
}

/// A general PCFG compiled for CKY parsing (primcore::grammar::cky).
#[pyclass(module = "primitives._primcore", frozen)]
struct PcfgParser {
    pcfg: primcore::grammar::Pcfg,
    cky: primcore::grammar::cky::Cky,
    inside: primcore::grammar::inside::Inside,
}

fn tree_to_py<'py>(
    py: Python<'py>,
    g: &primcore::grammar::Pcfg,
    t: &primcore::grammar::cky::Tree,
) -> PyResult<Bound<'py, PyAny>> {
    use primcore::grammar::cky::Tree;
    Ok(match t {
        Tree::Leaf(a) => g.terminals[*a as usize]
            .clone()
            .into_pyobject(py)?
            .into_any(),
        Tree::Node(n, kids) => {
            let children = kids
                .iter()
                .map(|k| tree_to_py(py, g, k))
                .collect::<PyResult<Vec<_>>>()?;
            let label = g.nonterminals[*n as usize].clone();
            (label, pyo3::types::PyTuple::new(py, children)?)
                .into_pyobject(py)?
                .into_any()
        }
    })
}

#[pymethods]
impl PcfgParser {
    /// Compiles rules `(lhs, [(symbol, is_terminal), ...], probability)`.
    #[staticmethod]
    fn compile(
        py: Python<'_>,
        rules: Vec<primcore::grammar::NamedRule>,
        start: String,
    ) -> PyResult<Self> {
        run(py, || {
            let pcfg = primcore::grammar::Pcfg::from_named(&rules, Some(&start))?;
            let cky = primcore::grammar::cky::Cky::new(&pcfg)?;
            let inside = primcore::grammar::inside::Inside::new(&pcfg)?;
            Ok(Self { pcfg, cky, inside })
        })
    }

    /// ln of the total (inside) probability over all derivations (-inf: not in the language).
    fn inside(&self, py: Python<'_>, tokens: Vec<String>) -> PyResult<f64> {
        let ids: Option<Vec<u32>> = tokens.iter().map(|t| self.pcfg.terminal(t)).collect();
        let Some(ids) = ids else {
            return Ok(f64::NEG_INFINITY);
        };
        run_interruptible(py, |stop| self.inside.inside_logprob(&ids, stop))
    }

    /// ln of the probability that a sentence starts with `prefix`.
    fn prefix(&self, py: Python<'_>, prefix: Vec<String>) -> PyResult<f64> {
        let ids: Option<Vec<u32>> = prefix.iter().map(|t| self.pcfg.terminal(t)).collect();
        let Some(ids) = ids else {
            return Ok(f64::NEG_INFINITY);
        };
        run_interruptible(py, |stop| self.inside.prefix_logprob(&ids, stop))
    }

    /// Next-terminal distribution after `prefix` ("</s>" for the end).
    fn next_symbols(&self, py: Python<'_>, prefix: Vec<String>) -> PyResult<Vec<(String, f64)>> {
        let ids: Option<Vec<u32>> = prefix.iter().map(|t| self.pcfg.terminal(t)).collect();
        let Some(ids) = ids else {
            return Ok(Vec::new());
        };
        let out = run_interruptible(py, |stop| self.inside.next_symbols(&ids, stop))?;
        Ok(out
            .into_iter()
            .map(|(t, p)| {
                (
                    t.map_or_else(
                        || "</s>".to_string(),
                        |t| self.pcfg.terminals[t as usize].clone(),
                    ),
                    p,
                )
            })
            .collect())
    }

    /// Best parse: (ln p, tree as nested (label, children) tuples) or None.
    fn best<'py>(
        &self,
        py: Python<'py>,
        tokens: Vec<String>,
    ) -> PyResult<Option<(f64, Bound<'py, PyAny>)>> {
        let ids: Option<Vec<u32>> = tokens.iter().map(|t| self.pcfg.terminal(t)).collect();
        let Some(ids) = ids else { return Ok(None) };
        let best = run_interruptible(py, |stop| self.cky.best_with(&ids, stop))?;
        match best {
            None => Ok(None),
            Some((lp, tree)) => Ok(Some((lp, tree_to_py(py, &self.pcfg, &tree)?))),
        }
    }
}

/// Puts the batch index into a per-sequence error.
fn reindex(e: PrimError, index: usize) -> PrimError {
    match e {
        PrimError::InvalidSequence { problem, .. } => PrimError::InvalidSequence { index, problem },
        PrimError::InvalidInput(problem) => PrimError::InvalidSequence { index, problem },
        other => other,
    }
}

#[pymodule]
fn _primcore(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(derive_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(sym_kl, m)?)?;
    m.add_function(wrap_pyfunction!(longest_common, m)?)?;
    m.add_function(wrap_pyfunction!(extract_primitives, m)?)?;
    m.add_function(wrap_pyfunction!(extract_primitives_lcs, m)?)?;
    m.add_function(wrap_pyfunction!(smooth_window, m)?)?;
    m.add_function(wrap_pyfunction!(cover, m)?)?;
    m.add_function(wrap_pyfunction!(fit_model, m)?)?;
    m.add_function(wrap_pyfunction!(refit_model, m)?)?;
    m.add_function(wrap_pyfunction!(check_chains, m)?)?;
    m.add_function(wrap_pyfunction!(cover_segments, m)?)?;
    m.add_function(wrap_pyfunction!(repair_spikes, m)?)?;
    m.add_function(wrap_pyfunction!(check_segments, m)?)?;
    m.add_function(wrap_pyfunction!(fit_pooled, m)?)?;
    m.add_function(wrap_pyfunction!(parse_grammar_text, m)?)?;
    m.add_class::<HmmModel>()?;
    m.add_class::<FitResult>()?;
    m.add_class::<PooledResult>()?;
    m.add_class::<ValidPathDecoder>()?;
    m.add_class::<StreamSpec>()?;
    m.add_class::<OnlineStream>()?;
    m.add_class::<RightLinearGrammar>()?;
    m.add_class::<PcfgParser>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
