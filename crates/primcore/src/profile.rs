//! Type profiles: the demonstrations of one type pooled into one chain of states.
//!
//! The thesis merges every demonstration's chain into the model on its own (Sec. 4.2.3), with
//! states widened by an assumed between-repetition variance sigma_l (Sec. 4.2.1.1). When the
//! demonstrations of one motion differ by more than sigma_l, as recordings of people do, each
//! new demonstration adds states of its own and the model grows with the data. A profile
//! instead pools all demonstrations of a type (Sec. 4.2.2: the sequences the model explains
//! as one kind) into one left-right chain whose states are estimated from every
//! demonstration's frames, so sigma_l is *learned* per state: a state's covariance is the
//! spread of the frames of all demonstrations at that point of the motion.
//!
//! 1. Reference: among (a canonical sample of at most [`ProfileConfig::sample`]) chains of the
//!    type, the medoid under open-end DTW of the segment means (the shorter chain against a
//!    prefix of the longer, so that a short push and a long one of the same direction are
//!    close), then the longest chain among the 75 % closest to it, so that the profile
//!    reaches as far as the type's typical long demonstrations.
//! 2. Initial alignment: each chain's segments to the reference's by open-end DTW.
//! 3. Viterbi training (hard EM) on the segment statistics: states from the pooled frames of
//!    the segments aligned to them, shrunk towards the prior widening (`prior`, sigma_l^2 per
//!    dimension) with the weight of `shrink` frames; then every chain re-aligned left to right
//!    (each segment stays in the state of the previous one or moves to the next; a chain may
//!    end anywhere, as a short push ends early), until no alignment changes; then neighbouring
//!    states the frames cannot tell apart (a rest the covering cut into pieces, a stationary
//!    stretch of signal) become one and training goes on.
//!
//! Everything works on segment statistics (frames, mean, scatter), never on frames, so a
//! profile can be rebuilt exactly from stored statistics. Cost per iteration O(K L d^2) for K
//! segments of the type and a profile of L states; the reference costs O(s^2 k^2 d) for s
//! sampled chains of k segments.

use crate::error::{PrimError, Result};
use crate::gaussian::Gaussian;
use nalgebra::DMatrix;

/// Frame statistics of one segment (or of a pool of segments): frame count, mean, and the
/// scatter matrix sum (x - mean)(x - mean)' (row-major d x d). Centred sums keep precision at
/// large offsets.
#[derive(Debug, Clone, PartialEq)]
pub struct SegStats {
    pub n: f64,
    pub mean: Vec<f64>,
    pub scatter: Vec<f64>,
}

impl SegStats {
    /// Statistics of `rows` (row-major, `d` columns, at least one row).
    pub fn from_rows(rows: &[f64], d: usize) -> Self {
        let n = rows.len() / d;
        let mut mean = vec![0.0; d];
        for r in rows.chunks_exact(d) {
            for (m, v) in mean.iter_mut().zip(r) {
                *m += v;
            }
        }
        for m in &mut mean {
            *m /= n.max(1) as f64;
        }
        let mut scatter = vec![0.0; d * d];
        for r in rows.chunks_exact(d) {
            for i in 0..d {
                let a = r[i] - mean[i];
                for j in 0..d {
                    scatter[i * d + j] += a * (r[j] - mean[j]);
                }
            }
        }
        Self {
            n: n as f64,
            mean,
            scatter,
        }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The pooled statistics of several (Chan's parallel formula). `None` for an empty pool.
    pub fn pool<'a>(parts: impl IntoIterator<Item = &'a SegStats>) -> Option<SegStats> {
        let mut acc: Option<SegStats> = None;
        for p in parts {
            match &mut acc {
                None => acc = Some(p.clone()),
                Some(a) => a.absorb(p),
            }
        }
        acc
    }

    /// Adds `o` to `self`.
    pub fn absorb(&mut self, o: &SegStats) {
        let d = self.dim();
        let n = self.n + o.n;
        if o.n <= 0.0 {
            return;
        }
        let delta: Vec<f64> = (0..d).map(|i| o.mean[i] - self.mean[i]).collect();
        let f = self.n * o.n / n;
        for i in 0..d {
            for j in 0..d {
                self.scatter[i * d + j] += o.scatter[i * d + j] + f * delta[i] * delta[j];
            }
        }
        for (m, dl) in self.mean.iter_mut().zip(&delta) {
            *m += dl * o.n / n;
        }
        self.n = n;
    }

    /// `self` without `o` (which must be part of it); `None` when nothing is left.
    pub fn remove(&self, o: &SegStats) -> Option<SegStats> {
        let d = self.dim();
        let n = self.n - o.n;
        if n <= 0.5 {
            return None;
        }
        let mean: Vec<f64> = (0..d)
            .map(|i| (self.n * self.mean[i] - o.n * o.mean[i]) / n)
            .collect();
        let delta: Vec<f64> = (0..d).map(|i| o.mean[i] - mean[i]).collect();
        let f = n * o.n / self.n;
        let mut scatter = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                scatter[i * d + j] =
                    self.scatter[i * d + j] - o.scatter[i * d + j] - f * delta[i] * delta[j];
            }
        }
        // symmetric and positive semi-definite up to rounding: the diagonal cannot go below 0
        for i in 0..d {
            scatter[i * d + i] = scatter[i * d + i].max(0.0);
        }
        Some(SegStats { n, mean, scatter })
    }

    /// sum over the segment's frames of ln N(x; g): exact from the statistics. O(d^2).
    pub fn log_lik(&self, g: &Gaussian) -> f64 {
        let d = self.dim();
        let p = g.precision();
        let mu = g.mean();
        let mut tr = 0.0;
        for i in 0..d {
            for j in 0..d {
                tr += p[(i, j)] * self.scatter[j * d + i];
            }
        }
        debug_assert_eq!(mu.len(), d);
        let maha = g.mahalanobis_sq(&self.mean);
        self.n * g.log_norm() - 0.5 * (tr + self.n * maha)
    }
}

