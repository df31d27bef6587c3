//! Grammars compiled for parsing: right-linear automata and general PCFGs (CKY, inside).

use crate::prelude::*;
use primcore::PrimError;
use pyo3::prelude::*;

/// The weighted automaton of a right-linear grammar, or of a regular grammar of another
/// shape compiled exactly (primcore::grammar::regular).
enum Automaton {
    RightLinear(primcore::grammar::RightLinear),
    Regular(primcore::grammar::Regular),
}

/// A grammar compiled to a weighted automaton (primcore::grammar).
#[pyclass(module = "primitives._primcore", frozen)]
pub(crate) struct GrammarAutomaton {
    pcfg: primcore::grammar::Pcfg,
    automaton: Automaton,
    /// terminal name -> id, built once
    index: std::collections::HashMap<String, u32>,
}

/// Arcs the automaton of a regular grammar may have before its general parser is used.
const MAX_ARCS: usize = 1 << 22;

/// A next-symbol distribution with terminal names ("</s>" for the end of the string).
fn named_next(pcfg: &primcore::grammar::Pcfg, out: Vec<(Option<u32>, f64)>) -> Vec<(String, f64)> {
    out.into_iter()
        .map(|(t, p)| {
            let name = t.map_or_else(
                || "</s>".to_string(),
                |t| pcfg.terminals[t as usize].clone(),
            );
            (name, p)
        })
        .collect()
}

/// A call the Python side never makes (it asks `right_linear` first).
fn internal(what: &str) -> PyErr {
    PyPrimError(PrimError::Internal(what.into())).into()
}

impl GrammarAutomaton {
    /// Token ids, or None when a token is not a terminal of the grammar.
    fn ids(&self, tokens: &[String]) -> Option<Vec<u32>> {
        tokens.iter().map(|t| self.index.get(t).copied()).collect()
    }
}

#[pymethods]
impl GrammarAutomaton {
    /// Compiles rules `(lhs, [(symbol, is_terminal), ...], probability)`: right-linear
    /// grammars directly, other regular ones by primcore::grammar::regular; None when the
    /// grammar is neither (or its automaton would exceed MAX_ARCS arcs).
    #[staticmethod]
    #[pyo3(signature = (rules, start))]
    pub(crate) fn compile(
        py: Python<'_>,
        rules: Vec<primcore::grammar::NamedRule>,
        start: String,
    ) -> PyResult<Option<Self>> {
        run(py, || {
            let pcfg = primcore::grammar::Pcfg::from_named(&rules, Some(&start))?;
            let automaton = match primcore::grammar::RightLinear::new(&pcfg) {
                Some(a) => Automaton::RightLinear(a),
                None => match primcore::grammar::Regular::new(&pcfg, MAX_ARCS) {
                    Ok(Some(a)) => Automaton::Regular(a),
                    Ok(None) | Err(PrimError::ResourceLimit(_)) => return Ok(None),
                    Err(e) => return Err(e),
                },
            };
            let index = pcfg
                .terminals
                .iter()
                .enumerate()
                .map(|(i, t)| (t.clone(), i as u32))
                .collect();
            Ok(Some(Self {
                pcfg,
                automaton,
                index,
            }))
        })
    }

    /// Whether the grammar itself is right-linear (then `best` names its nonterminals).
    #[getter]
    fn right_linear(&self) -> bool {
        matches!(self.automaton, Automaton::RightLinear(_))
    }

    /// Best derivation of a right-linear grammar: (ln p, the nonterminal expanded at every
    /// token) or None.
    pub(crate) fn best(
        &self,
        py: Python<'_>,
        tokens: Vec<String>,
    ) -> PyResult<Option<(f64, Vec<String>)>> {
        let Automaton::RightLinear(a) = &self.automaton else {
            return Err(internal("best() of a regular grammar's automaton"));
        };
        let Some(ids) = self.ids(&tokens) else {
            return Ok(None);
        };
        let best = run(py, || a.best(&ids))?;
        Ok(best.map(|b| {
            let names = b
                .nonterminals
                .iter()
                .map(|&n| self.pcfg.nonterminals[n as usize].clone())
                .collect();
            (b.logprob, names)
        }))
    }

    /// Best derivation of a regular grammar: (ln p, the indices of its rules in leftmost
    /// derivation order) or None.
    pub(crate) fn derivation(
        &self,
        py: Python<'_>,
        tokens: Vec<String>,
    ) -> PyResult<Option<(f64, Vec<u32>)>> {
        let Automaton::Regular(a) = &self.automaton else {
            return Err(internal(
                "derivation() of a right-linear grammar's automaton",
            ));
        };
        let Some(ids) = self.ids(&tokens) else {
            return Ok(None);
        };
        Ok(run(py, || a.best(&ids))?.map(|d| (d.logprob, d.rules)))
    }

    /// ln of the best derivation's probability (-inf when not in the language).
    pub(crate) fn best_logprob(&self, py: Python<'_>, tokens: Vec<String>) -> PyResult<f64> {
        let Some(ids) = self.ids(&tokens) else {
            return Ok(f64::NEG_INFINITY);
        };
        run(py, || match &self.automaton {
            Automaton::RightLinear(a) => a.best_logprob(&ids),
            Automaton::Regular(a) => a.best_logprob(&ids),
        })
    }

    /// ln of the total (inside) probability.
    pub(crate) fn inside(&self, py: Python<'_>, tokens: Vec<String>) -> PyResult<f64> {
        let Some(ids) = self.ids(&tokens) else {
            return Ok(f64::NEG_INFINITY);
        };
        run(py, || match &self.automaton {
            Automaton::RightLinear(a) => a.inside(&ids),
            Automaton::Regular(a) => a.inside(&ids),
        })
    }

    /// Next-terminal distribution after `prefix` ("</s>" for the end).
    pub(crate) fn next_symbols(
        &self,
        py: Python<'_>,
        prefix: Vec<String>,
    ) -> PyResult<Vec<(String, f64)>> {
        let Some(ids) = self.ids(&prefix) else {
            return Ok(Vec::new());
        };
        let out = run(py, || match &self.automaton {
            Automaton::RightLinear(a) => a.next_symbols(&ids),
            Automaton::Regular(a) => a.next_symbols(&ids),
        })?;
        Ok(named_next(&self.pcfg, out))
    }
}

/// A general PCFG compiled for CKY parsing (primcore::grammar::cky).
#[pyclass(module = "primitives._primcore", frozen)]
pub(crate) struct PcfgParser {
    pub(crate) pcfg: primcore::grammar::Pcfg,
    pub(crate) cky: primcore::grammar::cky::Cky,
    pub(crate) inside: primcore::grammar::inside::Inside,
}

pub(crate) fn tree_to_py<'py>(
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
        Ok(named_next(&self.pcfg, out))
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
