//! Recurring behaviours: the model of long recordings in which behaviours follow and repeat
//! (walking, then standing, then walking again). The thesis's left-right chains stop at the
//! end of each recording, so a behaviour repeated inside one would get a new copy of its
//! states per repetition; here every covering segment of every recording is grouped by what
//! its frames look like, wherever it occurs, and the model's states are the groups, with
//! transitions counted along the recordings: a loop returns to the same states.
//!
//! Grouping: two segments belong to one behaviour when one Gaussian describes their frames
//! about as well as two do: agglomerative clustering by the Bayesian information criterion,
//! merging the pair whose merge costs the least log-likelihood while that loss is below the
//! BIC saving of one Gaussian's parameters ([`cluster`]). With many frames the BIC keeps
//! apart what only one session shows (a posture, a sensor offset); [`group`] therefore
//! merges on, in the BIC's order, down to the number of groups that explains held-out
//! recordings best (two halves of the recordings, each scored under the other's groups).
//!
//! Frames of a recording are not independent samples: each is close to the last. Their
//! information is that of `n * eff` independent frames, with `eff = (1 - rho) / (1 + rho)`
//! from the lag-1 autocorrelation `rho` of the frames about their segment means (the variance
//! inflation of an AR(1) mean; [`lag_one`]). Both the log-likelihood loss and the penalty's
//! sample size use it, so smooth trajectories (rho near 1) need much larger differences to
//! stay apart than noisy sensor signals.
//!
//! Whether a data set is such recordings at all is measured by [`revisit_fractions`] (the
//! share of a recording's frames that return to a group it showed earlier) and
//! [`disorders`] (how far the order of its groups disagrees with that of the recording most
//! like it); docs/design.md, "Behaviours".
//!
//! Cost: clustering O(S^2 d^3) time for S segments (each merge re-scores the new cluster
//! against all others; clusters whose best partner merged are re-scored in full), O(S d^2)
//! memory; the model O(S d^2 + K d^3) for K groups.

use crate::error::{PrimError, Result};
use crate::hmm::{MergeRule, Model, State};
use crate::profile::{canonical_chain_order, state_gaussian, ProfileConfig, SegStats};
use std::collections::BTreeMap;

/// Lag-1 sums of one sequence about its segment means: `(sum_t <x_t - m, x_{t+1} - m>,
/// sum_t |x_t - m|^2)` over consecutive frames within each segment, `m` the segment's mean.
/// `rows` is the sequence (row-major, `d` columns) and `counts` the frame counts of its
/// segments in order (they must add up to the sequence's frames).
pub fn lag_one(rows: &[f64], d: usize, counts: &[usize]) -> Result<(f64, f64)> {
    if d == 0 || !rows.len().is_multiple_of(d) || counts.iter().sum::<usize>() * d != rows.len() {
        return Err(PrimError::InvalidInput(format!(
            "lag_one: segment frame counts add up to {} frames of {d} values, the sequence has {} values",
            counts.iter().sum::<usize>(),
            rows.len()
        )));
    }
    let (mut num, mut den) = (0.0, 0.0);
    let mut a = 0;
    for &c in counts {
        let seg = &rows[a * d..(a + c) * d];
        let s = SegStats::from_rows(seg, d);
        let centred: Vec<f64> = seg
            .chunks_exact(d)
            .flat_map(|r| r.iter().zip(&s.mean).map(|(v, m)| v - m))
            .collect();
        for (t, r) in centred.chunks_exact(d).enumerate() {
            den += r.iter().map(|v| v * v).sum::<f64>();
            if let Some(next) = centred.chunks_exact(d).nth(t + 1) {
                num += r.iter().zip(next).map(|(u, v)| u * v).sum::<f64>();
            }
        }
        a += c;
    }
    Ok((num, den))
}

/// `n ln det(scatter / n + floor I)`: the part of a Gaussian's maximised log-likelihood (times
/// -2) that depends on its frames.
fn spread(s: &SegStats, floor: f64) -> f64 {
    let d = s.dim();
    let mut cov: Vec<f64> = s.scatter.iter().map(|v| v / s.n).collect();
    for i in 0..d {
        cov[i * d + i] += floor;
    }
    s.n * log_det(&mut cov, d)
}

/// [`spread`] of `a` and `b` pooled (the scatter of [`SegStats::absorb`]), without building
/// the pooled statistics: the clustering scores every pair of clusters, and this is its
/// inner loop. `buf` is scratch space of `d * d` values.
fn pooled_spread(a: &SegStats, b: &SegStats, floor: f64, buf: &mut [f64]) -> f64 {
    let d = a.dim();
    let n = a.n + b.n;
    let f = a.n * b.n / n;
    for i in 0..d {
        let di = b.mean[i] - a.mean[i];
        for j in 0..d {
            let dj = b.mean[j] - a.mean[j];
            buf[i * d + j] = (a.scatter[i * d + j] + b.scatter[i * d + j] + f * di * dj) / n;
        }
        buf[i * d + i] += floor;
    }
    n * log_det(buf, d)
}

