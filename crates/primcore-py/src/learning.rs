//! Fitting: the thesis's per-demonstration model, its exact refit, covering statistics
//! and the pooled model.

use crate::prelude::*;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use primcore::fit::{FitConfig, Fitted};
use primcore::pool::PoolConfig;
use primcore::profile::ProfileConfig;
use primcore::serial::{ChainParts, SegmentParts};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// What `fit_model` and `refit_model` return besides the model.
#[pyclass(module = "primitives._primcore", frozen, get_all)]
pub(crate) struct FitResult {
    pub(crate) model: Py<HmmModel>,
    pub(crate) theta: f64,
    pub(crate) paths: Vec<Vec<usize>>,
    pub(crate) logprob: Vec<f64>,
    pub(crate) new_type: Vec<bool>,
    pub(crate) types: Vec<Vec<usize>>,
    /// The covering chains as plain arrays (see `ChainArgs`).
    pub(crate) chains: Py<PyDict>,
}

pub(crate) fn fit_result(py: Python<'_>, fitted: Fitted, d: usize) -> PyResult<FitResult> {
    let chains = chains_dict(py, ChainParts::from_chains(d, &fitted.chains))?;
    Ok(FitResult {
        model: Py::new(py, HmmModel::new(fitted.model))?,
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

pub(crate) fn fit_config(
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
pub(crate) fn fit_model<'py>(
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
pub(crate) fn refit_model<'py>(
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
pub(crate) fn repair_spikes<'py>(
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

/// The frame and shape statistics of every covering segment of every sequence
/// (primcore::covering::cover_segments), as two segments mappings.
#[pyfunction]
pub(crate) fn cover_segments(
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
pub(crate) struct PooledResult {
    pub(crate) model: Py<HmmModel>,
    pub(crate) types: Vec<usize>,
    pub(crate) parents: Vec<usize>,
    pub(crate) theta: f64,
    pub(crate) paths: Vec<Vec<usize>>,
    pub(crate) type_paths: Vec<Vec<usize>>,
    pub(crate) loo: Vec<f64>,
    pub(crate) train: Vec<f64>,
    pub(crate) trans: Vec<f64>,
    pub(crate) floors: Vec<f64>,
    pub(crate) still: Vec<bool>,
    /// The model recognition decodes with (every type's own states; primcore::pool::Recognition),
    /// when `model` shares states between types; the shared state of each of its states and
    /// the state path of every sequence under it (empty without one).
    pub(crate) recognition: Option<Py<HmmModel>>,
    pub(crate) recognition_of: Vec<usize>,
    pub(crate) recognition_paths: Vec<Vec<usize>>,
}

/// The pooled model (primcore::pool::fit_pooled) of stored segment statistics and a type per
/// sequence.
#[pyfunction]
#[pyo3(signature = (segments, shapes, arcs, types, *, prior, shrink, min_covar, scale, theta, merge, share, split, iters=primcore::profile::ITERS))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_pooled(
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
    let rec = pooled.recognition;
    Ok(PooledResult {
        model: Py::new(py, HmmModel::new(pooled.model))?,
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
        recognition_of: rec.as_ref().map_or_else(Vec::new, |r| r.of.clone()),
        recognition_paths: rec.as_ref().map_or_else(Vec::new, |r| r.paths.clone()),
        recognition: rec
            .map(|r| Py::new(py, HmmModel::new(r.model)))
            .transpose()?,
    })
}

/// Validates stored segment statistics (for loading); returns the number of sequences.
/// Damaged parts raise ModelFormatError.
#[pyfunction]
pub(crate) fn check_segments(py: Python<'_>, segments: SegmentArgs<'_>) -> PyResult<usize> {
    let parts = segments.parts()?;
    run(py, || parts.to_segments().map(|s| s.len()))
}

/// Validates stored chains (for loading); returns their number. Damaged parts raise
/// ModelFormatError.
#[pyfunction]
pub(crate) fn check_chains(py: Python<'_>, chains: ChainArgs<'_>) -> PyResult<usize> {
    let parts = chains.parts()?;
    run(py, || parts.to_chains().map(|c| c.len()))
}

/// Lag-1 sums of every sequence about its segment means (primcore::behaviours::lag_one):
/// `counts[i]` are the frame counts of the segments of sequence i.
#[pyfunction]
pub(crate) fn lag_one_sums(
    py: Python<'_>,
    xs: Vec<PyReadonlyArray2<'_, f64>>,
    counts: Vec<Vec<usize>>,
) -> PyResult<Vec<(f64, f64)>> {
    let raw = slices(&xs)?;
    run_interruptible(py, |_| {
        if counts.len() != raw.len() {
            return Err(primcore::error::PrimError::InvalidInput(format!(
                "{} sequences but segment counts for {}",
                raw.len(),
                counts.len()
            )));
        }
        raw.iter()
            .zip(&counts)
            .map(|((rows, _, d), c)| primcore::behaviours::lag_one(rows, *d, c))
            .collect()
    })
}

/// What `group_behaviours` returns: per sequence the group of each segment, the number of
/// groups, and per clustered sequence the revisit fraction and the disorder.
type Grouping = (Vec<Vec<usize>>, usize, Vec<f64>, Vec<f64>);

/// The behaviour group of every stored segment, per sequence, the number of groups, and
/// every sequence's revisit fraction and disorder (primcore::behaviours::group,
/// revisit_fractions, disorders).
#[pyfunction]
pub(crate) fn group_behaviours(
    py: Python<'_>,
    segments: SegmentArgs<'_>,
    eff: f64,
    floor: f64,
    cap: usize,
    held_out: bool,
) -> PyResult<Grouping> {
    let parts = segments.parts()?;
    run_interruptible(py, |_| {
        let segs = parts.to_segments()?;
        let g = primcore::behaviours::group(&segs, eff, floor, cap, held_out)?;
        // the measures of the recordings that were clustered (the others' segments only
        // joined the groups found, a coarser grouping)
        let labels: Vec<Vec<usize>> = g.sampled.iter().map(|&i| g.labels[i].clone()).collect();
        let frames: Vec<Vec<f64>> = g
            .sampled
            .iter()
            .map(|&i| segs[i].iter().map(|x| x.n).collect())
            .collect();
        let revisits = primcore::behaviours::revisit_fractions(&labels, &frames);
        let disorders = primcore::behaviours::disorders(&labels, &frames);
        Ok((g.labels, g.k, revisits, disorders))
    })
}

/// The HMM of grouped segments and every sequence's emission log-likelihood per frame
/// (primcore::behaviours::model).
#[pyfunction]
#[pyo3(signature = (segments, labels, k, *, prior, shrink, min_covar))]
pub(crate) fn behaviour_model(
    py: Python<'_>,
    segments: SegmentArgs<'_>,
    labels: Vec<Vec<usize>>,
    k: usize,
    prior: Vec<f64>,
    shrink: f64,
    min_covar: f64,
) -> PyResult<(HmmModel, Vec<f64>)> {
    let parts = segments.parts()?;
    let d = parts.d;
    let cfg = ProfileConfig::new(prior, shrink, min_covar, vec![1.0; d]);
    let (model, scores) = run_interruptible(py, |_| {
        let segs = parts.to_segments()?;
        primcore::behaviours::model(&segs, &labels, k, &cfg)
    })?;
    Ok((HmmModel::new(model), scores))
}
