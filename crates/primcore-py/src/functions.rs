//! Free functions: derived defaults, LCS and primitive extraction, grammar text.

use crate::prelude::*;
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Parameters derived from the data (see primcore::defaults).
#[pyfunction]
#[pyo3(signature = (xs, alpha=None, noise=None))]
pub(crate) fn derive_defaults<'py>(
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
    out.set_item("sequence_floors", d.sequence_floors)?;
    out.set_item("smooth_window", d.smooth_window)?;
    out.set_item("arc_step", d.arc_step)?;
    out.set_item("alpha", d.alpha)?;
    out.set_item("noise", d.noise)?;
    out.set_item("segment_frames", d.segment_frames)?;
    out.set_item("arc_lengths", d.arc_lengths)?;
    Ok(out)
}

/// Longest substring common to strings of two different owners (None if there is none).
#[pyfunction]
#[pyo3(signature = (strings, owners=None))]
pub(crate) fn longest_common(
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
pub(crate) type ExtractionParts = (Vec<Vec<usize>>, Vec<bool>, Vec<Vec<usize>>);

/// Batch primitive extraction: (primitives as state lists, shared flags, primitive paths).
#[pyfunction]
pub(crate) fn extract_primitives(
    py: Python<'_>,
    paths: Vec<Vec<usize>>,
) -> PyResult<ExtractionParts> {
    run(py, || {
        let e = primcore::primitives::extract(&paths);
        Ok((e.primitives, e.shared, e.paths))
    })
}

/// Primitive tokens of a state path (primcore::tokens::tokenise): (primitive id, -1 outside
/// every primitive; first frame; end frame; first state) per token.
#[pyfunction]
pub(crate) fn tokenise(
    py: Python<'_>,
    states: PyReadonlyArray1<'_, i64>,
    places: Vec<(u32, u32)>,
) -> PyResult<Vec<(i64, usize, usize, u32)>> {
    let raw = states.as_slice()?;
    let path: Vec<u32> = raw.iter().filter_map(|&s| u32::try_from(s).ok()).collect();
    if path.len() != raw.len() {
        let f = raw
            .iter()
            .position(|&s| u32::try_from(s).is_err())
            .unwrap_or(0);
        return Err(raise(
            Class::InvalidInput,
            format!("state path: frame {f} has state {}, not a state id", raw[f]),
        ));
    }
    run(py, || {
        let toks = primcore::tokens::tokenise(&path, &places)?;
        Ok(toks
            .iter()
            .map(|t| {
                let prim = if t.prim == primcore::tokens::NO_PRIMITIVE {
                    -1
                } else {
                    i64::from(t.prim)
                };
                (prim, t.start, t.stop, t.first_state)
            })
            .collect())
    })
}

/// The smoothing window (frames) the defaults give a data set of median length `t_med`
/// (primcore::defaults::smooth_window).
#[pyfunction]
pub(crate) fn smooth_window(t_med: usize) -> usize {
    primcore::defaults::smooth_window(t_med)
}

/// The thesis's LCS extraction (primcore::primitives::extract_lcs) of paths with owners
/// (action types): (primitives, shared flags, primitive paths).
#[pyfunction]
pub(crate) fn extract_primitives_lcs(
    py: Python<'_>,
    paths: Vec<Vec<usize>>,
    owners: Vec<usize>,
) -> PyResult<ExtractionParts> {
    run(py, || {
        let e = primcore::primitives::extract_lcs(&paths, &owners);
        Ok((e.primitives, e.shared, e.paths))
    })
}

/// Reads NLTK PCFG text (primcore::grammar::text): (rules, start symbol); errors name the line.
#[pyfunction]
pub(crate) fn parse_grammar_text(
    py: Python<'_>,
    text: &str,
) -> PyResult<(Vec<primcore::grammar::NamedRule>, String)> {
    run(py, || primcore::grammar::text::parse(text))
}
