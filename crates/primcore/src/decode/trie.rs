//! The product of an HMM with the automaton of a finite set of valid state paths (thesis
//! Sec. 5.5; docs/design.md §2): a trie over the paths whose nodes are decoding states
//! emitting through their HMM state. Decoding it returns the most probable *valid* path.

use super::graph::{Graph, Silent};
use super::{Beam, Columns, Decoded};
use crate::emission::Emissions;
use crate::error::{PrimError, Result};
use std::collections::{BTreeMap, BTreeSet};

/// A trie of state paths, nodes numbered parents first.
#[derive(Debug, Clone)]
pub(crate) struct PathTrie {
    /// HMM state of each node.
    pub(crate) base: Vec<usize>,
    pub(crate) parent: Vec<Option<usize>>,
    /// Index of the (first) path that ends at the node, if any.
    pub(crate) ends: Vec<Option<usize>>,
}

impl PathTrie {
    /// Builds the trie of `paths` (collapsed HMM state sequences). Empty paths are ignored.
    pub(crate) fn new(paths: &[Vec<usize>]) -> Self {
        let mut trie = PathTrie {
            base: Vec::new(),
            parent: Vec::new(),
            ends: Vec::new(),
        };
        let mut children: Vec<BTreeMap<usize, usize>> = Vec::new();
        let mut roots: BTreeMap<usize, usize> = BTreeMap::new();
        for (pi, p) in paths.iter().enumerate() {
            let mut cur: Option<usize> = None;
            for &s in p {
                let map = match cur {
                    None => &mut roots,
                    Some(c) => &mut children[c],
                };
                let node = match map.get(&s) {
                    Some(&nd) => nd,
                    None => {
                        let nd = trie.base.len();
                        map.insert(s, nd);
                        trie.base.push(s);
                        trie.parent.push(cur);
                        trie.ends.push(None);
                        children.push(BTreeMap::new());
                        nd
                    }
                };
                cur = Some(node);
            }
            if let Some(c) = cur {
                trie.ends[c].get_or_insert(pi);
            }
        }
        trie
    }
}

/// Log weights of a [`PathTrie`]'s edges under an HMM: each node's self-loop, and the edge
/// into it (the start probability for a root).
#[derive(Debug, Clone)]
pub(crate) struct TrieWeights {
    pub(crate) log_self: Vec<f64>,
    pub(crate) log_in: Vec<f64>,
}

impl TrieWeights {
    /// The weights under `model`; an error when a path names a state the model lacks.
    fn new(trie: &PathTrie, model: &crate::hmm::Model) -> Result<Self> {
        let n_base = model.n_states();
        if trie.base.iter().any(|&b| b >= n_base) {
            return Err(PrimError::InvalidInput(format!(
                "a valid path names a state the model does not have ({n_base} states)"
            )));
        }
        let rows = model.transition_rows();
        let start = model.log_start();
        let lp = |i: usize, j: usize| -> f64 {
            rows[i]
                .iter()
                .find(|e| e.0 == j)
                .map_or(f64::NEG_INFINITY, |e| e.1.ln())
        };
        Ok(TrieWeights {
            log_self: trie.base.iter().map(|&b| lp(b, b)).collect(),
            log_in: (0..trie.base.len())
                .map(|e| match trie.parent[e] {
                    None => start[trie.base[e]],
                    Some(p) => lp(trie.base[p], trie.base[e]),
                })
                .collect(),
        })
    }
}

/// A grammar-constrained decoder compiled once for a model and a set of valid state paths
/// (the trie as a decoding graph, and the model's emission parameters) and reused for
/// every sequence: no per-call setup. Exact decoding fills the emission table of the states
/// the paths use in frame blocks (`exact.rs`); a finite beam evaluates emissions only for
/// the nodes alive (`beam.rs`).
#[derive(Debug, Clone)]
pub struct PathDecoder {
    pub(crate) trie: PathTrie,
    pub(crate) weights: TrieWeights,
    pub(crate) graph: Graph,
    pub(crate) emissions: Emissions,
    /// The HMM states the paths use (node j emits `used[graph.col[j]]`).
    pub(crate) used: Vec<usize>,
    /// ln prior of each path (Sec. 5.6.4: the grammar decides where the data cannot).
    pub(crate) prior: Option<Vec<f64>>,
}

impl PathDecoder {
    /// Compiles the decoder; a path naming a state the model lacks is an error.
    pub fn new(model: &crate::hmm::Model, paths: &[Vec<usize>]) -> Result<Self> {
        let trie = PathTrie::new(paths);
        let weights = TrieWeights::new(&trie, model)?;
        // the emission columns: the states the paths use, in node order when every node
        // has a state of its own (so node j reads column j; the dense kernel's fast case)
        let distinct: BTreeSet<usize> = trie.base.iter().copied().collect();
        let used: Vec<usize> = if distinct.len() == trie.base.len() {
            trie.base.clone()
        } else {
            distinct.into_iter().collect()
        };
        let emissions = Emissions::new(model);
        let graph = trie_graph(&trie, &weights, &used, emissions.n_states(), None, None)?;
        Ok(PathDecoder {
            trie,
            weights,
            graph,
            emissions,
            used,
            prior: None,
        })
    }

