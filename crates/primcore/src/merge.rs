//! Model merging (thesis Sec. 4.2.2, 4.2.3 and 5.1).
//!
//! Each state of a new chain is compared with every model state by symmetric KL (Eq. 4.2).
//! Pairs below `theta` may merge. The merged pairs form an *alignment*: increasing along the
//! chain and along a topological order of the model, at most one chain state per model
//! state, chosen by dynamic programming to merge as many states as possible (ties: smaller
//! total KL). Because every new edge goes forward in a topological order, merging never
//! creates a back-edge and the model stays left-right (a DAG plus self-loops).
//!
//! A DAG has many topological orders, and parts of the model that no path connects (the legs
//! of different actions) may come in either order. The order used for a chain is the one
//! that follows the chain: among the states that may come next, the one the chain would
//! match earliest goes first (Kahn's algorithm with that priority), so a chain can join
//! parts of the model in the order it visits them whenever that keeps the model acyclic.

use crate::covering::Chain;
use crate::error::{PrimError, Result};
use crate::gaussian::Gaussian;
use crate::hmm::{MergeRule, Model, State};
use crate::kl::sym_kl;
use std::collections::BTreeSet;

/// What happened to one sequence when it was merged.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeOutcome {
    /// Model state id of every chain state.
    pub ids: Vec<usize>,
    /// Number of chain states that were added as new model states.
    pub n_added: usize,
    /// Whether the sequence opened a new type (Sec. 4.2.2).
    pub new_type: bool,
    /// The types the sequence belongs to.
    pub types: BTreeSet<usize>,
}

/// `theta = None` rule of Sec. 5.6.5: half the average symmetric KL of adjacent states in a
/// sequence, averaged over all adjacent pairs of all chains. Falls back to d/2 (one
/// standard deviation apart in every dimension) when no chain has two states.
pub fn default_theta(chains: &[Chain]) -> f64 {
    // summed in sorted order, so the result does not depend on the order of the chains
    let mut kls: Vec<f64> = chains
        .iter()
        .flat_map(|c| c.states.windows(2).map(|w| sym_kl(&w[0], &w[1])))
        .collect();
    kls.sort_by(f64::total_cmp);
    let n = kls.len();
    let total: f64 = kls.iter().sum();
    if n == 0 || total.is_nan() || total <= 0.0 {
        let d = chains
            .iter()
            .find_map(|c| c.states.first())
            .map_or(1, |g| g.dim());
        return 0.5 * d as f64;
    }
    0.5 * total / n as f64
}

/// The monotone alignment of a chain onto the model (see the module doc). Returns, for each
/// chain state, the model state it merges into. O(k M) time and memory for a chain of k
/// states and a model of M states, plus the k*M KL evaluations (O(d^2) each).
pub fn align(model: &Model, chain: &Chain, theta: f64) -> Vec<Option<usize>> {
    align_with_order(model, chain, &|_, _| theta).0
}

/// The merge threshold of a (model state, chain state) pair.
pub type Limit<'a> = &'a dyn Fn(usize, usize) -> f64;

/// The chain-aware topological order of the model (see the module doc): O((N + E) log N).
fn chain_order(model: &Model, best_pos: &[usize]) -> Vec<usize> {
    model
        .topological_order(|i| (best_pos[i], model.rank[i]))
        .unwrap_or_else(|| {
            // not a DAG (cannot happen for models built here): the stored rank
            let mut order: Vec<usize> = (0..model.n_states()).collect();
            order.sort_by_key(|&i| model.rank[i]);
            order
        })
}