/// `ln det` of the symmetric `d x d` matrix `m` (row-major, overwritten) by its Cholesky
/// factor; infinite when it is not positive definite.
fn log_det(m: &mut [f64], d: usize) -> f64 {
    let mut sum = 0.0;
    for j in 0..d {
        let mut diag = m[j * d + j];
        for k in 0..j {
            diag -= m[j * d + k] * m[j * d + k];
        }
        // not positive (NaN included): not positive definite
        if diag.is_nan() || diag <= 0.0 {
            return f64::INFINITY;
        }
        let l = diag.sqrt();
        m[j * d + j] = l;
        sum += l.ln();
        for i in j + 1..d {
            let mut v = m[i * d + j];
            for k in 0..j {
                v -= m[i * d + k] * m[j * d + k];
            }
            m[i * d + j] = v / l;
        }
    }
    2.0 * sum
}

/// The cluster of every segment: segments grouped by BIC (module docs), numbered in the
/// order of their lowest mean vector (lexicographic), so that the result depends on the set
/// of segments, not on their order, as long as `segs` comes in a canonical order (the caller
/// sorts). `eff` is the effective fraction of independent frames and `floor` the variance
/// added to every covariance (the model's covariance floor).
pub fn cluster(segs: &[SegStats], eff: f64, floor: f64) -> Result<Vec<usize>> {
    let Some(first) = segs.first() else {
        return Ok(Vec::new());
    };
    let d = first.dim();
    if segs
        .iter()
        .any(|s| s.dim() != d || s.n.is_nan() || s.n <= 0.0)
    {
        return Err(PrimError::InvalidInput(
            "behaviours: segments of different dimensions or without frames".into(),
        ));
    }
    if !(eff > 0.0 && eff <= 1.0) {
        return Err(PrimError::param("eff", format!("{eff}: must be in (0, 1]")));
    }
    if !(floor > 0.0 && floor.is_finite()) {
        return Err(PrimError::param(
            "floor",
            format!("{floor}: must be positive and finite"),
        ));
    }
    let frames: f64 = segs.iter().map(|s| s.n).sum();
    let params = (d + d * (d + 1) / 2) as f64;
    let saving = 0.5 * params * (frames * eff).max(2.0).ln();

    let mut stats: Vec<Option<SegStats>> = segs.iter().cloned().map(Some).collect();
    let mut own: Vec<f64> = segs.iter().map(|s| spread(s, floor)).collect();
    let mut members: Vec<Vec<usize>> = (0..segs.len()).map(|i| vec![i]).collect();
    let loss = |a: &SegStats, b: &SegStats, oa: f64, ob: f64, buf: &mut [f64]| -> f64 {
        0.5 * eff * (pooled_spread(a, b, floor, buf) - oa - ob)
    };
    let mut buf = vec![0.0; d * d];
    // best partner (loss, index) of every live cluster among the live clusters after it
    // or before it; exact greedy order: ties by the lower pair of indices
    let best_of = |i: usize,
                   stats: &[Option<SegStats>],
                   own: &[f64],
                   buf: &mut [f64]|
     -> Option<(f64, usize)> {
        let a = stats[i].as_ref()?;
        let mut best: Option<(f64, usize)> = None;
        for (j, b) in stats.iter().enumerate() {
            if j == i {
                continue;
            }
            if let Some(b) = b {
                let l = loss(a, b, own[i], own[j], buf);
                if best.is_none_or(|(bl, bj)| l < bl || (l == bl && j < bj)) {
                    best = Some((l, j));
                }
            }
        }
        best
    };
    let mut best: Vec<Option<(f64, usize)>> = (0..segs.len())
        .map(|i| best_of(i, &stats, &own, &mut buf))
        .collect();
    loop {
        // the cheapest merge of all: the cluster whose best partner is cheapest
        let mut pick: Option<(f64, usize, usize)> = None;
        for (i, b) in best.iter().enumerate() {
            if let Some((l, j)) = *b {
                let (lo, hi) = (i.min(j), i.max(j));
                if pick.is_none_or(|(pl, pa, pb)| l < pl || (l == pl && (lo, hi) < (pa, pb))) {
                    pick = Some((l, lo, hi));
                }
            }
        }
        let Some((l, a, b)) = pick else { break };
        if l.is_nan() || l >= saving {
            break;
        }
        // both live: `best` only ever names live clusters
        let (Some(sa), Some(sb)) = (stats[a].take(), stats[b].take()) else {
            break;
        };
        let mut m = sa;
        m.absorb(&sb);
        own[a] = spread(&m, floor);
        stats[a] = Some(m.clone());
        let moved = std::mem::take(&mut members[b]);
        members[a].extend(moved);
        best[b] = None;
        // a changed: its own best, and every cluster that had a or b as best or would now
        // rather merge with a
        best[a] = best_of(a, &stats, &own, &mut buf);
        for i in 0..stats.len() {
            if i == a {
                continue;
            }
            match (best[i], &stats[i]) {
                (Some((_, j)), _) if j == a || j == b => {
                    best[i] = best_of(i, &stats, &own, &mut buf)
                }
                (_, Some(si)) => {
                    let li = loss(si, &m, own[i], own[a], &mut buf);
                    if best[i].is_none_or(|(bl, bj)| li < bl || (li == bl && a < bj)) {
                        best[i] = Some((li, a));
                    }
                }
                _ => {}
            }
        }
    }
    // canonical numbering: clusters by their mean vectors
    let mut live: Vec<(Vec<f64>, usize)> = stats
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.as_ref().map(|s| (s.mean.clone(), i)))
        .collect();
    live.sort_by(|x, y| {
        x.0.iter()
            .zip(&y.0)
            .map(|(u, v)| u.total_cmp(v))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(x.1.cmp(&y.1))
    });
    let mut label = vec![0; segs.len()];
    for (k, (_, i)) in live.iter().enumerate() {
        for &s in &members[*i] {
            label[s] = k;
        }
    }
    Ok(label)
}