/// Viterbi-training rounds of a profile (it stops earlier once no alignment changes).
pub const ITERS: usize = 10;

/// Chains sampled for the reference of a profile.
pub const SAMPLE: usize = 40;

/// Parameters of [`build_profile`].
#[derive(Debug, Clone)]
pub struct ProfileConfig {
    /// Prior widening sigma_l^2 per dimension (the thesis's noise variance).
    pub prior: Vec<f64>,
    /// Weight of the prior in frames (shrinkage of the state covariances).
    pub shrink: f64,
    /// Floor added to every covariance diagonal.
    pub min_covar: f64,
    /// Largest number of Viterbi-training iterations.
    pub iters: usize,
    /// Largest number of chains sampled for the reference.
    pub sample: usize,
    /// Per-dimension scale of the DTW distance between segment means (data units).
    pub scale: Vec<f64>,
}

impl ProfileConfig {
    /// The configuration with the default iterations ([`ITERS`]) and sample ([`SAMPLE`]).
    pub fn new(prior: Vec<f64>, shrink: f64, min_covar: f64, scale: Vec<f64>) -> Self {
        Self {
            prior,
            shrink,
            min_covar,
            iters: ITERS,
            sample: SAMPLE,
            scale,
        }
    }

    /// Checks every value for data of dimension `d`.
    pub fn validate(&self, d: usize) -> Result<()> {
        if self.prior.len() != d || self.prior.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(PrimError::param(
                "noise",
                format!(
                    "needs {d} finite non-negative prior variances, got {:?}",
                    self.prior
                ),
            ));
        }
        if self.scale.len() != d || self.scale.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(PrimError::InvalidInput(format!(
                "the distance scale needs {d} finite positive values, got {:?}",
                self.scale
            )));
        }
        if !(self.shrink.is_finite() && self.shrink >= 0.0) {
            return Err(PrimError::param(
                "segment_frames",
                "the shrink weight must be finite and >= 0",
            ));
        }
        if !(self.min_covar.is_finite() && self.min_covar >= 0.0) {
            return Err(PrimError::param("min_covar", "must be finite and >= 0"));
        }
        if self.iters == 0 || self.sample == 0 {
            return Err(PrimError::InvalidInput(
                "profile iterations and sample must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// A trained profile.
#[derive(Debug, Clone)]
pub struct Profile {
    /// The states, left to right.
    pub states: Vec<Gaussian>,
    /// The pooled statistics of each state.
    pub stats: Vec<SegStats>,
    /// For every member chain (in the order given), the state of each of its segments
    /// (non-decreasing, steps of 0 or 1, starting at 0).
    pub assign: Vec<Vec<usize>>,
    /// Index (into the members) of the reference chain.
    pub reference: usize,
    /// Number of member chains with a segment in each state.
    pub members: Vec<usize>,
}

/// Open-end DTW of all of `a` against a prefix of `r`: (cost per aligned step, the first
/// reference index matched by each segment of `a`). O(|a| |r| d).
pub fn open_dtw(a: &[SegStats], r: &[SegStats], scale: &[f64]) -> (f64, Vec<usize>) {
    open_dtw_by_dim(a, &MeansByDim::new(r), scale)
}

/// The segment means of a chain laid out by dimension (all first coordinates, then all
/// second ones, ...): the reference side of [`open_dtw_by_dim`], so that a row of segment
/// distances is computed for several reference segments at once (in vector lanes), and so
/// that a chain compared with many is laid out once.
#[derive(Debug, Clone)]
pub struct MeansByDim {
    len: usize,
    v: Vec<f64>,
}

impl MeansByDim {
    /// The layout of `chain` (every segment of the first one's dimension).
    pub fn new(chain: &[SegStats]) -> Self {
        let len = chain.len();
        let d = chain.first().map_or(0, |s| s.dim());
        let mut v = vec![0.0; d * len];
        for (j, s) in chain.iter().enumerate() {
            for (k, &x) in s.mean.iter().enumerate() {
                v[k * len + j] = x;
            }
        }
        Self { len, v }
    }
}

/// [`open_dtw`] with the reference laid out by dimension. The distance of two segments is
/// sqrt(sum_k ((a_k - r_k) / s_k)^2) of their means, the terms added in dimension order
/// (each row of the table at once); on x86-64 CPUs with AVX2 the rows run in AVX2 lanes
/// (exact IEEE division and square root, no fused multiply-add: the same bits on every CPU).
pub fn open_dtw_by_dim(a: &[SegStats], r: &MeansByDim, scale: &[f64]) -> (f64, Vec<usize>) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the running CPU supports AVX2 (checked just above).
            return unsafe { open_dtw_avx2(a, r, scale) };
        }
    }
    open_dtw_impl(a, r, scale)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn open_dtw_avx2(a: &[SegStats], r: &MeansByDim, scale: &[f64]) -> (f64, Vec<usize>) {
    open_dtw_impl(a, r, scale)
}

#[inline(always)]
fn open_dtw_impl(a: &[SegStats], r: &MeansByDim, scale: &[f64]) -> (f64, Vec<usize>) {
    let (n, m) = (a.len(), r.len);
    if n == 0 || m == 0 {
        return (f64::INFINITY, vec![0; n]);
    }
    open_end_path(&dtw_table(a, r, scale), n, m)
}

/// The DTW table of `a` against `r`: (n + 1) x (m + 1), row-major, cell (i, j) the least
/// summed distance of a path from (0, 0) to (i, j).
#[inline(always)]
fn dtw_table(a: &[SegStats], r: &MeansByDim, scale: &[f64]) -> Vec<f64> {
    let (n, m) = (a.len(), r.len);
    let cols = m + 1;
    let mut dp = vec![f64::INFINITY; (n + 1) * cols];
    dp[0] = 0.0;
    let mut cost = vec![0.0f64; m];
    for i in 1..=n {
        // the distances of segment i - 1 to every reference segment, dimension by dimension
        // (the sum in dimension order: its first term, then each next one added)
        for (k, (&x, &s)) in a[i - 1].mean.iter().zip(scale).enumerate() {
            let rk = &r.v[k * m..(k + 1) * m];
            if k == 0 {
                for (c, &y) in cost.iter_mut().zip(rk) {
                    let t = (x - y) / s;
                    *c = t * t;
                }
            } else {
                for (c, &y) in cost.iter_mut().zip(rk) {
                    let t = (x - y) / s;
                    *c += t * t;
                }
            }
        }
        for c in cost.iter_mut() {
            *c = c.sqrt();
        }
        let (prev, row) = dp[(i - 1) * cols..(i + 1) * cols].split_at_mut(cols);
        let mut left = row[0];
        for j in 1..=m {
            let best = prev[j - 1].min(prev[j]).min(left);
            left = cost[j - 1] + best;
            row[j] = left;
        }
    }
    dp
}

/// The open end of a DTW table (`n`, `m` >= 1) and its path: (cost per aligned step, the
/// first reference index matched by each segment of `a`).
fn open_end_path(dp: &[f64], n: usize, m: usize) -> (f64, Vec<usize>) {
    let cols = m + 1;
    // the end on the reference side is free: cost per step of the path, ~ (n + j)
    let (mut end, mut best) = (1, f64::INFINITY);
    for j in 1..=m {
        let v = dp[n * cols + j] / (n + j) as f64;
        if v < best {
            best = v;
            end = j;
        }
    }
    let mut first = vec![usize::MAX; n];
    let (mut i, mut j) = (n, end);
    while i > 0 && j > 0 {
        first[i - 1] = first[i - 1].min(j - 1);
        let diag = dp[(i - 1) * cols + j - 1];
        let up = dp[(i - 1) * cols + j];
        let left = dp[i * cols + j - 1];
        if diag <= up && diag <= left {
            i -= 1;
            j -= 1;
        } else if up <= left {
            i -= 1;
        } else {
            j -= 1;
        }
    }
    // a path that reached j = 0 early leaves the first segments unassigned: they belong to 0
    for f in &mut first {
        if *f == usize::MAX {
            *f = 0;
        }
    }
    (best, first)
}

/// Left-right Viterbi alignment of segments to states (see the module doc): maximises the
/// summed segment log-likelihoods; ties keep the state. O(K L d^2).
///
/// `table`, when given, receives the log-likelihoods the alignment used (row t, column j:
/// segment t under state j; NaN elsewhere). With `before`, the values of the states
/// unchanged since the previous round are taken from that round's table instead of being
/// computed again: the same Gaussian gives the same bits.
fn align(
    segs: &[SegStats],
    states: &[Gaussian],
    before: Option<Before<'_>>,
    mut table: Option<&mut Vec<f64>>,
) -> Vec<usize> {
    let (k, l) = (segs.len(), states.len());
    if let Some(tab) = table.as_deref_mut() {
        tab.clear();
        tab.resize(k * l, f64::NAN);
    }
    let mut lik = |t: usize, j: usize| -> f64 {
        let kept = before.and_then(|b| b.same[j].map(|jo| b.table[t * b.l + jo]));
        let v = match kept {
            Some(v) if !v.is_nan() => v,
            _ => segs[t].log_lik(&states[j]),
        };
        if let Some(tab) = table.as_deref_mut() {
            tab[t * l + j] = v;
        }
        v
    };
    let mut score = vec![f64::NEG_INFINITY; l];
    let mut next = vec![f64::NEG_INFINITY; l];
    let mut back = vec![0u8; k * l]; // 1: came from the previous state
    score[0] = lik(0, 0);
    for t in 1..k {
        next.fill(f64::NEG_INFINITY);
        for j in 0..l.min(t + 1) {
            let stay = score[j];
            let mv = if j > 0 {
                score[j - 1]
            } else {
                f64::NEG_INFINITY
            };
            let (best, from) = if stay >= mv { (stay, 0) } else { (mv, 1) };
            if best > f64::NEG_INFINITY {
                next[j] = best + lik(t, j);
                back[t * l + j] = from;
            }
        }
        std::mem::swap(&mut score, &mut next);
    }
    let mut j = (0..l)
        .max_by(|&a, &b| score[a].total_cmp(&score[b]).then(b.cmp(&a)))
        .unwrap_or(0);
    let mut out = vec![0; k];
    for t in (0..k).rev() {
        out[t] = j;
        if t > 0 && back[t * l + j] == 1 {
            j -= 1;
        }
    }
    out
}

/// Largest size (bytes) of one training round's log-likelihood tables (all chains of a
/// type) that is kept for the next round; larger types compute every value in every round
/// (the same result, without the memory: two rounds are alive at a time, per thread).
const REUSE_BUDGET: usize = 32 << 20;

/// A chain's log-likelihoods of the previous training round, for [`align`].
#[derive(Debug, Clone, Copy)]
struct Before<'a> {
    /// The chain's table of that round (row t, column j: segment t under state j of `l`).
    table: &'a [f64],
    l: usize,
    /// For every state now, the state of that round with the same pooled statistics (see
    /// [`same_states`]).
    same: &'a [Option<usize>],
}