/// [`align`] with a threshold per (model state, chain state) pair, and the topological
/// order it used.
fn align_with_order(
    model: &Model,
    chain: &Chain,
    limit: Limit<'_>,
) -> (Vec<Option<usize>>, Vec<usize>) {
    let k = chain.states.len();
    let m = model.n_states();
    if k == 0 || m == 0 {
        return (vec![None; k], (0..m).collect());
    }
    // distances in units of each pair's threshold: below 1 they may merge
    let dist: Vec<f64> = (0..m)
        .flat_map(|j| chain.states.iter().enumerate().map(move |(i, g)| (j, i, g)))
        .map(|(j, i, g)| model.states[j].distance(g) / limit(j, i))
        .map(|v| if v.is_nan() { f64::INFINITY } else { v })
        .collect();
    // earliest chain state that could merge into each model state
    let best_pos: Vec<usize> = (0..m)
        .map(|j| {
            (0..k)
                .find(|&i| dist[j * k + i] < 1.0)
                .unwrap_or(usize::MAX)
        })
        .collect();
    let by_rank = chain_order(model, &best_pos);
    // weight of matching chain state i with the model state at order position j: one match
    // is worth more than any KL saving (k + 1 > k x 1), so the alignment merges as many
    // states as possible and, among those, the closest
    let big = (k + 1) as f64;
    let w = |i: usize, j: usize| -> f64 {
        let dd = dist[by_rank[j] * k + i];
        if dd < 1.0 {
            big + (1.0 - dd)
        } else {
            0.0
        }
    };
    let cols = m + 1;
    let mut dp = vec![0.0f64; (k + 1) * cols];
    let mut wt = vec![0.0f64; k * m];
    for i in 0..k {
        for j in 0..m {
            wt[i * m + j] = w(i, j);
        }
    }
    for i in 1..=k {
        for j in 1..=m {
            let mut best = dp[(i - 1) * cols + j].max(dp[i * cols + j - 1]);
            let wij = wt[(i - 1) * m + (j - 1)];
            if wij > 0.0 {
                best = best.max(dp[(i - 1) * cols + j - 1] + wij);
            }
            dp[i * cols + j] = best;
        }
    }
    let mut out = vec![None; k];
    let (mut i, mut j) = (k, m);
    while i > 0 && j > 0 {
        let here = dp[i * cols + j];
        let wij = wt[(i - 1) * m + (j - 1)];
        if wij > 0.0 && here == dp[(i - 1) * cols + j - 1] + wij {
            out[i - 1] = Some(by_rank[j - 1]);
            i -= 1;
            j -= 1;
        } else if here == dp[(i - 1) * cols + j] {
            i -= 1;
        } else {
            j -= 1;
        }
    }
    (out, by_rank)
}

/// Combines a model state with a matched Gaussian by the chosen rule.
fn combine(state: &mut State, g: &Gaussian, rule: MergeRule, min_covar: f64) -> Result<()> {
    let n = state.n as f64;
    let omega = n / (n + 1.0);
    match rule {
        MergeRule::Mixture => state.components.push((1.0, g.clone())),
        MergeRule::Fusion => {
            let g0 = &state.components[0].1;
            // Eq. 5.3: Sigma^-1 = w Sigma0^-1 + (1-w) Sigma1^-1
            let prec = g0.precision() * omega + g.precision() * (1.0 - omega);
            let cov = prec
                .clone()
                .try_inverse()
                .ok_or(PrimError::NotPositiveDefinite { floor: min_covar })?;
            // Eq. 5.4: mu = Sigma (w Sigma0^-1 mu0 + (1-w) Sigma1^-1 mu1)
            let rhs = g0.precision() * g0.mean_vector() * omega
                + g.precision() * g.mean_vector() * (1.0 - omega);
            let mean = &cov * rhs;
            state.components[0].1 = Gaussian::new(mean.as_slice().to_vec(), cov, 0.0)?;
        }
        MergeRule::Moment => {
            let g0 = &state.components[0].1;
            let dm = g0.mean_vector() - g.mean_vector();
            let mean = g0.mean_vector() * omega + g.mean_vector() * (1.0 - omega);
            let cov = g0.cov() * omega
                + g.cov() * (1.0 - omega)
                + &dm * dm.transpose() * (omega * (1.0 - omega));
            state.components[0].1 = Gaussian::new(mean.as_slice().to_vec(), cov, 0.0)?;
        }
    }
    state.n += 1;
    Ok(())
}

impl Model {
    /// Merges one chain into the model (Sec. 4.2.3) and applies the type logic of
    /// Sec. 4.2.2: a chain that merges completely into states sharing a type is of that type;
    /// one that adds states, or whose states have no type in common, opens a new type whose
    /// label is appended to every state it passes through.
    pub fn merge_chain(&mut self, chain: &Chain, theta: f64) -> Result<MergeOutcome> {
        self.merge_chain_with(chain, &|_, _| theta)
    }