/// The groups' pooled statistics (`k` groups, every one with a segment).
fn pooled_groups(segs: &[SegStats], labels: &[usize], k: usize) -> Vec<SegStats> {
    let mut pooled: Vec<Option<SegStats>> = vec![None; k];
    for (s, &l) in segs.iter().zip(labels) {
        match &mut pooled[l] {
            Some(p) => p.absorb(s),
            slot => *slot = Some(s.clone()),
        }
    }
    pooled.into_iter().flatten().collect()
}

/// The agglomeration continued past the BIC's stop: from the partition `labels` of `k`
/// groups, the cheapest merge (the BIC loss of [`cluster`]; ties: the lower pair) again and
/// again down to one group. `out[j]` is the partition of `k - j` groups (numbers need not
/// be canonical). O(k^3 d^3).
fn merge_down(segs: &[SegStats], labels: &[usize], k: usize, floor: f64) -> Vec<Vec<usize>> {
    let mut out = vec![labels.to_vec()];
    let mut cur = labels.to_vec();
    let mut groups = pooled_groups(segs, &cur, k);
    let mut buf = vec![0.0; segs.first().map_or(0, |s| s.dim().pow(2))];
    while groups.len() > 1 {
        let own: Vec<f64> = groups.iter().map(|g| spread(g, floor)).collect();
        let mut best: Option<(f64, usize, usize)> = None;
        for a in 0..groups.len() {
            for b in a + 1..groups.len() {
                let l = pooled_spread(&groups[a], &groups[b], floor, &mut buf) - own[a] - own[b];
                if best.is_none_or(|(bl, _, _)| l < bl) {
                    best = Some((l, a, b));
                }
            }
        }
        let Some((_, a, b)) = best else { break };
        let gb = groups.remove(b);
        groups[a].absorb(&gb);
        for l in cur.iter_mut() {
            if *l == b {
                *l = a;
            } else if *l > b {
                *l -= 1;
            }
        }
        out.push(cur.clone());
    }
    out
}

/// The held-out log-likelihood of `test` segments under the groups of `train` segments
/// (each test segment in the group that explains it best), for every partition of
/// [`merge_down`]: `out[j]` for the partition of `k - j` groups.
fn held_out_scores(
    train: &[SegStats],
    partitions: &[Vec<usize>],
    test: &[SegStats],
    floor: f64,
) -> Result<Vec<f64>> {
    let d = train.first().map_or(1, |s| s.dim());
    let cfg = ProfileConfig::new(vec![0.0; d], 0.0, floor, vec![1.0; d]);
    partitions
        .iter()
        .map(|labels| {
            let k = labels.iter().map(|&l| l + 1).max().unwrap_or(0);
            let gaussians = pooled_groups(train, labels, k)
                .iter()
                .map(|p| state_gaussian(p, &cfg))
                .collect::<Result<Vec<_>>>()?;
            Ok(test
                .iter()
                .map(|s| {
                    gaussians
                        .iter()
                        .map(|g| s.log_lik(g))
                        .fold(f64::NEG_INFINITY, f64::max)
                })
                .sum())
        })
        .collect()
}

/// The number of behaviours that generalises across recordings: the recordings (in
/// canonical order) split into two halves, alternately; each half grouped by BIC and merged
/// on down ([`merge_down`]); the number of groups whose groups give the other half's
/// segments the highest log-likelihood, both ways summed (ties: fewer groups). A group
/// that only one session shows (a posture, a sensor offset) fits its own half and explains
/// the other half worse than the behaviour it belongs to. None with fewer than two
/// recordings.
fn held_out_count(recordings: &[&[SegStats]], eff: f64, floor: f64) -> Result<Option<usize>> {
    if recordings.len() < 2 {
        return Ok(None);
    }
    let half = |parity: usize| -> Vec<SegStats> {
        recordings
            .iter()
            .enumerate()
            .filter(|(i, _)| i % 2 == parity)
            .flat_map(|(_, r)| r.iter().cloned())
            .collect()
    };
    let (a, b) = (half(0), half(1));
    let parts = |segs: &[SegStats]| -> Result<Vec<Vec<usize>>> {
        let labels = cluster(segs, eff, floor)?;
        let k = labels.iter().map(|&l| l + 1).max().unwrap_or(0);
        Ok(merge_down(segs, &labels, k, floor))
    };
    let (pa, pb) = (parts(&a)?, parts(&b)?);
    let (sa, sb) = (
        held_out_scores(&a, &pa, &b, floor)?,
        held_out_scores(&b, &pb, &a, floor)?,
    );
    // entry j of a partition list holds len - j groups
    let score = |scores: &[f64], k: usize| scores[scores.len() - k];
    let most = pa.len().min(pb.len());
    let mut best: Option<(f64, usize)> = None;
    for k in 1..=most {
        let v = score(&sa, k) + score(&sb, k);
        if best.is_none_or(|(bv, _)| v > bv) {
            best = Some((v, k));
        }
    }
    Ok(best.map(|(_, k)| k))
}

