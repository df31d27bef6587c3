//! The merged hidden Markov model: Gaussian states with label sets, sparse transition counts.
//!
//! A per-sequence left-right HMM (thesis Sec. 4.2.1) is the special case built by
//! [`Model::from_chain`]: state i goes to itself or to i+1 and the chain starts in state 0.
//! Probabilities always come from counts, so each transition row sums to 1.

use crate::covering::Chain;
use crate::error::{PrimError, Result};
use crate::gaussian::Gaussian;
use crate::kl::sym_kl;
use std::collections::{BTreeMap, BTreeSet};

/// How a matched state of a new sequence is combined with a model state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MergeRule {
    /// Information-form fusion, Eq. 5.3/5.4 with omega = n/(n+1) (Ch. 5).
    Fusion,
    /// Keep a mixture of the merged Gaussians (Ch. 4).
    Mixture,
    /// Moment-matched collapse: keeps the between-sequence spread.
    Moment,
}

impl std::str::FromStr for MergeRule {
    type Err = PrimError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "fusion" => Ok(Self::Fusion),
            "mixture" => Ok(Self::Mixture),
            "moment" => Ok(Self::Moment),
            _ => Err(PrimError::param(
                "merge",
                format!("unknown rule {s:?}; use \"fusion\", \"mixture\" or \"moment\""),
            )),
        }
    }
}

/// One hidden state.
#[derive(Debug, Clone)]
pub struct State {
    /// Mixture components (weight, Gaussian); a single component except under `Mixture`.
    pub components: Vec<(f64, Gaussian)>,
    /// Number of sequences that created or modified the state (the n of omega = n/(n+1)).
    pub n: usize,
    /// Sequence types passing through the state (thesis Sec. 4.2.1.1).
    pub labels: BTreeSet<usize>,
}

impl State {
    pub fn new(g: Gaussian, label: usize) -> Self {
        Self {
            components: vec![(1.0, g)],
            n: 1,
            labels: BTreeSet::from([label]),
        }
    }

    /// Natural-log emission density at `x`. O(c d^2) for c components.
    pub fn log_pdf(&self, x: &[f64]) -> f64 {
        if self.components.len() == 1 {
            return self.components[0].1.log_pdf(x);
        }
        let total: f64 = self.components.iter().map(|(w, _)| w).sum();
        let lps: Vec<f64> = self
            .components
            .iter()
            .map(|(w, g)| (w / total).ln() + g.log_pdf(x))
            .collect();
        logsumexp(&lps)
    }

    /// Distance to a candidate Gaussian: symmetric KL, component-wise minimum for
    /// mixtures (thesis Sec. 4.2.3).
    pub fn distance(&self, g: &Gaussian) -> f64 {
        self.components
            .iter()
            .map(|(_, c)| sym_kl(c, g))
            .fold(f64::INFINITY, f64::min)
    }

    /// Mean and covariance of the state (of the moment-matched mixture if several).
    pub fn moments(&self) -> (Vec<f64>, nalgebra::DMatrix<f64>) {
        if self.components.len() == 1 {
            let g = &self.components[0].1;
            return (g.mean().to_vec(), g.cov().clone());
        }
        let d = self.components[0].1.dim();
        let total: f64 = self.components.iter().map(|(w, _)| w).sum();
        let mut mean = nalgebra::DVector::<f64>::zeros(d);
        for (w, g) in &self.components {
            mean += g.mean_vector() * (w / total);
        }
        let mut cov = nalgebra::DMatrix::<f64>::zeros(d, d);
        for (w, g) in &self.components {
            let dm = g.mean_vector() - &mean;
            cov += (g.cov() + &dm * dm.transpose()) * (w / total);
        }
        (mean.as_slice().to_vec(), cov)
    }
}

pub(crate) fn logsumexp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

/// The merged model. State ids are indices into `states`; `rank` is a topological order
/// (every transition goes from a lower to a higher rank, besides self-loops).
#[derive(Debug, Clone)]
pub struct Model {
    pub d: usize,
    pub states: Vec<State>,
    /// Transition counts: `trans[i][j]` (self-loops included).
    pub trans: Vec<BTreeMap<usize, f64>>,
    pub start: BTreeMap<usize, f64>,
    pub rank: Vec<usize>,
    pub n_types: usize,
    pub rule: MergeRule,
    pub min_covar: f64,
}