/// For each state of `stats`, a state of `before` whose pooled statistics are the same bit
/// for bit (so are its Gaussian and its segment log-likelihoods), if any: a training round
/// moves few segments, so most states are those of the round before.
fn same_states(before: &[SegStats], stats: &[SegStats]) -> Vec<Option<usize>> {
    let key = |s: &SegStats| -> Vec<u64> {
        std::iter::once(s.n)
            .chain(s.mean.iter().copied())
            .chain(s.scatter.iter().copied())
            .map(f64::to_bits)
            .collect()
    };
    let old: std::collections::HashMap<Vec<u64>, usize> = before
        .iter()
        .enumerate()
        .map(|(j, s)| (key(s), j))
        .collect();
    stats.iter().map(|s| old.get(&key(s)).copied()).collect()
}

/// The state of pooled statistics: mean, covariance shrunk towards the prior.
pub fn state_gaussian(stats: &SegStats, cfg: &ProfileConfig) -> Result<Gaussian> {
    let d = stats.dim();
    let w = stats.n + cfg.shrink;
    let mut cov = DMatrix::<f64>::zeros(d, d);
    for i in 0..d {
        for j in 0..d {
            cov[(i, j)] = stats.scatter[i * d + j] / w;
        }
        cov[(i, i)] += cfg.shrink * cfg.prior[i] / w;
    }
    // symmetrise against rounding
    let cov = (&cov + cov.transpose()) * 0.5;
    Gaussian::new(stats.mean.clone(), cov, cfg.min_covar)
}