/// Group numbers in the order of the groups' mean vectors (lexicographic).
fn renumber_by_means(segs: &[SegStats], labels: &[usize], k: usize) -> Vec<usize> {
    let pooled = pooled_groups(segs, labels, k);
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| {
        pooled[a]
            .mean
            .iter()
            .zip(&pooled[b].mean)
            .map(|(u, v)| u.total_cmp(v))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(a.cmp(&b))
    });
    let mut new = vec![0; k];
    for (rank, &g) in order.iter().enumerate() {
        new[g] = rank;
    }
    labels.iter().map(|&l| new[l]).collect()
}

/// The behaviours of a set of covered recordings.
#[derive(Debug, Clone)]
pub struct Behaviours {
    /// The group of every segment, per recording in input order.
    pub labels: Vec<Vec<usize>>,
    /// The recordings whose segments were clustered (the others joined the groups found),
    /// in canonical order.
    pub sampled: Vec<usize>,
    /// The number of groups (the model's states).
    pub k: usize,
}

/// Groups the segments of all recordings (`segs[i]`: recording i's segments in time order)
/// into behaviours: [`cluster`] on the recordings in canonical order, so the groups depend
/// on the set of recordings, not on their order. When there are more than `cap` segments,
/// the clustering runs on recordings evenly spread over the canonical order whose segments
/// fit in `cap` (at least one recording), and every other segment joins the group whose
/// Gaussian gives its frames the highest likelihood (ties: the lower group): the cost stays
/// O(cap^2 d^3 + S K d^2) for S segments and K groups. With `held_out`, the groups are
/// then merged on (`merge_down`) to the number `held_out_count` finds, when that is
/// fewer.
pub fn group(
    segs: &[Vec<SegStats>],
    eff: f64,
    floor: f64,
    cap: usize,
    held_out: bool,
) -> Result<Behaviours> {
    let refs: Vec<&[SegStats]> = segs.iter().map(|s| s.as_slice()).collect();
    let order = canonical_chain_order(&refs);
    let total: usize = segs.iter().map(|s| s.len()).sum();
    let picked: Vec<usize> = if total <= cap.max(1) {
        order.clone()
    } else {
        let mean_len = total as f64 / segs.len().max(1) as f64;
        let k = ((cap as f64 / mean_len.max(1.0)) as usize).clamp(1, order.len());
        let step = order.len() as f64 / k as f64;
        (0..k).map(|j| order[(j as f64 * step) as usize]).collect()
    };
    let flat: Vec<SegStats> = picked
        .iter()
        .flat_map(|&i| segs[i].iter().cloned())
        .collect();
    let mut flat_labels = cluster(&flat, eff, floor)?;
    let mut k = flat_labels.iter().map(|&l| l + 1).max().unwrap_or(0);
    if held_out {
        // no more groups than the recordings bear out, merged in the BIC's order
        let recs: Vec<&[SegStats]> = picked.iter().map(|&i| segs[i].as_slice()).collect();
        if let Some(want) = held_out_count(&recs, eff, floor)? {
            if want < k {
                let down = merge_down(&flat, &flat_labels, k, floor);
                flat_labels = renumber_by_means(&flat, &down[k - want], want);
                k = want;
            }
        }
    }
    let mut labels: Vec<Option<Vec<usize>>> = vec![None; segs.len()];
    let mut at = 0;
    for &i in &picked {
        labels[i] = Some(flat_labels[at..at + segs[i].len()].to_vec());
        at += segs[i].len();
    }
    if labels.iter().any(|l| l.is_none()) {
        // the groups' Gaussians, pooled in canonical order
        let mut pooled: Vec<Option<SegStats>> = vec![None; k];
        for (s, &l) in flat.iter().zip(&flat_labels) {
            match &mut pooled[l] {
                Some(p) => p.absorb(s),
                slot => *slot = Some(s.clone()),
            }
        }
        let d = flat.first().map_or(1, |s| s.dim());
        let cfg = ProfileConfig::new(vec![0.0; d], 0.0, floor, vec![1.0; d]);
        let gaussians = pooled
            .iter()
            .flatten()
            .map(|p| state_gaussian(p, &cfg))
            .collect::<Result<Vec<_>>>()?;
        for (i, slot) in labels.iter_mut().enumerate() {
            if slot.is_none() {
                *slot = Some(
                    segs[i]
                        .iter()
                        .map(|s| {
                            let mut best = (f64::NEG_INFINITY, 0);
                            for (g, gauss) in gaussians.iter().enumerate() {
                                let v = s.log_lik(gauss);
                                if v > best.0 {
                                    best = (v, g);
                                }
                            }
                            best.1
                        })
                        .collect(),
                );
            }
        }
    }
    let labels: Vec<Vec<usize>> = labels.into_iter().map(|l| l.unwrap_or_default()).collect();
    // a group every segment left (its sample members only): numbered away by keeping the
    // groups that remain, in their order
    let mut used = vec![false; k];
    for &l in labels.iter().flatten() {
        used[l] = true;
    }
    let renumber: Vec<usize> = used
        .iter()
        .scan(0, |next, &u| {
            let id = *next;
            if u {
                *next += 1;
            }
            Some(id)
        })
        .collect();
    let k = used.iter().filter(|&&u| u).count();
    let labels = labels
        .into_iter()
        .map(|l| l.into_iter().map(|g| renumber[g]).collect())
        .collect();
    Ok(Behaviours {
        labels,
        sampled: picked,
        k,
    })
}

