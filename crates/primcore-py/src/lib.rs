//! `primitives._primcore`: pyo3 glue over primcore. Each function converts arguments,
//! releases the GIL around the core call, catches panics, and converts results; no
//! algorithm lives here. One file per Python type or group of functions, as
//! `primitives/_primcore.pyi` lists them.

mod convert;
mod decoder;
mod error;
mod functions;
mod grammar;
mod learning;
mod model;
mod runner;
mod stream;

/// What every glue file uses from its siblings.
mod prelude {
    pub(crate) use crate::convert::*;
    pub(crate) use crate::decoder::ValidPathDecoder;
    pub(crate) use crate::error::{raise, Class, PyPrimError};
    pub(crate) use crate::learning::*;
    pub(crate) use crate::model::HmmModel;
    pub(crate) use crate::runner::*;
    pub(crate) use crate::stream::*;
}

use functions::*;
use grammar::{GrammarAutomaton, PcfgParser};
use prelude::*;
use pyo3::prelude::*;

#[pymodule]
fn _primcore(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(derive_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(longest_common, m)?)?;
    m.add_function(wrap_pyfunction!(extract_primitives, m)?)?;
    m.add_function(wrap_pyfunction!(extract_primitives_lcs, m)?)?;
    m.add_function(wrap_pyfunction!(smooth_window, m)?)?;
    m.add_function(wrap_pyfunction!(tokenise, m)?)?;
    m.add_function(wrap_pyfunction!(fit_model, m)?)?;
    m.add_function(wrap_pyfunction!(refit_model, m)?)?;
    m.add_function(wrap_pyfunction!(check_chains, m)?)?;
    m.add_function(wrap_pyfunction!(cover_segments, m)?)?;
    m.add_function(wrap_pyfunction!(repair_spikes, m)?)?;
    m.add_function(wrap_pyfunction!(check_segments, m)?)?;
    m.add_function(wrap_pyfunction!(fit_pooled, m)?)?;
    m.add_function(wrap_pyfunction!(lag_one_sums, m)?)?;
    m.add_function(wrap_pyfunction!(group_behaviours, m)?)?;
    m.add_function(wrap_pyfunction!(behaviour_model, m)?)?;
    m.add_function(wrap_pyfunction!(parse_grammar_text, m)?)?;
    m.add_class::<HmmModel>()?;
    m.add_class::<FitResult>()?;
    m.add_class::<PooledResult>()?;
    m.add_class::<ValidPathDecoder>()?;
    m.add_class::<StreamSpec>()?;
    m.add_class::<OnlineStream>()?;
    m.add_class::<GrammarAutomaton>()?;
    m.add_class::<PcfgParser>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