/// Canonical order of chains: by length, then the bits of their statistics (a function of
/// the data, so sampling and ties do not depend on the input order).
pub fn canonical_chain_order(chains: &[&[SegStats]]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..chains.len()).collect();
    let key = |i: usize| {
        let mut bits: Vec<u64> = Vec::new();
        for s in chains[i] {
            bits.push(s.n.to_bits());
            bits.extend(s.mean.iter().map(|v| v.to_bits()));
            bits.extend(s.scatter.iter().map(|v| v.to_bits()));
        }
        (chains[i].len(), bits)
    };
    order.sort_by_cached_key(|&i| key(i));
    order
}

/// The reference chain (see the module doc).
fn reference(chains: &[&[SegStats]], cfg: &ProfileConfig) -> usize {
    let order = canonical_chain_order(chains);
    let step = order.len().div_ceil(cfg.sample.max(1)).max(1);
    let sample: Vec<usize> = order.iter().copied().step_by(step).collect();
    if sample.len() <= 2 {
        return *sample
            .iter()
            .max_by_key(|&&i| (chains[i].len(), std::cmp::Reverse(i)))
            .unwrap_or(&0);
    }
    let s = sample.len();
    let by_dim: Vec<MeansByDim> = sample.iter().map(|&i| MeansByDim::new(chains[i])).collect();
    let mut dist = vec![0.0; s * s];
    for a in 0..s {
        for b in a + 1..s {
            let (x, y) = (chains[sample[a]], chains[sample[b]]);
            let v = if x.len() <= y.len() {
                open_dtw_by_dim(x, &by_dim[b], &cfg.scale).0
            } else {
                open_dtw_by_dim(y, &by_dim[a], &cfg.scale).0
            };
            dist[a * s + b] = v;
            dist[b * s + a] = v;
        }
    }
    let total = |a: usize| -> f64 {
        let mut v: Vec<f64> = dist[a * s..(a + 1) * s].to_vec();
        v.sort_by(f64::total_cmp);
        v.iter().sum()
    };
    let med = (0..s)
        .min_by(|&a, &b| total(a).total_cmp(&total(b)).then(a.cmp(&b)))
        .unwrap_or(0);
    let mut near: Vec<usize> = (0..s).collect();
    near.sort_by(|&a, &b| {
        dist[med * s + a]
            .total_cmp(&dist[med * s + b])
            .then(a.cmp(&b))
    });
    near.truncate(((0.75 * s as f64).ceil() as usize).max(1));
    let best = near
        .into_iter()
        .max_by(|&a, &b| {
            chains[sample[a]]
                .len()
                .cmp(&chains[sample[b]].len())
                .then(b.cmp(&a))
        })
        .unwrap_or(med);
    sample[best]
}