/// Checks that `labels` gives every segment of `segs` a group below `k`, and every group a
/// segment.
fn check_labels(segs: &[Vec<SegStats>], labels: &[Vec<usize>], k: usize) -> Result<()> {
    if labels.len() != segs.len() || labels.iter().zip(segs).any(|(l, s)| l.len() != s.len()) {
        return Err(PrimError::InvalidInput(
            "behaviours: one group per segment of every recording is needed".into(),
        ));
    }
    let mut used = vec![false; k];
    for &l in labels.iter().flatten() {
        match used.get_mut(l) {
            Some(u) => *u = true,
            None => {
                return Err(PrimError::InvalidInput(format!(
                    "behaviours: group {l} of a segment is not below the {k} groups"
                )))
            }
        }
    }
    if let Some(g) = used.iter().position(|u| !u) {
        return Err(PrimError::InvalidInput(format!(
            "behaviours: group {g} has no segment"
        )));
    }
    Ok(())
}

/// The HMM of grouped recordings: one state per group (the Gaussian of all its segments'
/// frames, widened and floored as a profile state is), start and transition counts along
/// every recording (a segment of n frames stays n times and moves once to the next
/// segment's group, as [`Model`] counts a chain), so a behaviour that repeats returns to
/// its state. Also every recording's emission log-likelihood per frame along its groups.
pub fn model(
    segs: &[Vec<SegStats>],
    labels: &[Vec<usize>],
    k: usize,
    cfg: &ProfileConfig,
) -> Result<(Model, Vec<f64>)> {
    check_labels(segs, labels, k)?;
    let d = segs.iter().flatten().next().map_or(0, |s| s.dim());
    cfg.validate(d)?;
    let mut pooled: Vec<Option<SegStats>> = vec![None; k];
    // canonical order of absorption, so the sums do not depend on the recordings' order
    let refs: Vec<&[SegStats]> = segs.iter().map(|s| s.as_slice()).collect();
    let order = canonical_chain_order(&refs);
    for &i in &order {
        for (s, &l) in segs[i].iter().zip(&labels[i]) {
            match &mut pooled[l] {
                Some(p) => p.absorb(s),
                slot => *slot = Some(s.clone()),
            }
        }
    }
    let mut m = Model::empty(d, MergeRule::Fusion, cfg.min_covar);
    m.n_types = 1;
    let mut gaussians = Vec::with_capacity(k);
    for p in pooled.iter().flatten() {
        let g = state_gaussian(p, cfg)?;
        gaussians.push(g.clone());
        m.push_state(State::new(g, 0));
    }
    let mut start: BTreeMap<usize, f64> = BTreeMap::new();
    let mut scores = Vec::with_capacity(segs.len());
    for (s, l) in segs.iter().zip(labels) {
        if let Some(&first) = l.first() {
            *start.entry(first).or_insert(0.0) += 1.0;
        }
        for (t, (seg, &g)) in s.iter().zip(l).enumerate() {
            *m.trans[g].entry(g).or_insert(0.0) += seg.n;
            if let Some(&next) = l.get(t + 1) {
                *m.trans[g].entry(next).or_insert(0.0) += 1.0;
            }
        }
        let frames: f64 = s.iter().map(|x| x.n).sum();
        let ll: f64 = s
            .iter()
            .zip(l)
            .map(|(x, &g)| x.log_lik(&gaussians[g]))
            .sum();
        scores.push(ll / frames);
    }
    m.start = start;
    Ok((m, scores))
}

/// The share of frames that return to a group seen earlier in the same recording (a run of
/// segments of one group that is not the group's first run in the recording), per
/// recording: `labels[i]` the groups of recording i's segments and `frames[i]` their frame
/// counts.
pub fn revisit_fractions(labels: &[Vec<usize>], frames: &[Vec<f64>]) -> Vec<f64> {
    labels
        .iter()
        .zip(frames)
        .map(|(l, n)| {
            let mut seen = std::collections::BTreeSet::new();
            let (mut back, mut total) = (0.0, 0.0);
            let mut returning = false;
            for (t, (&g, &c)) in l.iter().zip(n).enumerate() {
                if t == 0 || l[t - 1] != g {
                    returning = seen.contains(&g);
                }
                seen.insert(g);
                if returning {
                    back += c;
                }
                total += c;
            }
            if total > 0.0 {
                back / total
            } else {
                0.0
            }
        })
        .collect()
}

/// The least share of a recording's frames a group needs to count among its behaviours in
/// [`disorders`] (fewer frames: a passing transition, not a behaviour).
pub const MIN_BEHAVIOUR_SHARE: f64 = 0.05;