impl Model {
    /// An empty model for `d`-dimensional data.
    pub fn empty(d: usize, rule: MergeRule, min_covar: f64) -> Self {
        Self {
            d,
            states: Vec::new(),
            trans: Vec::new(),
            start: BTreeMap::new(),
            rank: Vec::new(),
            n_types: 0,
            rule,
            min_covar,
        }
    }

    /// The per-sequence left-right HMM of one chain (type 0).
    pub fn from_chain(chain: &Chain, rule: MergeRule, min_covar: f64) -> Self {
        let d = chain.states.first().map_or(0, |g| g.dim());
        let mut m = Self::empty(d, rule, min_covar);
        m.n_types = 1;
        let ids: Vec<usize> = chain
            .states
            .iter()
            .map(|g| m.push_state(State::new(g.clone(), 0)))
            .collect();
        m.count_chain(chain, &ids);
        m
    }

    pub fn n_states(&self) -> usize {
        self.states.len()
    }

    pub(crate) fn push_state(&mut self, s: State) -> usize {
        self.states.push(s);
        self.trans.push(BTreeMap::new());
        self.rank.push(self.rank.len());
        self.states.len() - 1
    }

    /// Adds the start, self-loop and forward counts of one chain mapped onto model ids.
    /// The self-loop count is the segment's frame count (one pseudo-count above the ML
    /// value frames-1), so no state has a zero self-loop and rows never sum to zero.
    pub(crate) fn count_chain(&mut self, chain: &Chain, ids: &[usize]) {
        if let Some(&first) = ids.first() {
            *self.start.entry(first).or_insert(0.0) += 1.0;
        }
        for (k, &i) in ids.iter().enumerate() {
            *self.trans[i].entry(i).or_insert(0.0) += chain.frames[k] as f64;
            if let Some(&j) = ids.get(k + 1) {
                *self.trans[i].entry(j).or_insert(0.0) += 1.0;
            }
        }
    }

    /// Normalised sparse transition rows: `rows[i]` lists (j, p_ij), sum exactly 1 up to
    /// the last rounding (the largest entry absorbs the residual).
    pub fn transition_rows(&self) -> Vec<Vec<(usize, f64)>> {
        self.trans.iter().map(normalise).collect()
    }

    /// Normalised start distribution as (state, probability).
    pub fn start_probs(&self) -> Vec<(usize, f64)> {
        normalise(&self.start)
    }

    /// Log emission table, row-major `t x n_states`. O(t n d^2). The tests' reference for
    /// the decoders' batched emissions.
    #[cfg(test)]
    pub(crate) fn log_emissions(&self, data: &[f64], t: usize) -> Vec<f64> {
        crate::emission::Emissions::new(self).table(data, t)
    }

    /// Predecessor lists with log transition probabilities, for Viterbi: `preds[j]` lists
    /// (i, ln p_ij).
    pub fn log_predecessors(&self) -> Vec<Vec<(usize, f64)>> {
        let mut preds = vec![Vec::new(); self.states.len()];
        for (i, row) in self.transition_rows().into_iter().enumerate() {
            for (j, p) in row {
                preds[j].push((i, p.ln()));
            }
        }
        preds
    }

    /// Dense log start vector (-inf where the model never starts).
    pub fn log_start(&self) -> Vec<f64> {
        let mut v = vec![f64::NEG_INFINITY; self.states.len()];
        for (i, p) in self.start_probs() {
            v[i] = p.ln();
        }
        v
    }