    /// [`Model::merge_chain`] with a threshold per (model state, chain state) pair.
    pub fn merge_chain_with(&mut self, chain: &Chain, limit: Limit<'_>) -> Result<MergeOutcome> {
        if let Some(g) = chain.states.first() {
            if self.states.is_empty() {
                self.d = g.dim();
            } else if g.dim() != self.d {
                return Err(PrimError::InvalidInput(format!(
                    "chain of dimension {} cannot merge into a model of dimension {}",
                    g.dim(),
                    self.d
                )));
            }
        }
        let (matches, order) = align_with_order(self, chain, limit);
        let n_added = matches.iter().filter(|m| m.is_none()).count();
        // Types shared by every matched state.
        let mut common: Option<BTreeSet<usize>> = None;
        for &j in matches.iter().flatten() {
            let l = &self.states[j].labels;
            common = Some(match common {
                None => l.clone(),
                Some(c) => c.intersection(l).copied().collect(),
            });
        }
        let existing = match (&common, n_added) {
            (Some(c), 0) if !c.is_empty() => Some(c.clone()),
            _ => None,
        };
        let new_type = existing.is_none();
        let types = match &existing {
            Some(c) => c.clone(),
            None => BTreeSet::from([self.n_types]),
        };

        // Ranks: new states go evenly between the ranks of their matched neighbours.
        // ranks follow the order the alignment used, so they stay topological
        let mut fr: Vec<f64> = vec![0.0; self.n_states()];
        for (pos, &s) in order.iter().enumerate() {
            fr[s] = pos as f64;
        }
        let k = chain.states.len();
        let mut ids = Vec::with_capacity(k);
        let mut i = 0;
        while i < k {
            if let Some(j) = matches[i] {
                combine(
                    &mut self.states[j],
                    &chain.states[i],
                    self.rule,
                    self.min_covar,
                )?;
                ids.push(j);
                i += 1;
                continue;
            }
            let run_end = (i..k).find(|&x| matches[x].is_some()).unwrap_or(k);
            let len = (run_end - i) as f64;
            // A leading run goes below every state and a trailing run above every state,
            // which leaves later sequences the most freedom; a run between two matches goes
            // between their ranks.
            let lowest = fr.iter().copied().fold(f64::INFINITY, f64::min);
            let highest = fr.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let (lo, hi) = match (i, run_end < k) {
                (0, true) => (lowest - len - 1.0, lowest),
                (0, false) if fr.is_empty() => (-1.0, len),
                (0, false) => (highest, highest + len + 1.0),
                (_, true) => (
                    fr[ids[i - 1]],
                    matches[run_end].map_or(highest + 1.0, |j| fr[j]),
                ),
                (_, false) => (highest, highest + len + 1.0),
            };
            for (step, x) in (i..run_end).enumerate() {
                let id = self.push_state(State::new(chain.states[x].clone(), self.n_types));
                fr.push(lo + (hi - lo) * (step as f64 + 1.0) / (len + 1.0));
                ids.push(id);
            }
            i = run_end;
        }
        let mut order: Vec<usize> = (0..fr.len()).collect();
        order.sort_by(|&a, &b| fr[a].total_cmp(&fr[b]));
        for (r, &s) in order.iter().enumerate() {
            self.rank[s] = r;
        }
        if new_type {
            for &j in &ids {
                self.states[j].labels.insert(self.n_types);
            }
            self.n_types += 1;
        }
        self.count_chain(chain, &ids);
        Ok(MergeOutcome {
            ids,
            n_added,
            new_type,
            types,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::covering::cover;
    use crate::seq::Seq;

    fn chain(points: &[(f64, f64)], per: usize) -> Chain {
        // polyline through the points, `per` frames per leg
        let mut x = Vec::new();
        for w in points.windows(2) {
            for s in 0..per {
                let a = s as f64 / per as f64;
                x.push(w[0].0 + a * (w[1].0 - w[0].0));
                x.push(w[0].1 + a * (w[1].1 - w[0].1));
            }
        }
        let last = points[points.len() - 1];
        x.push(last.0);
        x.push(last.1);
        let t = x.len() / 2;
        let cfg = crate::covering::test_config(1.0, 0.25);
        cover(Seq::new(&x, t, 2).unwrap(), &cfg, 0).unwrap()
    }

    #[test]
    fn shared_head_merges_and_tails_are_added() {
        let a = chain(&[(0.0, 0.0), (4.0, 0.0), (8.0, 0.0)], 40);
        let b = chain(&[(0.0, 0.0), (4.0, 0.0), (4.0, 4.0)], 40);
        let theta = default_theta(&[a.clone(), b.clone()]);
        let mut m = Model::empty(2, MergeRule::Fusion, 1e-6);
        let o1 = m.merge_chain(&a, theta).unwrap();
        assert!(o1.new_type);
        let o2 = m.merge_chain(&b, theta).unwrap();
        assert!(o2.new_type);
        assert_eq!(&o2.ids[..4], &o1.ids[..4], "head merges");
        assert!(
            o2.ids[4..].iter().all(|id| !o1.ids.contains(id)),
            "tail is new"
        );
        assert_eq!(m.states[o1.ids[0]].labels, BTreeSet::from([0, 1]));
        assert_eq!(m.states[o1.ids[7]].labels, BTreeSet::from([0]));
        // a repetition of `a` is of type 0 and adds nothing
        let o3 = m.merge_chain(&a, theta).unwrap();
        assert!(!o3.new_type);
        assert_eq!(o3.n_added, 0);
        assert_eq!(o3.types, BTreeSet::from([0]));
        // ranks stay topological
        for (i, row) in m.trans.iter().enumerate() {
            for &j in row.keys() {
                assert!(j == i || m.rank[i] < m.rank[j]);
            }
        }
    }

    #[test]
    fn alignment_is_one_to_one_and_monotone() {
        let a = chain(&[(0.0, 0.0), (10.0, 0.0)], 100);
        let mut m = Model::empty(2, MergeRule::Fusion, 1e-6);
        m.merge_chain(&a, 2.0).unwrap();
        // a chain that goes out and back would like to reuse states twice
        let b = chain(&[(0.0, 0.0), (5.0, 0.0), (0.0, 0.0)], 50);
        let al = align(&m, &b, 2.0);
        let matched: Vec<usize> = al.iter().flatten().copied().collect();
        let set: BTreeSet<usize> = matched.iter().copied().collect();
        assert_eq!(
            set.len(),
            matched.len(),
            "at most one chain state per model state"
        );
        assert!(matched.windows(2).all(|w| m.rank[w[0]] < m.rank[w[1]]));
    }

    #[test]
    fn alignment_maximises_the_number_of_merges() {
        // model states at 0, 1, 2 (unit variance); chain at 1.3, 2.3, 3.3: all pairs within
        // theta = 1 are at KL 0.845 or more; three merges beat two closer ones
        let g = |m: f64| Gaussian::new(vec![m], nalgebra::DMatrix::identity(1, 1), 0.0).unwrap();
        let mut model = Model::empty(1, MergeRule::Fusion, 0.0);
        let base = Chain {
            states: vec![g(0.0), g(1.0), g(2.0)],
            frames: vec![3; 3],
            starts: vec![0, 3, 6],
        };
        model.merge_chain(&base, 1.0).unwrap();
        let new = Chain {
            states: vec![g(1.3), g(2.3), g(3.3)],
            frames: vec![3; 3],
            starts: vec![0, 3, 6],
        };
        let al = align(&model, &new, 1.0);
        let n = al.iter().filter(|m| m.is_some()).count();
        let best: usize = {
            // brute force over monotone matchings
            let mut best = 0;
            for a in 0..4usize.pow(3) {
                let pick: Vec<usize> = (0..3).map(|i| (a / 4usize.pow(i)) % 4).collect();
                let sel: Vec<(usize, usize)> = pick
                    .iter()
                    .enumerate()
                    .filter(|(_, &p)| p < 3)
                    .map(|(i, &p)| (i, p))
                    .collect();
                let mono = sel.windows(2).all(|w| w[0].1 < w[1].1);
                let ok = sel
                    .iter()
                    .all(|&(i, p)| model.states[p].distance(&new.states[i]) < 1.0);
                if mono && ok {
                    best = best.max(sel.len());
                }
            }
            best
        };
        assert_eq!(n, best);
    }

    #[test]
    fn fusion_weights_follow_omega() {
        let g0 = Gaussian::new(vec![0.0], nalgebra::DMatrix::identity(1, 1), 0.0).unwrap();
        let g1 = Gaussian::new(vec![1.0], nalgebra::DMatrix::identity(1, 1), 0.0).unwrap();
        let mut s = State::new(g0, 0);
        s.n = 3; // omega = 3/4
        combine(&mut s, &g1, MergeRule::Fusion, 0.0).unwrap();
        assert!((s.components[0].1.mean()[0] - 0.25).abs() < 1e-12);
        assert!((s.components[0].1.cov()[(0, 0)] - 1.0).abs() < 1e-12);
        assert_eq!(s.n, 4);
    }

    #[test]
    fn moment_merge_keeps_spread() {
        let g0 = Gaussian::new(vec![0.0], nalgebra::DMatrix::identity(1, 1), 0.0).unwrap();
        let g1 = Gaussian::new(vec![2.0], nalgebra::DMatrix::identity(1, 1), 0.0).unwrap();
        let mut s = State::new(g0, 0);
        combine(&mut s, &g1, MergeRule::Moment, 0.0).unwrap();
        assert!((s.components[0].1.mean()[0] - 1.0).abs() < 1e-12);
        assert!((s.components[0].1.cov()[(0, 0)] - 2.0).abs() < 1e-12);
    }
}