/// Per recording, how far its behaviours' order disagrees with that of the recording most
/// like it: the recording (another one) with the largest Jaccard overlap of their
/// behaviours (groups holding at least [`MIN_BEHAVIOUR_SHARE`] of the frames; ties: the
/// first), and over the behaviours both show, in the order each shows them first,
/// `1 - LCS / common`. 0 when they share fewer than three behaviours or there is no other
/// recording. Recordings of one action show their parts in one order (0); routines show
/// the same behaviours in other orders. O(R^2 G + R G^2) for R recordings of G groups.
pub fn disorders(labels: &[Vec<usize>], frames: &[Vec<f64>]) -> Vec<f64> {
    let orders: Vec<Vec<usize>> = labels
        .iter()
        .zip(frames)
        .map(|(l, n)| {
            let total: f64 = n.iter().sum();
            let mut weight: BTreeMap<usize, f64> = BTreeMap::new();
            for (&g, &c) in l.iter().zip(n) {
                *weight.entry(g).or_insert(0.0) += c;
            }
            let mut order: Vec<usize> = Vec::new();
            for &g in l {
                if weight[&g] >= MIN_BEHAVIOUR_SHARE * total && !order.contains(&g) {
                    order.push(g);
                }
            }
            order
        })
        .collect();
    let sets: Vec<std::collections::BTreeSet<usize>> =
        orders.iter().map(|o| o.iter().copied().collect()).collect();
    (0..orders.len())
        .map(|i| {
            let mut best: Option<(f64, usize)> = None;
            for j in (0..orders.len()).filter(|&j| j != i) {
                let inter = sets[i].intersection(&sets[j]).count() as f64;
                let union = sets[i].union(&sets[j]).count().max(1) as f64;
                let jac = inter / union;
                if best.is_none_or(|(b, _)| jac > b) {
                    best = Some((jac, j));
                }
            }
            let Some((_, j)) = best else { return 0.0 };
            let a: Vec<usize> = orders[i]
                .iter()
                .copied()
                .filter(|g| sets[j].contains(g))
                .collect();
            let b: Vec<usize> = orders[j]
                .iter()
                .copied()
                .filter(|g| sets[i].contains(g))
                .collect();
            if a.len() < 3 {
                return 0.0;
            }
            1.0 - lcs_len(&a, &b) as f64 / a.len() as f64
        })
        .collect()
}

