//! Plain parts of a [`Model`] for persistence and pickling, and their validation on the way
//! back: a damaged or foreign set of parts gives [`PrimError::ModelFormat`], never a panic or
//! a model with invalid probabilities.

use crate::covering::Chain;
use crate::error::{PrimError, Result};
use crate::gaussian::Gaussian;
use crate::hmm::{MergeRule, Model, State};
use crate::profile::SegStats;
use nalgebra::DMatrix;
use std::collections::{BTreeMap, BTreeSet};

/// A model as flat arrays. Components are listed state by state.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelParts {
    pub d: usize,
    pub rule: String,
    pub min_covar: f64,
    pub n_types: usize,
    /// Per state: number of sequences that built it.
    pub state_n: Vec<usize>,
    /// Per state: its labels.
    pub state_labels: Vec<Vec<usize>>,
    pub rank: Vec<usize>,
    /// Per component: owning state, weight, mean (d), covariance (d*d row-major).
    pub comp_state: Vec<usize>,
    pub comp_weight: Vec<f64>,
    pub comp_mean: Vec<f64>,
    pub comp_cov: Vec<f64>,
    /// Transition counts (from, to, count) and start counts (state, count).
    pub trans: Vec<(usize, usize, f64)>,
    pub start: Vec<(usize, f64)>,
}

fn bad(msg: impl Into<String>) -> PrimError {
    PrimError::ModelFormat(msg.into())
}

impl Model {
    pub fn to_parts(&self) -> ModelParts {
        let d = self.d;
        let mut p = ModelParts {
            d,
            rule: match self.rule {
                MergeRule::Fusion => "fusion",
                MergeRule::Mixture => "mixture",
                MergeRule::Moment => "moment",
            }
            .to_string(),
            min_covar: self.min_covar,
            n_types: self.n_types,
            state_n: self.states.iter().map(|s| s.n).collect(),
            state_labels: self
                .states
                .iter()
                .map(|s| s.labels.iter().copied().collect())
                .collect(),
            rank: self.rank.clone(),
            comp_state: Vec::new(),
            comp_weight: Vec::new(),
            comp_mean: Vec::new(),
            comp_cov: Vec::new(),
            trans: Vec::new(),
            start: self.start.iter().map(|(i, c)| (*i, *c)).collect(),
        };
        for (i, s) in self.states.iter().enumerate() {
            for (w, g) in &s.components {
                p.comp_state.push(i);
                p.comp_weight.push(*w);
                p.comp_mean.extend_from_slice(g.mean());
                for r in 0..d {
                    for c in 0..d {
                        p.comp_cov.push(g.cov()[(r, c)]);
                    }
                }
            }
            for (j, c) in &self.trans[i] {
                p.trans.push((i, *j, *c));
            }
        }
        p
    }