fn estimate(
    chains: &[&[SegStats]],
    assign: &[Vec<usize>],
    l: usize,
    cfg: &ProfileConfig,
) -> Result<(Vec<Gaussian>, Vec<SegStats>)> {
    let mut pools: Vec<Option<SegStats>> = vec![None; l];
    for (c, a) in chains.iter().zip(assign) {
        for (s, &j) in c.iter().zip(a) {
            match &mut pools[j] {
                None => pools[j] = Some(s.clone()),
                Some(p) => p.absorb(s),
            }
        }
    }
    let stats: Vec<SegStats> = pools.into_iter().flatten().collect();
    if stats.len() != l {
        return Err(PrimError::Internal("a profile state has no segment".into()));
    }
    let states = stats
        .iter()
        .map(|s| state_gaussian(s, cfg))
        .collect::<Result<Vec<_>>>()?;
    Ok((states, stats))
}

/// Keeps the states some segment is aligned to, renumbering the alignments.
fn compact(assign: &mut [Vec<usize>], l: usize) -> usize {
    let mut used = vec![false; l];
    for a in assign.iter() {
        for &j in a {
            used[j] = true;
        }
    }
    let mut new_of = vec![0; l];
    let mut k = 0;
    for j in 0..l {
        new_of[j] = k;
        if used[j] {
            k += 1;
        }
    }
    for a in assign.iter_mut() {
        for j in a.iter_mut() {
            *j = new_of[*j];
        }
    }
    k
}

/// The `q` quantile of the chi-square distribution with `k` degrees of freedom (Wilson and
/// Hilferty's cube-root approximation, within a percent for k >= 2 in the upper tail), for
/// the standard normal quantile `z` of the level.
pub fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    (k * (1.0 - a + z * a.sqrt()).powi(3)).max(0.0)
}

/// Standard normal quantile of the one-sided 99 % level of the tests between states.
pub const Z99: f64 = 2.326_347_874_040_841;

/// Whether two states are one as far as `n_a` and `n_b` samples can tell: their symmetric KL
/// is within what two estimates of one Gaussian differ by, 2 KL ~ (1/n_a + 1/n_b) chi2_k for
/// the k = d + d(d+1)/2 parameters, at the 99 % level.
pub fn indistinguishable(a: &Gaussian, b: &Gaussian, n_a: f64, n_b: f64) -> bool {
    let d = a.dim();
    let k = (d + d * (d + 1) / 2) as f64;
    let limit = 0.5 * chi2_quantile(k, Z99) * (1.0 / n_a.max(1.0) + 1.0 / n_b.max(1.0));
    crate::kl::sym_kl(a, b) < limit
}

/// Neighbouring states that their frames cannot tell apart ([`indistinguishable`] with the
/// frame counts as sample sizes, a strict test: frames are correlated) are one state, the
/// stretch they cover a longer stay: a rest split into pieces of at most `max_frames` frames
/// by the covering, or a stationary stretch of signal. A rest and a moving state stay apart
/// (`still`, see [`still_states`]): the stop at the end of a motion is not its last stretch
/// of movement. Returns the new index of every state.
fn collapse(stats: &[SegStats], states: &[Gaussian], still: &[bool]) -> Vec<usize> {
    let mut out = Vec::with_capacity(states.len());
    let mut k = 0usize;
    for j in 0..states.len() {
        if j > 0
            && still[j - 1] == still[j]
            && indistinguishable(&states[j - 1], &states[j], stats[j - 1].n, stats[j].n)
        {
            out.push(k);
        } else {
            if j > 0 {
                k += 1;
            }
            out.push(k);
        }
    }
    out
}

/// Fraction of the typical speed below which a state is a rest.
pub const STILL_FRACTION: f64 = 0.05;

