//! Grammars compiled for parsing: right-linear automata and general PCFGs (CKY, inside).

use crate::prelude::*;
use pyo3::prelude::*;

/// A right-linear grammar compiled to a weighted automaton (primcore::grammar).
#[pyclass(module = "primitives._primcore", frozen)]
pub(crate) struct RightLinearGrammar {
    pub(crate) pcfg: primcore::grammar::Pcfg,
    pub(crate) automaton: primcore::grammar::RightLinear,
    /// terminal name -> id, built once
    pub(crate) index: std::collections::HashMap<String, u32>,
}

impl RightLinearGrammar {
    /// Token ids, or None when a token is not a terminal of the grammar.
    pub(crate) fn ids(&self, tokens: &[String]) -> Option<Vec<u32>> {
        tokens.iter().map(|t| self.index.get(t).copied()).collect()
    }
}

#[pymethods]
impl RightLinearGrammar {
    /// Compiles rules `(lhs, [(symbol, is_terminal), ...], probability)`; returns None when
    /// the grammar is not right-linear.
    #[staticmethod]
    #[pyo3(signature = (rules, start))]
    pub(crate) fn compile(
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
    pub(crate) fn best(
        &self,
        py: Python<'_>,
        tokens: Vec<String>,
    ) -> PyResult<Option<(f64, Vec<String>)>> {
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
    pub(crate) fn best_logprob(&self, py: Python<'_>, tokens: Vec<String>) -> PyResult<f64> {
        let Some(ids) = self.ids(&tokens) else {
            return Ok(f64::NEG_INFINITY);
        };
        run(py, || self.automaton.best_logprob(&ids))
    }

    /// ln of the total (inside) probability.
    pub(crate) fn inside(&self, py: Python<'_>, tokens: Vec<String>) -> PyResult<f64> {
        let Some(ids) = self.ids(&tokens) else {
            return Ok(f64::NEG_INFINITY);
        };
        run(py, || self.automaton.inside(&ids))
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