/// Length of the longest common subsequence (dynamic programming, O(|a| |b|)).
fn lcs_len(a: &[usize], b: &[usize]) -> usize {
    let mut row = vec![0usize; b.len() + 1];
    for &x in a {
        let mut diag = 0;
        for (j, &y) in b.iter().enumerate() {
            let up = row[j + 1];
            row[j + 1] = if x == y { diag + 1 } else { up.max(row[j]) };
            diag = up;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64 as Rng;

    fn noisy(n: usize, mean: [f64; 2], sd: f64, rng: &mut Rng) -> Vec<f64> {
        (0..n)
            .flat_map(|_| [mean[0] + sd * rng.normal(), mean[1] + sd * rng.normal()])
            .collect()
    }

    #[test]
    fn recurring_behaviours_get_one_cluster_each() {
        // A B A C B: five segments of 30 noisy frames about three means
        let mut rng = Rng::new(3);
        let means = [[0.0, 0.0], [5.0, 0.0], [0.0, 0.0], [0.0, 5.0], [5.0, 0.0]];
        let segs: Vec<SegStats> = means
            .iter()
            .map(|m| SegStats::from_rows(&noisy(30, *m, 1.0, &mut rng), 2))
            .collect();
        let lab = cluster(&segs, 1.0, 1e-6).unwrap();
        assert_eq!(lab[0], lab[2]);
        assert_eq!(lab[1], lab[4]);
        assert_ne!(lab[0], lab[1]);
        assert_ne!(lab[0], lab[3]);
        assert_ne!(lab[1], lab[3]);
        // numbered by their means, lexicographically
        let mean_of = |k: usize| {
            let idx: Vec<usize> = (0..5).filter(|&i| lab[i] == k).collect();
            SegStats::pool(idx.iter().map(|&i| &segs[i])).unwrap().mean
        };
        assert!(mean_of(0) < mean_of(1) && mean_of(1) < mean_of(2));
    }

    #[test]
    fn pieces_of_one_behaviour_merge_and_order_does_not_matter() {
        let mut rng = Rng::new(5);
        let rows = noisy(200, [1.0, 2.0], 0.5, &mut rng);
        let segs: Vec<SegStats> = rows.chunks(80).map(|r| SegStats::from_rows(r, 2)).collect();
        assert_eq!(cluster(&segs, 1.0, 1e-6).unwrap(), vec![0; 5]);
        assert!(cluster(&[], 1.0, 1e-6).unwrap().is_empty());
    }

    #[test]
    fn correlated_frames_need_larger_differences() {
        // two means 1 sd apart in 40-frame segments: apart when frames are independent,
        // one cluster when they carry the information of a few frames each
        let mut rng = Rng::new(9);
        let segs: Vec<SegStats> = (0..6)
            .map(|k| SegStats::from_rows(&noisy(40, [(k % 2) as f64, 0.0], 1.0, &mut rng), 2))
            .collect();
        let apart = cluster(&segs, 1.0, 1e-6).unwrap();
        assert_eq!(apart, vec![0, 1, 0, 1, 0, 1]);
        assert_eq!(cluster(&segs, 0.05, 1e-6).unwrap(), vec![0; 6]);
    }

    #[test]
    fn pooled_spread_is_the_spread_of_the_pooled_statistics() {
        let mut rng = Rng::new(11);
        for d in 1..5 {
            let a = SegStats::from_rows(&noisy(30, [0.0, 1.0], 0.5, &mut rng)[..], 2);
            let b = SegStats::from_rows(&noisy(20, [2.0, -1.0], 0.3, &mut rng)[..], 2);
            let (a, b) = if d == 2 {
                (a, b)
            } else {
                (widen(&a, d), widen(&b, d))
            };
            let mut m = a.clone();
            m.absorb(&b);
            let mut buf = vec![0.0; d * d];
            let (want, got) = (spread(&m, 1e-6), pooled_spread(&a, &b, 1e-6, &mut buf));
            assert!(
                (want - got).abs() <= 1e-9 * want.abs().max(1.0),
                "{want} {got}"
            );
            // log_det against nalgebra's Cholesky
            let mut cov: Vec<f64> = m.scatter.iter().map(|v| v / m.n).collect();
            for i in 0..d {
                cov[i * d + i] += 1e-6;
            }
            let oracle = nalgebra::DMatrix::from_row_slice(d, d, &cov)
                .cholesky()
                .map(|c| 2.0 * c.l().diagonal().iter().map(|v| v.ln()).sum::<f64>())
                .unwrap();
            assert!((log_det(&mut cov, d) - oracle).abs() < 1e-10);
        }
        let mut singular = vec![1.0, 1.0, 1.0, 1.0];
        assert_eq!(log_det(&mut singular, 2), f64::INFINITY);
    }

    /// `s` (2-D) in `d` dimensions: the first `d` of its coordinates and their copies.
    fn widen(s: &SegStats, d: usize) -> SegStats {
        let src = |i: usize| i % 2;
        SegStats {
            n: s.n,
            mean: (0..d).map(|i| s.mean[src(i)] + i as f64).collect(),
            scatter: (0..d * d)
                .map(|k| {
                    let (i, j) = (k / d, k % d);
                    let v = s.scatter[src(i) * 2 + src(j)];
                    if i == j {
                        v
                    } else if src(i) == src(j) {
                        0.9 * v
                    } else {
                        v
                    }
                })
                .collect(),
        }
    }

    #[test]
    fn lag_one_of_white_noise_and_of_a_ramp() {
        let mut rng = Rng::new(1);
        let white: Vec<f64> = (0..4000).map(|_| rng.normal()).collect();
        // the lag-1 autocorrelation num / den: about 0 for white noise, about 1 for a ramp
        let (n, d) = lag_one(&white, 1, &[2000, 2000]).unwrap();
        assert!((n / d).abs() < 0.05, "{}", n / d);
        let ramp: Vec<f64> = (0..400).map(|t| t as f64).collect();
        let (n, d) = lag_one(&ramp, 1, &[400]).unwrap();
        assert!(n / d > 0.98, "{}", n / d);
        assert!(lag_one(&ramp, 1, &[399]).is_err());
    }

    #[test]
    fn bad_parameters_are_refused() {
        let s = SegStats::from_rows(&[0.0, 1.0, 2.0], 1);
        assert!(cluster(std::slice::from_ref(&s), 0.0, 1e-6).is_err());
        assert!(cluster(&[s], 1.0, 0.0).is_err());
    }

    #[test]
    fn revisits_count_frames_of_returning_runs() {
        // A A B A C: the last A run (3 frames) returns; B and C are new
        let f = revisit_fractions(&[vec![0, 0, 1, 0, 2]], &[vec![2.0, 2.0, 1.0, 3.0, 2.0]]);
        assert!((f[0] - 0.3).abs() < 1e-12);
        assert_eq!(
            revisit_fractions(&[vec![0, 1, 2]], &[vec![1.0; 3]]),
            vec![0.0]
        );
        assert_eq!(revisit_fractions(&[vec![]], &[vec![]]), vec![0.0]);
    }

    fn cfg(d: usize) -> ProfileConfig {
        ProfileConfig::new(vec![0.0; d], 0.0, 1e-6, vec![1.0; d])
    }

    #[test]
    fn a_repeated_behaviour_is_a_loop_and_order_does_not_matter() {
        let mut rng = Rng::new(11);
        let mut rec = |means: &[[f64; 2]]| -> Vec<SegStats> {
            means
                .iter()
                .map(|m| SegStats::from_rows(&noisy(30, *m, 0.5, &mut rng), 2))
                .collect()
        };
        let a = [0.0, 0.0];
        let b = [6.0, 0.0];
        let segs = vec![rec(&[a, b, a, b]), rec(&[b, a])];
        let g = group(&segs, 1.0, 1e-6, 1000, false).unwrap();
        assert_eq!(g.k, 2);
        assert_eq!(g.labels[0], vec![0, 1, 0, 1]);
        assert_eq!(g.labels[1], vec![1, 0]);
        let (m, scores) = model(&segs, &g.labels, g.k, &cfg(2)).unwrap();
        assert_eq!(m.n_states(), 2);
        // both ways between the two states: a loop
        let rows = m.transition_rows();
        assert!(rows[0].iter().any(|&(j, p)| j == 1 && p > 0.0));
        assert!(rows[1].iter().any(|&(j, p)| j == 0 && p > 0.0));
        for r in &rows {
            assert!((r.iter().map(|e| e.1).sum::<f64>() - 1.0).abs() < 1e-15);
        }
        assert!(scores.iter().all(|v| v.is_finite()));
        // the other order: the same groups, the same model
        let swapped = vec![segs[1].clone(), segs[0].clone()];
        let g2 = group(&swapped, 1.0, 1e-6, 1000, false).unwrap();
        assert_eq!(g2.labels, vec![g.labels[1].clone(), g.labels[0].clone()]);
        let (m2, _) = model(&swapped, &g2.labels, g2.k, &cfg(2)).unwrap();
        for s in 0..2 {
            assert_eq!(m.states[s].moments(), m2.states[s].moments());
        }
    }

    #[test]
    fn labels_must_cover_every_segment_and_group() {
        let s = SegStats::from_rows(&[0.0, 1.0, 2.0, 1.0], 1);
        let segs = vec![vec![s.clone(), s]];
        assert!(model(&segs, &[vec![0]], 1, &cfg(1)).is_err());
        assert!(model(&segs, &[vec![0, 2]], 2, &cfg(1)).is_err());
        assert!(model(&segs, &[vec![0, 0]], 2, &cfg(1)).is_err());
        assert!(model(&segs, &[vec![0, 1]], 2, &cfg(1)).is_ok());
    }

    #[test]
    fn disorder_is_zero_for_one_order_and_large_for_permutations() {
        let ones = |l: &[usize]| vec![1.0; l.len()];
        let same = vec![vec![0, 1, 2, 3], vec![0, 0, 1, 2, 3, 3]];
        let frames: Vec<Vec<f64>> = same.iter().map(|l| ones(l)).collect();
        assert_eq!(disorders(&same, &frames), vec![0.0, 0.0]);
        // the same four behaviours in reverse: LCS 1 of 4
        let perm = vec![vec![0, 1, 2, 3], vec![3, 2, 1, 0]];
        let frames: Vec<Vec<f64>> = perm.iter().map(|l| ones(l)).collect();
        assert_eq!(disorders(&perm, &frames), vec![0.75, 0.75]);
        // a passing group (under 5 % of the frames) does not count; two in common is too few
        let short = vec![vec![0, 9, 1], vec![1, 0]];
        let frames = vec![vec![50.0, 1.0, 50.0], vec![10.0, 10.0]];
        assert_eq!(disorders(&short, &frames), vec![0.0, 0.0]);
        assert_eq!(disorders(&[vec![0, 1, 2]], &[vec![1.0; 3]]), vec![0.0]);
        assert_eq!(lcs_len(&[1, 2, 3, 4], &[2, 4, 3]), 2);
    }

    #[test]
    fn beyond_the_cap_the_rest_joins_the_sampled_groups() {
        let mut rng = Rng::new(21);
        let a = [0.0, 0.0];
        let b = [6.0, 0.0];
        let segs: Vec<Vec<SegStats>> = (0..12)
            .map(|r| {
                let order = if r % 2 == 0 { [a, b, a] } else { [b, a, b] };
                order
                    .iter()
                    .map(|m| SegStats::from_rows(&noisy(30, *m, 0.5, &mut rng), 2))
                    .collect()
            })
            .collect();
        let all = group(&segs, 1.0, 1e-6, 1000, false).unwrap();
        let capped = group(&segs, 1.0, 1e-6, 7, false).unwrap();
        assert_eq!(all.k, 2);
        assert_eq!(capped.k, 2);
        assert_eq!(capped.labels, all.labels);
        assert_eq!(all.sampled.len(), 12);
        assert!(capped.sampled.len() < 12 && !capped.sampled.is_empty());
    }

    #[test]
    fn held_out_likelihood_merges_what_only_one_session_shows() {
        // three behaviours in six sessions; the third is held still in a posture whose
        // offset differs from session to session by more than its spread, so with many
        // frames the BIC keeps every session's posture apart; the other half of the
        // recordings does not bear that out
        let mut rng = Rng::new(8);
        let segs: Vec<Vec<SegStats>> = (0..6)
            .map(|r| {
                let still = [-8.0, 0.5 * r as f64];
                let mut out = Vec::new();
                for (m, sd) in [
                    ([0.0, 0.0], 1.0),
                    (still, 0.3),
                    ([8.0, 0.0], 1.0),
                    (still, 0.3),
                ] {
                    for _ in 0..3 {
                        out.push(SegStats::from_rows(&noisy(60, m, sd, &mut rng), 2));
                    }
                }
                out
            })
            .collect();
        let bic = group(&segs, 1.0, 1e-6, 1000, false).unwrap();
        let held = group(&segs, 1.0, 1e-6, 1000, true).unwrap();
        assert!(bic.k > 4, "the BIC splits the postures: {}", bic.k);
        // the six offsets form a continuum (interleaved between the halves): at most two
        // posture groups, never with the moving behaviours, which stay apart
        assert!(
            held.k < bic.k && held.k <= 4,
            "{} groups of {}",
            held.k,
            bic.k
        );
        let still: std::collections::BTreeSet<usize> = held.labels.iter().map(|l| l[3]).collect();
        let moving: std::collections::BTreeSet<usize> =
            held.labels.iter().flat_map(|l| [l[0], l[6]]).collect();
        assert!(still.len() <= 2 && moving.len() == 2 && still.is_disjoint(&moving));
        assert!(held.labels.iter().all(|l| l[0] != l[6]));
    }
}