/// The median speed (arc length per frame) of the moving segments (those with arc length).
pub fn typical_speed<'a>(segs: impl IntoIterator<Item = (&'a SegStats, f64)>) -> f64 {
    let mut v: Vec<f64> = segs
        .into_iter()
        .map(|(s, a)| a / s.n.max(1.0))
        .filter(|&v| v > 0.0)
        .collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// Whether each state is a rest: its frames move, on average, less than [`STILL_FRACTION`]
/// of the `typical` speed. `assign`/`arcs` per member chain.
fn still_states(
    chains: &[&[SegStats]],
    arcs: &[&[f64]],
    assign: &[Vec<usize>],
    l: usize,
    typical: f64,
) -> Vec<bool> {
    let mut arc = vec![0.0f64; l];
    let mut frames = vec![0.0f64; l];
    for ((c, a), asg) in chains.iter().zip(arcs).zip(assign) {
        for ((s, v), &j) in c.iter().zip(a.iter()).zip(asg) {
            arc[j] += v;
            frames[j] += s.n;
        }
    }
    arc.iter()
        .zip(&frames)
        .map(|(a, n)| typical > 0.0 && a / n.max(1.0) < STILL_FRACTION * typical)
        .collect()
}

/// Builds the profile of one type from its member chains (segment statistics of each
/// demonstration, in order). Every member must have at least one segment.
/// `arcs` are the arc lengths of the segments, `typical` the typical speed of the whole
/// data set (see [`typical_speed`]), so that rests mean the same in every profile.
pub fn build_profile(
    chains: &[&[SegStats]],
    arcs: &[&[f64]],
    typical: f64,
    cfg: &ProfileConfig,
) -> Result<Profile> {
    build_profile_with(chains, arcs, typical, cfg, true)
}

/// [`build_profile`]; `reuse`: the training rounds take the log-likelihoods of unchanged
/// states from the round before (see [`align`]; tests compare with computing them all).
fn build_profile_with(
    chains: &[&[SegStats]],
    arcs: &[&[f64]],
    typical: f64,
    cfg: &ProfileConfig,
    reuse: bool,
) -> Result<Profile> {
    if arcs.len() != chains.len() || arcs.iter().zip(chains).any(|(a, c)| a.len() != c.len()) {
        return Err(PrimError::Internal(
            "arc lengths do not match the segments".into(),
        ));
    }
    if chains.is_empty() || chains.iter().any(|c| c.is_empty()) {
        return Err(PrimError::Internal(
            "a profile needs chains with at least one segment each".into(),
        ));
    }
    let r = reference(chains, cfg);
    let refc = chains[r];
    let ref_by_dim = MeansByDim::new(refc);
    let mut assign: Vec<Vec<usize>> = chains
        .iter()
        .map(|c| {
            // a monotone assignment without skips: DTW may jump ahead, Viterbi training
            // then moves one state at a time
            let (_, first) = open_dtw_by_dim(c, &ref_by_dim, &cfg.scale);
            let mut out = Vec::with_capacity(first.len());
            let mut cur = 0usize;
            for (i, &f) in first.iter().enumerate() {
                if i > 0 && f > cur {
                    cur += 1;
                }
                out.push(cur);
            }
            out
        })
        .collect();
    let mut l = compact(&mut assign, refc.len());
    let (mut states, mut stats) = estimate(chains, &assign, l, cfg)?;
    // Viterbi training; when the alignments stop changing (or after `iters` rounds), merge
    // the neighbours the frames cannot tell apart and train on, at most `iters` collapses
    let mut rounds = 0usize;
    let mut collapses = 0usize;
    // the previous round's states and log-likelihood tables (see `align`), within the budget
    let segments: usize = chains.iter().map(|c| c.len()).sum();
    let reuse = reuse && segments.saturating_mul(refc.len()).saturating_mul(8) <= REUSE_BUDGET;
    let mut liks: Option<(Vec<SegStats>, Vec<Vec<f64>>)> = None;
    loop {
        let same = liks.as_ref().map(|(before, _)| same_states(before, &stats));
        let mut tables = Vec::with_capacity(chains.len());
        let mut next: Vec<Vec<usize>> = Vec::with_capacity(chains.len());
        for (i, c) in chains.iter().enumerate() {
            let before = match (&liks, &same) {
                (Some((st, tabs)), Some(same)) if reuse => Some(Before {
                    table: &tabs[i],
                    l: st.len(),
                    same,
                }),
                _ => None,
            };
            let mut table = Vec::new();
            next.push(align(c, &states, before, reuse.then_some(&mut table)));
            tables.push(table);
        }
        if reuse {
            liks = Some((stats.clone(), tables));
        }
        let mut l2 = compact(&mut next, l);
        rounds += 1;
        let settled = next == assign && l2 == l;
        if settled || rounds >= cfg.iters {
            let still = still_states(chains, arcs, &next, l2, typical);
            let (s2, p2) = if settled {
                (states.clone(), stats.clone())
            } else {
                estimate(chains, &next, l2, cfg)?
            };
            let merged = collapse(&p2, &s2, &still);
            if merged.iter().enumerate().all(|(j, &m)| m == j) || collapses >= cfg.iters {
                assign = next;
                l = l2;
                states = s2;
                stats = p2;
                break;
            }
            collapses += 1;
            rounds = 0;
            for a in &mut next {
                for j in a.iter_mut() {
                    *j = merged[*j];
                }
            }
            l2 = compact(&mut next, l2);
        }
        assign = next;
        l = l2;
        let (s, p) = estimate(chains, &assign, l, cfg)?;
        states = s;
        stats = p;
    }
    let mut members = vec![0usize; l];
    for a in &assign {
        let mut seen = vec![false; l];
        for &j in a {
            if !seen[j] {
                seen[j] = true;
                members[j] += 1;
            }
        }
    }
    Ok(Profile {
        states,
        stats,
        assign,
        reference: r,
        members,
    })
}

/// Leave-one-out scores of the members: for each member, the mean per-frame log-likelihood
/// of its segments under the states re-estimated without it (alignment kept). Segments in a
/// state that only this member visits have no held-out evidence and are left out; a member
/// with none left scores NaN.
pub fn loo_scores(chains: &[&[SegStats]], profile: &Profile, cfg: &ProfileConfig) -> Vec<f64> {
    chains
        .iter()
        .zip(&profile.assign)
        .map(|(c, a)| {
            let mut own: Vec<Option<SegStats>> = vec![None; profile.states.len()];
            for (s, &j) in c.iter().zip(a) {
                match &mut own[j] {
                    None => own[j] = Some(s.clone()),
                    Some(p) => p.absorb(s),
                }
            }
            let mut total = 0.0;
            let mut frames = 0.0;
            for (j, o) in own.iter().enumerate() {
                let Some(o) = o else { continue };
                let Some(rest) = profile.stats[j].remove(o) else {
                    continue;
                };
                let Ok(g) = state_gaussian(&rest, cfg) else {
                    continue;
                };
                for (s, &jj) in c.iter().zip(a) {
                    if jj == j {
                        total += s.log_lik(&g);
                        frames += s.n;
                    }
                }
            }
            if frames > 0.0 {
                total / frames
            } else {
                f64::NAN
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn stats_of(points: &[[f64; 2]]) -> SegStats {
        let rows: Vec<f64> = points.iter().flatten().copied().collect();
        SegStats::from_rows(&rows, 2)
    }

    #[test]
    fn pooled_statistics_equal_those_of_all_rows() {
        let mut rng = SplitMix64::new(3);
        let rows: Vec<f64> = (0..40).map(|_| 100.0 + rng.normal()).collect();
        let all = SegStats::from_rows(&rows, 2);
        let a = SegStats::from_rows(&rows[..14], 2);
        let b = SegStats::from_rows(&rows[14..], 2);
        let p = SegStats::pool([&a, &b]).unwrap();
        assert!((p.n - all.n).abs() < 1e-12);
        for (x, y) in p.mean.iter().zip(&all.mean) {
            assert!((x - y).abs() < 1e-12);
        }
        for (x, y) in p.scatter.iter().zip(&all.scatter) {
            assert!((x - y).abs() < 1e-9);
        }
        let back = p.remove(&b).unwrap();
        for (x, y) in back.scatter.iter().zip(&a.scatter) {
            assert!((x - y).abs() < 1e-9);
        }
        assert!(a.remove(&a).is_none());
    }

    #[test]
    fn segment_log_likelihood_equals_the_sum_over_frames() {
        let pts = [[0.5, 1.0], [1.5, -0.2], [0.1, 0.3], [2.0, 2.0]];
        let s = stats_of(&pts);
        let g = Gaussian::new(
            vec![1.0, 0.5],
            DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 1.0]),
            0.0,
        )
        .unwrap();
        let direct: f64 = pts.iter().map(|p| g.log_pdf(p)).sum();
        assert!((s.log_lik(&g) - direct).abs() < 1e-10);
    }

    #[test]
    fn open_dtw_matches_a_prefix() {
        let line =
            |k: usize| -> Vec<SegStats> { (0..k).map(|i| stats_of(&[[i as f64, 0.0]])).collect() };
        let (short, long) = (line(3), line(8));
        let (cost, first) = open_dtw(&short, &long, &[1.0, 1.0]);
        assert!(cost < 1e-12, "a prefix aligns at no cost");
        assert_eq!(first, vec![0, 1, 2]);
    }

    /// The distance of two segment means as open-end DTW defined it first, one cell at a
    /// time: the oracle of the row-at-a-time form.
    fn seg_dist(a: &SegStats, b: &SegStats, scale: &[f64]) -> f64 {
        a.mean
            .iter()
            .zip(&b.mean)
            .zip(scale)
            .map(|((x, y), s)| ((x - y) / s).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// The DTW table as open-end DTW first computed it, one cell at a time (the oracle).
    fn dtw_table_oracle(a: &[SegStats], r: &[SegStats], scale: &[f64]) -> Vec<f64> {
        let (n, m) = (a.len(), r.len());
        let cols = m + 1;
        let mut dp = vec![f64::INFINITY; (n + 1) * cols];
        dp[0] = 0.0;
        for i in 1..=n {
            for j in 1..=m {
                let c = seg_dist(&a[i - 1], &r[j - 1], scale);
                let best = dp[(i - 1) * cols + j - 1]
                    .min(dp[(i - 1) * cols + j])
                    .min(dp[i * cols + j - 1]);
                dp[i * cols + j] = c + best;
            }
        }
        dp
    }

    fn random_chain(rng: &mut SplitMix64, k: usize, d: usize) -> Vec<SegStats> {
        (0..k)
            .map(|_| {
                let rows: Vec<f64> = (0..3 * d).map(|_| 1e3 * rng.normal()).collect();
                SegStats::from_rows(&rows, d)
            })
            .collect()
    }

    proptest::proptest! {
        /// Open-end DTW computed a row of distances at a time (in AVX2 lanes where this
        /// CPU has them, and in the portable loop CPUs without AVX2 run) gives the bits of
        /// the cell-at-a-time recursion: the same table, so the same cost and alignment.
        #[test]
        fn open_dtw_rows_equal_the_cell_recursion(
            seed in 0u64..u64::MAX, n in 1usize..14, m in 1usize..14, d in 1usize..8,
        ) {
            let mut rng = SplitMix64::new(seed);
            let (a, r) = (random_chain(&mut rng, n, d), random_chain(&mut rng, m, d));
            let scale: Vec<f64> = (0..d).map(|_| 0.1 + rng.uniform() * 100.0).collect();
            let bits = |v: &[f64]| -> Vec<u64> { v.iter().map(|x| x.to_bits()).collect() };
            let want = dtw_table_oracle(&a, &r, &scale);
            let by_dim = MeansByDim::new(&r);
            // the portable loop (this function is not compiled for AVX2)
            proptest::prop_assert_eq!(bits(&dtw_table(&a, &by_dim, &scale)), bits(&want));
            let (cost, first) = open_end_path(&want, n, m);
            for got in [open_dtw(&a, &r, &scale), open_dtw_impl(&a, &by_dim, &scale)] {
                proptest::prop_assert_eq!(got.0.to_bits(), cost.to_bits());
                proptest::prop_assert_eq!(&got.1, &first);
            }
        }
    }

    fn profile_cfg() -> ProfileConfig {
        ProfileConfig {
            prior: vec![0.01, 0.01],
            shrink: 1.0,
            min_covar: 1e-9,
            iters: 10,
            sample: 40,
            scale: vec![1.0, 1.0],
        }
    }

    /// Segments of a noisy line from the origin along `dir`, `k` segments of 10 frames.
    fn demo(dir: (f64, f64), k: usize, lateral: f64, rng: &mut SplitMix64) -> Vec<SegStats> {
        (0..k)
            .map(|i| {
                let rows: Vec<f64> = (0..10)
                    .flat_map(|f| {
                        let s = i as f64 + f as f64 / 10.0;
                        [
                            s * dir.0 - lateral * dir.1 + 0.05 * rng.normal(),
                            s * dir.1 + lateral * dir.0 + 0.05 * rng.normal(),
                        ]
                    })
                    .collect();
                SegStats::from_rows(&rows, 2)
            })
            .collect()
    }

    #[test]
    fn demonstrations_of_one_motion_pool_into_one_chain_with_their_spread() {
        let mut rng = SplitMix64::new(9);
        // twenty pushes along x of 4..8 segments, laterally spread by +-0.5
        let demos: Vec<Vec<SegStats>> = (0..20)
            .map(|i| demo((1.0, 0.0), 4 + i % 5, -0.5 + i as f64 / 19.0, &mut rng))
            .collect();
        let refs: Vec<&[SegStats]> = demos.iter().map(|d| d.as_slice()).collect();
        let arcs: Vec<Vec<f64>> = demos.iter().map(|d| vec![1.0; d.len()]).collect();
        let arcs: Vec<&[f64]> = arcs.iter().map(|a| a.as_slice()).collect();
        let p = build_profile(&refs, &arcs, 0.1, &profile_cfg()).unwrap();
        assert_eq!(
            p.states.len(),
            8,
            "as long as the longest typical demonstration"
        );
        for (a, d) in p.assign.iter().zip(&demos) {
            assert_eq!(a[0], 0);
            assert!(a.windows(2).all(|w| w[1] == w[0] || w[1] == w[0] + 1));
            assert_eq!(a.len(), d.len());
            // every segment sits in the state of its own arc position
            assert_eq!(a, &(0..d.len()).collect::<Vec<_>>());
        }
        // the lateral spread of the demonstrations is in every state (uniform on +-0.5: 1/12)
        for g in &p.states {
            let var_y = g.cov()[(1, 1)];
            assert!((0.06..0.12).contains(&var_y), "lateral variance {var_y}");
        }
        let loo = loo_scores(&refs, &p, &profile_cfg());
        assert!(loo.iter().all(|v| v.is_finite()));
    }

    /// Taking the log-likelihoods of unchanged states from the round before changes no bit
    /// of the profile: demonstrations of spread directions and lengths, with rests the
    /// covering cut in pieces, so that training takes several rounds and collapses.
    #[test]
    fn reused_log_likelihoods_give_the_profile_computed_afresh() {
        for seed in 0..8 {
            let mut rng = SplitMix64::new(seed);
            let demos: Vec<Vec<SegStats>> = (0..30)
                .map(|_| {
                    let angle = 0.6 * rng.uniform();
                    let k = 3 + (rng.uniform() * 6.0) as usize;
                    let mut d = demo((angle.cos(), angle.sin()), k, rng.normal() * 0.3, &mut rng);
                    // a rest at the end, in 1-3 pieces
                    let end = d.last().map(|s| s.mean.clone()).unwrap_or(vec![0.0, 0.0]);
                    for _ in 0..1 + (rng.uniform() * 3.0) as usize {
                        let rows: Vec<f64> = (0..10)
                            .flat_map(|_| {
                                [end[0] + 0.01 * rng.normal(), end[1] + 0.01 * rng.normal()]
                            })
                            .collect();
                        d.push(SegStats::from_rows(&rows, 2));
                    }
                    d
                })
                .collect();
            let refs: Vec<&[SegStats]> = demos.iter().map(|d| d.as_slice()).collect();
            let arcs: Vec<Vec<f64>> = demos
                .iter()
                .map(|d| {
                    (0..d.len())
                        .map(|i| if i + 3 < d.len() { 1.0 } else { 0.0 })
                        .collect()
                })
                .collect();
            let arcs: Vec<&[f64]> = arcs.iter().map(|a| a.as_slice()).collect();
            let cfg = profile_cfg();
            let kept = build_profile_with(&refs, &arcs, 0.1, &cfg, true).unwrap();
            let fresh = build_profile_with(&refs, &arcs, 0.1, &cfg, false).unwrap();
            assert_eq!(kept.assign, fresh.assign, "seed {seed}");
            assert_eq!(kept.reference, fresh.reference);
            assert_eq!(kept.members, fresh.members);
            assert_eq!(kept.stats, fresh.stats);
            for (a, b) in kept.states.iter().zip(&fresh.states) {
                let bits = |g: &Gaussian| -> Vec<u64> {
                    g.mean()
                        .iter()
                        .chain(g.cov().iter())
                        .map(|v| v.to_bits())
                        .collect()
                };
                assert_eq!(bits(a), bits(b));
            }
        }
    }

    #[test]
    fn a_single_member_profile_is_its_own_chain() {
        let mut rng = SplitMix64::new(1);
        let d = demo((0.0, 1.0), 5, 0.0, &mut rng);
        let a = vec![1.0; d.len()];
        let p = build_profile(&[&d], &[&a], 0.1, &profile_cfg()).unwrap();
        assert_eq!(p.states.len(), 5);
        assert!(loo_scores(&[&d], &p, &profile_cfg())[0].is_nan());
    }
}
