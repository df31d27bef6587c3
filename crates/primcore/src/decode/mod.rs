//! Log-space Viterbi decoding on sparse models (thesis Sec. 4.2.4, 5.5).
//!
//! Every decoder is a driver of one relaxation (`kernel.rs`) over one kind of graph
//! (`graph.rs`): nodes that emit through a column of an emission table, their
//! predecessor lists, at most one silent node. The graphs are
//!
//! - the HMM itself ([`decode_model`]): node = state;
//! - the trie of the valid state paths ([`PathDecoder`]): node = a position in a path,
//!   emitting through its HMM state, so decoding returns the best *valid* path;
//! - the looped trie of a stream ([`crate::stream`]): a silent node scores the best ended
//!   path, and the next action's first node is entered from it.
//!
//! The drivers: `exact.rs` (dense, emissions in frame blocks, checkpointed back-pointers),
//! `beam.rs` (sparse, emissions only for the live nodes) and the online recogniser of
//! [`crate::stream`]. One step costs O(N + E) for N nodes and E edges, never a dense N x N
//! matrix.
//!
//! **Ties.** Among equal candidates for a node, the one earlier in the node's predecessor
//! list wins: for the HMM the lower state, for a trie node staying before advancing, for a
//! root staying before a restart. Among equal ends, the lower node wins. Every decoder
//! follows this rule, so they return the same path, not only the same score.

pub(crate) mod beam;
pub(crate) mod exact;
pub(crate) mod graph;
pub(crate) mod kernel;
#[cfg(test)]
pub(crate) mod oracle;
mod trie;

pub use trie::PathDecoder;

use crate::error::{PrimError, Result};
use crate::hmm::Model;
use crate::interrupt::Interrupt;

/// A decoder's beam: states more than this many nats below the best are pruned. Positive;
/// infinite means exact decoding. Built only through [`Beam::new`], so every decoder can
/// rely on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beam(f64);

impl Beam {
    /// Exact decoding: nothing is pruned.
    pub const EXACT: Beam = Beam(f64::INFINITY);

    /// A beam of `nats` (positive; `f64::INFINITY` is exact).
    pub fn new(nats: f64) -> Result<Beam> {
        if nats.is_nan() || nats <= 0.0 {
            return Err(PrimError::param(
                "beam",
                format!("must be a positive number of nats, got {nats}"),
            ));
        }
        Ok(Beam(nats))
    }

    /// The width in nats (infinite when exact).
    pub fn nats(self) -> f64 {
        self.0
    }
}

/// Best state path and its natural-log joint probability ln P(x, path).
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub logprob: f64,
    pub path: Vec<usize>,
}

/// The emission columns of a graph: node j emits `em`'s state `used[col[j]]`.
#[derive(Clone, Copy)]
pub(crate) struct Columns<'a> {
    pub(crate) em: &'a crate::emission::Emissions,
    pub(crate) used: &'a [usize],
}

/// Collapses immediate repeats: s1 s1 s2 s2 s2 s3 -> s1 s2 s3.
pub fn collapse(path: &[usize]) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    for &s in path {
        if out.last() != Some(&s) {
            out.push(s);
        }
    }
    out
}

/// The HMM as a decoding graph: node = state, predecessors in increasing order.
pub(crate) fn model_graph(model: &Model) -> Result<graph::Graph> {
    let n = model.n_states();
    graph::Graph::new(
        model.log_start(),
        &model.log_predecessors(),
        (0..n as u32).collect(),
        None,
        None,
    )
}

/// The HMM compiled for decoding (its graph and emission parameters): built once, O(N d^3 +
/// E), and shared by every sequence of a batch.
pub struct ModelDecoder {
    graph: graph::Graph,
    em: crate::emission::Emissions,
    used: Vec<usize>,
}

impl ModelDecoder {
    /// Compiles `model`: its states as graph nodes (predecessors in increasing order, the
    /// tie rule of the module) and its emission parameters.
    pub fn new(model: &Model) -> Result<Self> {
        Ok(ModelDecoder {
            graph: model_graph(model)?,
            em: crate::emission::Emissions::new(model),
            used: (0..model.n_states()).collect(),
        })
    }

    /// Most probable state path of `seq`, exactly ([`Beam::EXACT`]: checkpointed,
    /// O(T (N d^2 + E)) time, O(sqrt(T) N) memory on long sequences) or within a beam.
    /// `None` when no path has non-zero probability.
    pub fn decode(
        &self,
        seq: crate::seq::Seq<'_>,
        beam: Beam,
        stop: &dyn Interrupt,
    ) -> Result<Option<Decoded>> {
        if seq.d != self.em.dim() {
            return Err(PrimError::InvalidInput(format!(
                "sequence has dimension {} but the model was fitted on dimension {}",
                seq.d,
                self.em.dim()
            )));
        }
        let cols = Columns {
            em: &self.em,
            used: &self.used,
        };
        run(&self.graph, cols, seq, beam, stop)
    }
}

/// Most probable state path of `seq` under `model` ([`ModelDecoder::decode`]).
pub fn decode_model(
    model: &Model,
    seq: crate::seq::Seq<'_>,
    beam: Beam,
    stop: &dyn Interrupt,
) -> Result<Option<Decoded>> {
    ModelDecoder::new(model)?.decode(seq, beam, stop)
}

/// Decodes `seq` through `g` (a graph without a silent node), exactly or within `beam`.
fn run(
    g: &graph::Graph,
    cols: Columns<'_>,
    seq: crate::seq::Seq<'_>,
    beam: Beam,
    stop: &dyn Interrupt,
) -> Result<Option<Decoded>> {
    if g.silent.is_some() {
        return Err(PrimError::Internal(
            "an offline decoder was given a graph with a silent node".into(),
        ));
    }
    if seq.t == 0 || g.n() == 0 {
        return Ok(None);
    }
    if beam.nats().is_finite() {
        beam::decode(g, cols, seq, beam.nats(), stop)
    } else {
        exact::decode(g, cols, seq, stop, exact::BACK_BUDGET)
    }
}

#[cfg(test)]
mod tests;