    /// Rebuilds and validates a model: sizes, indices, finite non-negative counts, every
    /// state with a component and a non-empty transition row, symmetric positive-definite
    /// covariances, a topological rank.
    pub fn from_parts(p: &ModelParts) -> Result<Model> {
        let d = p.d;
        let n = p.state_n.len();
        if d == 0 || d > 4096 {
            return Err(bad(format!("dimension {d} is out of range")));
        }
        let rule: MergeRule = p
            .rule
            .parse()
            .map_err(|_| bad(format!("unknown merge rule {:?}", p.rule)))?;
        if !(p.min_covar.is_finite() && p.min_covar >= 0.0) {
            return Err(bad("min_covar must be finite and >= 0"));
        }
        if p.state_labels.len() != n || p.rank.len() != n {
            return Err(bad("state arrays have inconsistent lengths"));
        }
        let nc = p.comp_state.len();
        if p.comp_weight.len() != nc
            || p.comp_mean.len() != nc * d
            || p.comp_cov.len() != nc * d * d
        {
            return Err(bad("component arrays have inconsistent lengths"));
        }
        let mut rank_seen = vec![false; n];
        for &r in &p.rank {
            if r >= n || rank_seen[r] {
                return Err(bad("rank is not a permutation of the states"));
            }
            rank_seen[r] = true;
        }
        let mut comps: Vec<Vec<(f64, Gaussian)>> = vec![Vec::new(); n];
        for k in 0..nc {
            let s = p.comp_state[k];
            let w = p.comp_weight[k];
            if s >= n {
                return Err(bad(format!("component {k} refers to state {s} of {n}")));
            }
            if !(w.is_finite() && w > 0.0) {
                return Err(bad(format!("component {k} has weight {w}")));
            }
            let cov = DMatrix::from_row_slice(d, d, &p.comp_cov[k * d * d..(k + 1) * d * d]);
            let asym = (&cov - cov.transpose()).abs().max();
            if asym.is_nan() || asym > 1e-9 * (1.0 + cov.abs().max()) {
                return Err(bad(format!("covariance of component {k} is not symmetric")));
            }
            if cov.clone().cholesky().is_none() {
                return Err(bad(format!(
                    "covariance of component {k} is not positive definite"
                )));
            }
            let g = Gaussian::new(p.comp_mean[k * d..(k + 1) * d].to_vec(), cov, 0.0)
                .map_err(|e| bad(format!("component {k}: {e}")))?;
            comps[s].push((w, g));
        }
        let mut trans: Vec<BTreeMap<usize, f64>> = vec![BTreeMap::new(); n];
        for &(i, j, c) in &p.trans {
            if i >= n || j >= n || !(c.is_finite() && c > 0.0) {
                return Err(bad(format!("transition ({i}, {j}, {c}) is invalid")));
            }
            if i != j && p.rank[i] >= p.rank[j] {
                return Err(bad(format!(
                    "transition {i} -> {j} goes against the rank order"
                )));
            }
            trans[i].insert(j, c);
        }
        let mut start = BTreeMap::new();
        for &(i, c) in &p.start {
            if i >= n || !(c.is_finite() && c > 0.0) {
                return Err(bad(format!("start count ({i}, {c}) is invalid")));
            }
            start.insert(i, c);
        }
        if n > 0 && start.is_empty() {
            return Err(bad("the model has states but no start state"));
        }
        let mut states = Vec::with_capacity(n);
        for (i, cs) in comps.into_iter().enumerate() {
            if cs.is_empty() {
                return Err(bad(format!("state {i} has no Gaussian")));
            }
            if trans[i].is_empty() {
                return Err(bad(format!("state {i} has no transitions")));
            }
            if rule != MergeRule::Mixture && cs.len() != 1 {
                return Err(bad(format!(
                    "state {i} has {} components under merge rule {}",
                    cs.len(),
                    p.rule
                )));
            }
            states.push(State {
                components: cs,
                n: p.state_n[i],
                labels: p.state_labels[i].iter().copied().collect::<BTreeSet<_>>(),
            });
        }
        Ok(Model {
            d,
            states,
            trans,
            start,
            rank: p.rank.clone(),
            n_types: p.n_types,
            rule,
            min_covar: p.min_covar,
        })
    }
}

/// The covering chains an exact incremental fit keeps ([`crate::fit::refit_with`]), as flat
/// arrays: per chain its number of states; per state its frame count, first frame, mean (d)
/// and covariance (d*d row-major, floor included).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChainParts {
    pub d: usize,
    pub lens: Vec<usize>,
    pub frames: Vec<usize>,
    pub starts: Vec<usize>,
    pub means: Vec<f64>,
    pub covs: Vec<f64>,
}

impl ChainParts {
    pub fn from_chains(d: usize, chains: &[Chain]) -> Self {
        let mut p = ChainParts {
            d,
            ..Default::default()
        };
        for c in chains {
            p.lens.push(c.states.len());
            p.frames.extend_from_slice(&c.frames);
            p.starts.extend_from_slice(&c.starts);
            for g in &c.states {
                p.means.extend_from_slice(g.mean());
                let cov = g.cov();
                for i in 0..d {
                    for j in 0..d {
                        p.covs.push(cov[(i, j)]);
                    }
                }
            }
        }
        p
    }

    /// Rebuilds the chains bit-identically (the stored covariances already carry their
    /// floor, so none is added again); damaged parts give [`PrimError::ModelFormat`].
    pub fn to_chains(&self) -> Result<Vec<Chain>> {
        let d = self.d;
        if d == 0 || d > 4096 {
            return Err(bad(format!("chain dimension {d} is out of range")));
        }
        let n: usize = self
            .lens
            .iter()
            .try_fold(0usize, |a, &l| a.checked_add(l))
            .ok_or_else(|| bad("chain lengths overflow"))?;
        if self.frames.len() != n
            || self.starts.len() != n
            || self.means.len() != n.saturating_mul(d)
            || self.covs.len() != n.saturating_mul(d * d)
        {
            return Err(bad("chain arrays have inconsistent lengths"));
        }
        let mut out = Vec::with_capacity(self.lens.len());
        let mut k = 0usize;
        for (c, &len) in self.lens.iter().enumerate() {
            if len == 0 {
                return Err(bad(format!("chain {c} has no states")));
            }
            let mut chain = Chain {
                states: Vec::with_capacity(len),
                frames: self.frames[k..k + len].to_vec(),
                starts: self.starts[k..k + len].to_vec(),
            };
            if chain.frames.contains(&0) || chain.starts.windows(2).any(|w| w[0] >= w[1]) {
                return Err(bad(format!("chain {c} has invalid frame ranges")));
            }
            for s in k..k + len {
                let cov = DMatrix::from_row_slice(d, d, &self.covs[s * d * d..(s + 1) * d * d]);
                if cov != cov.transpose() || cov.clone().cholesky().is_none() {
                    return Err(bad(format!(
                        "covariance of state {} of chain {c} is not symmetric positive definite",
                        s - k
                    )));
                }
                let g = Gaussian::new(self.means[s * d..(s + 1) * d].to_vec(), cov, 0.0)
                    .map_err(|e| bad(format!("chain {c}: {e}")))?;
                chain.states.push(g);
            }
            out.push(chain);
            k += len;
        }
        Ok(out)
    }
}