    /// [`PathDecoder::new`] with a log prior probability per path, added to ln P(x, path)
    /// when the best path is chosen (maximum a posteriori); the returned log-probability is
    /// still ln P(x, path).
    pub fn with_prior(
        model: &crate::hmm::Model,
        paths: &[Vec<usize>],
        prior: Vec<f64>,
    ) -> Result<Self> {
        if prior.len() != paths.len() || prior.iter().any(|p| p.is_nan() || *p > 0.0) {
            return Err(PrimError::InvalidInput(format!(
                "need one log prior <= 0 per path ({} paths, {} priors)",
                paths.len(),
                prior.len()
            )));
        }
        let mut d = Self::new(model, paths)?;
        d.prior = Some(prior);
        d.graph = d.graph_of(None)?;
        Ok(d)
    }

    /// The decoding graph of the trie; with `restart = Some(ln p)` the looped trie of a
    /// stream (see [`trie_graph`]).
    pub(crate) fn graph_of(&self, restart: Option<f64>) -> Result<Graph> {
        trie_graph(
            &self.trie,
            &self.weights,
            &self.used,
            self.emissions.n_states(),
            self.prior.as_deref(),
            restart,
        )
    }

    pub fn dim(&self) -> usize {
        self.emissions.dim()
    }

    /// Number of trie nodes (decoding states).
    pub fn n_nodes(&self) -> usize {
        self.trie.base.len()
    }

    /// Most probable valid path of `seq`: (path index, ln P(x, path), HMM state per frame),
    /// or None when no valid path has non-zero probability. [`Beam::EXACT`] is exact:
    /// O(t (U d^2 + n)) for U used states and n nodes.
    pub fn decode(&self, seq: crate::seq::Seq<'_>, beam: Beam) -> Result<Option<(usize, Decoded)>> {
        if seq.d != self.dim() {
            return Err(PrimError::InvalidInput(format!(
                "sequence has dimension {} but the model was fitted on dimension {}",
                seq.d,
                self.dim()
            )));
        }
        let cols = Columns {
            em: &self.emissions,
            used: &self.used,
        };
        let found = super::run(&self.graph, cols, seq, beam, &crate::interrupt::Never)?;
        let Some(mut d) = found else { return Ok(None) };
        let Some(&end) = d.path.last() else {
            return Ok(None);
        };
        let Some(which) = self.trie.ends[end] else {
            return Ok(None);
        };
        for s in &mut d.path {
            *s = self.trie.base[*s];
        }
        Ok(Some((which, d)))
    }
}

/// The trie as a decoding graph: every node stays (rank 0) or comes from its parent
/// (rank 1), and ends with its path's prior. With `restart = Some(ln p)`, the looped trie
/// of a stream: a silent node scores the best ended path (+ prior, + ln p) and every root
/// may be entered from it at the next frame (rank 1).
fn trie_graph(
    trie: &PathTrie,
    w: &TrieWeights,
    used: &[usize],
    n_states: usize,
    prior: Option<&[f64]>,
    restart: Option<f64>,
) -> Result<Graph> {
    let n = trie.base.len();
    let preds: Vec<Vec<(usize, f64)>> = (0..n)
        .map(|e| match trie.parent[e] {
            Some(p) => vec![(e, w.log_self[e]), (p, w.log_in[e])],
            None if restart.is_some() => vec![(e, w.log_self[e]), (n, w.log_in[e])],
            None => vec![(e, w.log_self[e])],
        })
        .collect();
    let start = (0..n)
        .map(|e| match trie.parent[e] {
            None => w.log_in[e],
            Some(_) => f64::NEG_INFINITY,
        })
        .collect();
    let mut col_of = vec![u32::MAX; n_states];
    for (k, &b) in used.iter().enumerate() {
        col_of[b] = k as u32;
    }
    let col = trie.base.iter().map(|&b| col_of[b]).collect();
    // ending at a node: its path's prior (0 without priors); -inf where no path ends
    let end: Vec<f64> = trie
        .ends
        .iter()
        .map(|p| match (p, prior) {
            (None, _) => f64::NEG_INFINITY,
            (Some(_), None) => 0.0,
            (Some(p), Some(pr)) => pr.get(*p).copied().unwrap_or(f64::NEG_INFINITY),
        })
        .collect();
    let silent = restart.map(|bias| Silent {
        preds: (0..n)
            .filter(|&e| trie.ends[e].is_some())
            .map(|e| (e as u32, end[e]))
            .collect(),
        bias,
    });
    Graph::new(start, &preds, col, Some(end), silent)
}