    /// A topological order of the states (self-loops ignored) by Kahn's algorithm, taking
    /// among the states whose predecessors are all placed the one with the smallest `key`.
    /// `None` when the transitions have a cycle. O((N + E) log N).
    pub fn topological_order<K: Ord>(&self, key: impl Fn(usize) -> K) -> Option<Vec<usize>> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let n = self.n_states();
        let mut indeg = vec![0usize; n];
        for (i, row) in self.trans.iter().enumerate() {
            for &j in row.keys() {
                if j != i {
                    indeg[j] += 1;
                }
            }
        }
        let mut heap: BinaryHeap<Reverse<(K, usize)>> = (0..n)
            .filter(|&i| indeg[i] == 0)
            .map(|i| Reverse((key(i), i)))
            .collect();
        let mut order = Vec::with_capacity(n);
        while let Some(Reverse((_, i))) = heap.pop() {
            order.push(i);
            for &j in self.trans[i].keys() {
                if j != i {
                    indeg[j] -= 1;
                    if indeg[j] == 0 {
                        heap.push(Reverse((key(j), j)));
                    }
                }
            }
        }
        (order.len() == n).then_some(order)
    }

    /// Keeps only the states in `keep` (any order), renumbered by their rank. Transitions
    /// to dropped states are removed and rows renormalise through the counts. Returns the
    /// old id of every new state.
    pub fn retain(&mut self, keep: &BTreeSet<usize>) -> Vec<usize> {
        let mut old: Vec<usize> = keep
            .iter()
            .copied()
            .filter(|&i| i < self.states.len())
            .collect();
        old.sort_by_key(|&i| self.rank[i]);
        let mut new_of = vec![usize::MAX; self.states.len()];
        for (n, &o) in old.iter().enumerate() {
            new_of[o] = n;
        }
        let states = old.iter().map(|&o| self.states[o].clone()).collect();
        let trans = old
            .iter()
            .map(|&o| {
                self.trans[o]
                    .iter()
                    .filter(|(j, _)| new_of[**j] != usize::MAX)
                    .map(|(j, c)| (new_of[*j], *c))
                    .collect()
            })
            .collect();
        self.start = self
            .start
            .iter()
            .filter(|(j, _)| new_of[**j] != usize::MAX)
            .map(|(j, c)| (new_of[*j], *c))
            .collect();
        self.states = states;
        self.trans = trans;
        self.rank = (0..old.len()).collect();
        old
    }
}

fn normalise(row: &BTreeMap<usize, f64>) -> Vec<(usize, f64)> {
    // divide by the largest count first so that huge counts cannot overflow the sum
    let top = row.values().copied().fold(0.0, f64::max);
    if !(top > 0.0 && top.is_finite()) {
        return Vec::new();
    }
    let total: f64 = row.values().map(|c| c / top).sum();
    let mut out: Vec<(usize, f64)> = row.iter().map(|(j, c)| (*j, c / top / total)).collect();
    // Let the largest entry absorb the rounding residual so the row sums to 1.
    if let Some(big) = (0..out.len()).max_by(|&a, &b| out[a].1.total_cmp(&out[b].1)) {
        let rest: f64 = out
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != big)
            .map(|(_, e)| e.1)
            .sum();
        out[big].1 = 1.0 - rest;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::covering::cover;
    use crate::seq::Seq;

    pub(crate) fn line_chain(len: f64, t: usize) -> Chain {
        let x: Vec<f64> = (0..t)
            .flat_map(|i| [len * i as f64 / (t - 1) as f64, 0.0])
            .collect();
        let cfg = crate::covering::test_config(1.0, 0.2);
        cover(Seq::new(&x, t, 2).unwrap(), &cfg, 0).unwrap()
    }

    #[test]
    fn left_right_chain_rows_sum_to_one() {
        let ch = line_chain(5.0, 51);
        let m = Model::from_chain(&ch, MergeRule::Fusion, 1e-6);
        assert_eq!(m.n_states(), 5);
        for (i, row) in m.transition_rows().iter().enumerate() {
            let s: f64 = row.iter().map(|e| e.1).sum();
            assert!((s - 1.0).abs() < 1e-15);
            for &(j, _) in row {
                assert!(j == i || j == i + 1, "left-right only");
            }
        }
        assert_eq!(m.start_probs(), vec![(0, 1.0)]);
    }

    #[test]
    fn mixture_log_pdf_is_a_proper_mixture() {
        let g1 = Gaussian::new(vec![0.0], nalgebra::DMatrix::identity(1, 1), 0.0).unwrap();
        let g2 = Gaussian::new(vec![2.0], nalgebra::DMatrix::identity(1, 1), 0.0).unwrap();
        let mut s = State::new(g1.clone(), 0);
        s.components.push((1.0, g2.clone()));
        let x = [0.7];
        let expect = (0.5 * g1.log_pdf(&x).exp() + 0.5 * g2.log_pdf(&x).exp()).ln();
        assert!((s.log_pdf(&x) - expect).abs() < 1e-12);
        let (m, c) = s.moments();
        assert!((m[0] - 1.0).abs() < 1e-12);
        assert!((c[(0, 0)] - 2.0).abs() < 1e-12);
    }
}