/// The segment statistics a pooled incremental fit keeps ([`crate::pool`]), as flat arrays:
/// per sequence its number of segments; per segment its frame count, mean (d) and scatter
/// (d*d row-major).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SegmentParts {
    pub d: usize,
    pub lens: Vec<usize>,
    pub n: Vec<f64>,
    pub means: Vec<f64>,
    pub scatter: Vec<f64>,
}

impl SegmentParts {
    pub fn from_segments(d: usize, segs: &[Vec<SegStats>]) -> Self {
        let mut p = SegmentParts {
            d,
            ..Default::default()
        };
        for s in segs {
            p.lens.push(s.len());
            for g in s {
                p.n.push(g.n);
                p.means.extend_from_slice(&g.mean);
                p.scatter.extend_from_slice(&g.scatter);
            }
        }
        p
    }

    /// The statistics again; damaged parts (inconsistent lengths, non-finite values, a
    /// frame count below one, a scatter matrix that is not symmetric with a non-negative
    /// diagonal) give [`PrimError::ModelFormat`].
    pub fn to_segments(&self) -> Result<Vec<Vec<SegStats>>> {
        let d = self.d;
        if d == 0 || d > 4096 {
            return Err(bad(format!("segment dimension {d} is out of range")));
        }
        let n: usize = self
            .lens
            .iter()
            .try_fold(0usize, |a, &l| a.checked_add(l))
            .ok_or_else(|| bad("segment counts overflow"))?;
        if self.n.len() != n
            || self.means.len() != n.saturating_mul(d)
            || self.scatter.len() != n.saturating_mul(d * d)
        {
            return Err(bad("segment arrays have inconsistent lengths"));
        }
        let mut out = Vec::with_capacity(self.lens.len());
        let mut k = 0usize;
        for (c, &len) in self.lens.iter().enumerate() {
            if len == 0 {
                return Err(bad(format!("sequence {c} has no segments")));
            }
            let mut segs = Vec::with_capacity(len);
            for s in k..k + len {
                let mean = self.means[s * d..(s + 1) * d].to_vec();
                let scatter = self.scatter[s * d * d..(s + 1) * d * d].to_vec();
                let ok = self.n[s].is_finite()
                    && self.n[s] >= 1.0
                    && mean.iter().chain(&scatter).all(|v| v.is_finite())
                    && (0..d).all(|i| scatter[i * d + i] >= 0.0)
                    && (0..d).all(|i| (0..d).all(|j| scatter[i * d + j] == scatter[j * d + i]));
                if !ok {
                    return Err(bad(format!("segment {} of sequence {c} is damaged", s - k)));
                }
                segs.push(SegStats {
                    n: self.n[s],
                    mean,
                    scatter,
                });
            }
            out.push(segs);
            k += len;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::covering::cover;
    use crate::seq::Seq;

    #[test]
    fn round_trip_and_damage() {
        let x: Vec<f64> = (0..50)
            .flat_map(|i| [i as f64 * 0.1, (i as f64 * 0.1).sin()])
            .collect();
        let cfg = crate::covering::test_config(0.5, 0.1);
        let ch = cover(Seq::new(&x, 50, 2).unwrap(), &cfg, 0).unwrap();
        let m = Model::from_chain(&ch, MergeRule::Fusion, 1e-6);
        let parts = m.to_parts();
        let back = Model::from_parts(&parts).unwrap();
        assert_eq!(back.to_parts(), parts);
        let mut broken = parts.clone();
        broken.comp_cov[0] = -1.0;
        assert!(matches!(
            Model::from_parts(&broken),
            Err(PrimError::ModelFormat(_))
        ));
        let mut broken = parts.clone();
        broken.trans.push((5, 0, 1.0));
        assert!(matches!(
            Model::from_parts(&broken),
            Err(PrimError::ModelFormat(_))
        ));
        let mut broken = parts.clone();
        broken.comp_mean.pop();
        assert!(matches!(
            Model::from_parts(&broken),
            Err(PrimError::ModelFormat(_))
        ));
        let mut broken = parts;
        broken.trans.push((1, 0, 1.0)); // against the rank order: a back-edge
        assert!(matches!(
            Model::from_parts(&broken),
            Err(PrimError::ModelFormat(_))
        ));
    }
}
