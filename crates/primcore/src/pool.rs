//! Learning with type profiles (`pooling="type"`): the model built from one trained chain of
//! states per type instead of one chain per demonstration.
//!
//! 1. Every type's demonstrations are pooled into a [`crate::profile::Profile`] (states
//!    trained on all of them, so they carry the between-demonstration spread).
//! 2. The profiles are merged into one HMM by the thesis's state merging (Sec. 4.2.3:
//!    monotone alignment by symmetric KL below theta, in a canonical order, then
//!    consolidation), so that the parts types have in common become shared states, the
//!    shared primitives of Sec. 4.2.4 (all tabletop actions leave the origin the same way;
//!    a push over two squares begins with the push over one).
//! 3. Each merged state is re-estimated from the pooled statistics of all the profile states
//!    it absorbed, and the transitions are counted again from every demonstration's
//!    alignment (frames stay in a state, one count per move), so rows sum to one exactly.
//! 4. Where types share states, the same profiles are assembled a second time with every
//!    type's states its own: the model recognition decodes with ([`Recognition`]).
//!
//! The model's size follows the number of types and the length of their motions, not the
//! number of demonstrations. Inputs are segment statistics (never frames), so the same call
//! rebuilds the model exactly from stored statistics (incremental learning). Cost: the
//! profiles (see [`crate::profile`]) plus one merge of the profile chains, O(S^2 d^2) for S
//! profile states.

use crate::covering::Chain;
use crate::error::{PrimError, Result};
use crate::hmm::{MergeRule, Model, State};
use crate::interrupt::{check, Interrupt};
use crate::profile::{build_profile, loo_scores, state_gaussian, Profile, ProfileConfig, SegStats};
use std::collections::{BTreeMap, BTreeSet};

/// Parameters of [`fit_pooled`].
#[derive(Debug, Clone)]
pub struct PoolConfig {
    pub profile: ProfileConfig,
    /// Merge threshold between profile states (nats); `None`: the statistical rule of
    /// `share_states` (states the data cannot tell apart).
    pub theta: Option<f64>,
    pub rule: MergeRule,
    /// Merge the profiles into shared states (false: every type keeps its own states).
    pub share: bool,
    /// Split types whose demonstrations fall into clearly separate groups
    /// ([`crate::types::split_types`]).
    pub split: bool,
}

/// The result of [`fit_pooled`].
#[derive(Debug, Clone)]
pub struct Pooled {
    pub model: Model,
    /// The type of every demonstration after splitting (the given types without `split`),
    /// and the given type of every such type.
    pub types: Vec<usize>,
    pub parents: Vec<usize>,
    pub theta: f64,
    /// Collapsed state path of every demonstration (a prefix of its type's path).
    pub paths: Vec<Vec<usize>>,
    /// The collapsed state path of every type's whole profile.
    pub type_paths: Vec<Vec<usize>>,
    /// Leave-one-out per-frame log-likelihood of every demonstration (NaN: its type has no
    /// other member to hold it out against).
    pub loo: Vec<f64>,
    /// Per-frame log-likelihood of every demonstration along its alignment, under the model
    /// recognition decodes with (`recognition`'s when there is one, else `model`).
    pub train: Vec<f64>,
    /// Per-frame log-probability of the start and transitions along the same alignment.
    pub trans: Vec<f64>,
    /// Per state, the level of per-frame log-likelihood a segment must reach in it to be part
    /// of it (what the approximate method of Sec. 5.5.1 calls a match): the lower of the
    /// lowest training segment of the state and the state's mean less 3.09 standard
    /// deviations of the segment levels (pooled over all states; a one-sided 0.1 % level).
    pub floors: Vec<f64>,
    /// Per state, whether it is a rest: its frames move, on average, less than 5 % of the
    /// median speed (arc length per frame) of the moving segments (the object or hand is
    /// still).
    pub still: Vec<bool>,
    /// The model recognition decodes with, when `model` shares states between types (see
    /// [`Recognition`]); `None`: `model` itself.
    pub recognition: Option<Recognition>,
}

/// The model of the same profiles with every type's states its own: a state `model` shares
/// between types is, for recognition, one state per type, estimated from that type's frames
/// alone. Sharing says that two types pass through the same part of a motion (the shared
/// primitives, Sec. 4.2.4); it does not say that they pass through it identically, and the
/// small differences that the sharing test cannot tell apart on a few demonstrations add up,
/// over the frames of a recording, to evidence for one type (measured: GunPoint 0.893 with
/// the shared states' pooled Gaussians, 0.947 with the types' own; LASA 0.933 and 0.967).
/// `train` and `trans` of [`Pooled`] are scores under this model then.
#[derive(Debug, Clone)]
pub struct Recognition {
    pub model: Model,
    /// The state of `model` (the shared model) every state of this one is part of.
    pub of: Vec<usize>,
    /// Collapsed state path of every demonstration under this model.
    pub paths: Vec<Vec<usize>>,
}

/// Half the symmetric KL from each state of a chain to its nearest *distinct* neighbour in
/// the chain, going outwards past neighbours the chain's own frames cannot tell apart from it
/// (a rest in several pieces): the chain's resolution at that state (the thesis's theta rule
/// of Sec. 5.6.5, taken locally). Infinite when no state of the chain differs.
fn local_theta(states: &[crate::gaussian::Gaussian], frames: &[f64]) -> Vec<f64> {
    let n = states.len();
    (0..n)
        .map(|i| {
            let distinct = |j: usize| {
                !crate::profile::indistinguishable(&states[i], &states[j], frames[i], frames[j])
            };
            let left = (0..i).rev().find(|&j| distinct(j));
            let right = (i + 1..n).find(|&j| distinct(j));
            0.5 * left
                .into_iter()
                .chain(right)
                .map(|j| crate::kl::sym_kl(&states[i], &states[j]))
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// Standard normal quantile of the one-sided 0.1 % level of the state floors.
const FLOOR_Z: f64 = 3.090_232_306_167_813;

/// Merges the profile chains (canonical order) into one model by the thesis's monotone
/// alignment, on the shape Gaussians of the states. Two states become one only when both
///
/// * the demonstrations cannot tell them apart: their symmetric KL is within what two
///   estimates of one Gaussian from `m_a` and `m_b` demonstrations differ by,
///   2 KL ~ (1/m_a + 1/m_b) chi2_k with k = d + d(d+1)/2 parameters, at the 99 % level
///   (demonstrations are the independent samples of a motion; its frames are not), and
/// * the new chain's state is closer than half the KL to its nearest distinct neighbour in
///   its own chain ([`local_theta`]: theta of Sec. 5.6.5, locally): tying two states that
///   differ by as much as a step along the motion would cost recognition the difference.
///
/// Merged states are re-estimated from the pooled shape statistics after every chain. A
/// given `theta` replaces both tests.
fn share_states(
    profiles: &[Profile],
    shape_pools: &[Vec<SegStats>],
    chains: &[Chain],
    d: usize,
    cfg: &PoolConfig,
    stop: &dyn Interrupt,
) -> Result<(Model, Vec<Vec<usize>>)> {
    let k = (d + d * (d + 1) / 2) as f64;
    let q = crate::profile::chi2_quantile(k, crate::profile::Z99);
    let stats: Vec<&[SegStats]> = profiles.iter().map(|p| p.stats.as_slice()).collect();
    let order = crate::profile::canonical_chain_order(&stats);
    let mut model = Model::empty(d, cfg.rule, cfg.profile.min_covar);
    // per model state: demonstrations and pooled shape statistics
    let mut members: Vec<f64> = Vec::new();
    let mut pooled: Vec<SegStats> = Vec::new();
    let mut ids: Vec<Vec<usize>> = vec![Vec::new(); profiles.len()];
    for t in order {
        check(stop)?;
        let p = &profiles[t];
        let frames: Vec<f64> = p.stats.iter().map(|s| s.n).collect();
        let local = local_theta(&chains[t].states, &frames);
        let limit = |j: usize, i: usize| -> f64 {
            if let Some(theta) = cfg.theta {
                return theta;
            }
            let (ma, mb) = (members[j].max(1.0), (p.members[i] as f64).max(1.0));
            (0.5 * q * (1.0 / ma + 1.0 / mb)).min(local[i])
        };
        let out = model.merge_chain_with(&chains[t], &limit)?;
        for (i, &s) in out.ids.iter().enumerate() {
            if s == members.len() {
                members.push(p.members[i] as f64);
                pooled.push(shape_pools[t][i].clone());
            } else {
                members[s] += p.members[i] as f64;
                pooled[s].absorb(&shape_pools[t][i]);
            }
            model.states[s].components = vec![(1.0, state_gaussian(&pooled[s], &cfg.profile)?)];
        }
        ids[t] = out.ids;
    }
    Ok((model, ids))
}

/// Splits flat per-segment values (one per segment of every sequence, in order) by the
/// sequences' segment counts `lens`.
pub fn split_by_lens(flat: &[f64], lens: &[usize]) -> Result<Vec<Vec<f64>>> {
    let total: usize = lens.iter().sum();
    if flat.len() != total {
        return Err(PrimError::InvalidInput(format!(
            "{} values for {total} segments",
            flat.len()
        )));
    }
    let mut at = 0;
    Ok(lens
        .iter()
        .map(|&l| {
            let v = flat[at..at + l].to_vec();
            at += l;
            v
        })
        .collect())
}

/// Fits the pooled model: `segs[i]` are the frame statistics of the segments of
/// demonstration i, `shapes[i]` their shape statistics (see
/// [`crate::covering::cover_segments`]) and `types[i]` its type (types are `0..n_types`, each
/// with at least one member). States are trained on the frames; which states of different
/// types are one is decided on their shapes, so that a push that stops after one square and
/// one that passes through it at speed share that square's state (Fig. 4.12).
pub fn fit_pooled(
    segs: &[Vec<SegStats>],
    shapes: &[Vec<SegStats>],
    arcs: &[Vec<f64>],
    types: &[usize],
    cfg: &PoolConfig,
    stop: &dyn Interrupt,
) -> Result<Pooled> {
    let same = |o: usize| o == segs.len();
    if !same(shapes.len())
        || !same(arcs.len())
        || shapes.iter().zip(segs).any(|(a, b)| a.len() != b.len())
        || arcs.iter().zip(segs).any(|(a, b)| a.len() != b.len())
        || arcs.iter().flatten().any(|v| !(v.is_finite() && *v >= 0.0))
    {
        return Err(PrimError::InvalidInput(
            "shape statistics or arc lengths do not match the frame statistics".into(),
        ));
    }
    if segs.is_empty() {
        return Err(PrimError::InvalidInput("no sequences given".into()));
    }
    if types.len() != segs.len() {
        return Err(PrimError::InvalidInput(format!(
            "{} types for {} sequences",
            types.len(),
            segs.len()
        )));
    }
    let d = segs
        .iter()
        .find_map(|s| s.first())
        .map(|s| s.dim())
        .ok_or_else(|| PrimError::InvalidInput("every sequence is empty".into()))?;
    cfg.profile.validate(d)?;
    if let Some(th) = cfg.theta {
        if !(th.is_finite() && th > 0.0) {
            return Err(PrimError::param(
                "theta",
                format!("must be a positive finite KL distance, got {th}"),
            ));
        }
    }
    for (i, s) in segs.iter().enumerate() {
        if s.is_empty() {
            return Err(PrimError::seq(i, "has no segments"));
        }
        if s.iter().any(|x| x.dim() != d) {
            return Err(PrimError::seq(
                i,
                format!("has segments of another dimension than {d}"),
            ));
        }
    }
    let n_types = types.iter().copied().max().map_or(0, |m| m + 1);
    if let Some(t) = (0..n_types).find(|t| !types.contains(t)) {
        return Err(PrimError::InvalidInput(format!(
            "type {t} has no sequences (types must be 0..{n_types})"
        )));
    }
    let typical = crate::profile::typical_speed(
        segs.iter()
            .zip(arcs)
            .flat_map(|(s, a)| s.iter().zip(a.iter().copied())),
    );
    let (types, parents) = if cfg.split {
        let chains: Vec<&[SegStats]> = segs.iter().map(|s| s.as_slice()).collect();
        crate::types::split_types(&chains, types, &cfg.profile.scale, stop)?
    } else {
        (types.to_vec(), (0..n_types).collect())
    };
    let types = types.as_slice();
    let n_types = parents.len();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); n_types];
    for (i, &t) in types.iter().enumerate() {
        members[t].push(i);
    }
    // members in a canonical order (a function of their statistics), so that every sum
    // below runs in the same order whatever the order of the input: the model of the same
    // data is the same bit for bit, fitted at once or added to in chunks
    for m in &mut members {
        let chains: Vec<&[SegStats]> = m.iter().map(|&i| segs[i].as_slice()).collect();
        let order = crate::profile::canonical_chain_order(&chains);
        *m = order.into_iter().map(|k| m[k]).collect();
    }

    // 1. profiles, and the leave-one-out scores within each type: the types are independent,
    //    so they are built in parallel (each by the same code, so the same bits)
    let built = crate::batch::par_map(
        n_types,
        |t| {
            let m = &members[t];
            let chains: Vec<&[SegStats]> = m.iter().map(|&i| segs[i].as_slice()).collect();
            let arc: Vec<&[f64]> = m.iter().map(|&i| arcs[i].as_slice()).collect();
            let p = build_profile(&chains, &arc, typical, &cfg.profile)?;
            let scores = loo_scores(&chains, &p, &cfg.profile);
            Ok((p, scores))
        },
        stop,
    )?;
    let mut profiles: Vec<Profile> = Vec::with_capacity(n_types);
    let mut loo = vec![f64::NAN; segs.len()];
    for ((p, scores), m) in built.into_iter().zip(&members) {
        for (&i, v) in m.iter().zip(scores) {
            loo[i] = v;
        }
        profiles.push(p);
    }

    // 2. the profiles merged into one model by the thesis's state merging, on their shapes
    let mut shape_pools: Vec<Vec<SegStats>> = Vec::with_capacity(profiles.len());
    for (p, m) in profiles.iter().zip(&members) {
        let mut pools: Vec<Option<SegStats>> = vec![None; p.states.len()];
        for (a, &i) in p.assign.iter().zip(m) {
            for (k, &j) in a.iter().enumerate() {
                match &mut pools[j] {
                    None => pools[j] = Some(shapes[i][k].clone()),
                    Some(acc) => acc.absorb(&shapes[i][k]),
                }
            }
        }
        shape_pools.push(pools.into_iter().flatten().collect());
    }
    let profile_chains: Vec<Chain> = profiles
        .iter()
        .zip(&shape_pools)
        .map(|(p, sp)| -> Result<Chain> {
            let frames: Vec<usize> = p
                .stats
                .iter()
                .map(|s| s.n.round().max(1.0) as usize)
                .collect();
            let mut starts = Vec::with_capacity(frames.len());
            let mut at = 0;
            for f in &frames {
                starts.push(at);
                at += f;
            }
            Ok(Chain {
                states: sp
                    .iter()
                    .map(|s| state_gaussian(s, &cfg.profile))
                    .collect::<Result<Vec<_>>>()?,
                frames,
                starts,
            })
        })
        .collect::<Result<_>>()?;
    let unshared = || {
        let mut model = Model::empty(d, cfg.rule, cfg.profile.min_covar);
        let ids: Vec<Vec<usize>> = profile_chains
            .iter()
            .enumerate()
            .map(|(t, c)| {
                c.states
                    .iter()
                    .map(|g| model.push_state(State::new(g.clone(), t)))
                    .collect()
            })
            .collect();
        (model, ids)
    };
    let fit = Fitted {
        profiles: &profiles,
        members: &members,
        segs,
        arcs,
        typical,
        n_types,
        cfg,
    };
    let (model, ids) = if cfg.share {
        share_states(&profiles, &shape_pools, &profile_chains, d, cfg, stop)?
    } else {
        unshared()
    };
    let shared = fit.assemble(model, &ids)?;
    // recognition keeps every type's own states where the model shares them (see Recognition)
    let mut recognition = None;
    if cfg.share {
        let (model, own_ids) = unshared();
        let own = fit.assemble(model, &own_ids)?;
        if own.model.n_states() > shared.model.n_states() {
            let mut of = vec![usize::MAX; own.model.n_states()];
            for (row, own_row) in ids.iter().zip(&own_ids) {
                for (&s, &o) in row.iter().zip(own_row) {
                    let o = own.new_of[o];
                    if o != usize::MAX {
                        of[o] = shared.new_of[s];
                    }
                }
            }
            if of.contains(&usize::MAX) {
                return Err(PrimError::Internal(
                    "a recognition state without a shared state".into(),
                ));
            }
            recognition = Some((own, of));
        }
    }
    // the given threshold, or none: states were shared by the statistical test
    let theta = cfg.theta.unwrap_or(f64::NAN);
    let (train, trans) = match &recognition {
        Some((own, _)) => (own.train.clone(), own.trans.clone()),
        None => (shared.train.clone(), shared.trans.clone()),
    };
    Ok(Pooled {
        model: shared.model,
        types: types.to_vec(),
        parents,
        theta,
        paths: shared.paths,
        type_paths: shared.type_paths,
        loo,
        train,
        trans,
        floors: shared.floors,
        still: shared.still,
        recognition: recognition.map(|(own, of)| Recognition {
            model: own.model,
            of,
            paths: own.paths,
        }),
    })
}

/// What [`fit_pooled`] has learnt before it builds a model: the profiles, every type's
/// members, and the data they were trained on.
struct Fitted<'a> {
    profiles: &'a [Profile],
    members: &'a [Vec<usize>],
    segs: &'a [Vec<SegStats>],
    arcs: &'a [Vec<f64>],
    typical: f64,
    n_types: usize,
    cfg: &'a PoolConfig,
}

/// One model built from the profiles and the state `ids[t][j]` each profile state j of type
/// t became.
struct Assembly {
    model: Model,
    paths: Vec<Vec<usize>>,
    type_paths: Vec<Vec<usize>>,
    train: Vec<f64>,
    trans: Vec<f64>,
    floors: Vec<f64>,
    still: Vec<bool>,
    /// The number after [`Model::retain`] of every state of `ids` (usize::MAX: unused).
    new_of: Vec<usize>,
}

impl Fitted<'_> {
    /// The states re-estimated from the pooled statistics of the profile states each
    /// absorbed, the transitions counted again from every demonstration's alignment, the
    /// unused states dropped, and the training scores along the alignments.
    fn assemble(&self, mut model: Model, ids: &[Vec<usize>]) -> Result<Assembly> {
        let Fitted {
            profiles,
            members,
            segs,
            arcs,
            typical,
            n_types,
            cfg,
        } = *self;
        // 3. merged states from the pooled statistics; labels are the types through them
        let n = model.n_states();
        let mut pools: Vec<Option<SegStats>> = vec![None; n];
        let mut through: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
        let mut absorbed = vec![0usize; n];
        for (t, p) in profiles.iter().enumerate() {
            for (j, st) in p.stats.iter().enumerate() {
                let s = ids[t][j];
                match &mut pools[s] {
                    None => pools[s] = Some(st.clone()),
                    Some(acc) => acc.absorb(st),
                }
                through[s].insert(t);
                absorbed[s] += 1;
            }
        }
        for s in 0..n {
            if let Some(p) = &pools[s] {
                let g = state_gaussian(p, &cfg.profile)?;
                model.states[s] = State {
                    components: vec![(1.0, g)],
                    n: absorbed[s],
                    labels: through[s].clone(),
                };
            }
        }
        model.n_types = n_types;
        // transitions counted again from every demonstration's alignment
        for row in &mut model.trans {
            row.clear();
        }
        model.start = BTreeMap::new();
        let mut state_paths: Vec<Vec<usize>> = vec![Vec::new(); segs.len()];
        for (t, (p, m)) in profiles.iter().zip(members).enumerate() {
            for (a, &i) in p.assign.iter().zip(m) {
                let mut prev: Option<usize> = None;
                for (k, &j) in a.iter().enumerate() {
                    let s = ids[t][j];
                    *model.trans[s].entry(s).or_insert(0.0) += segs[i][k].n;
                    match prev {
                        None => *model.start.entry(s).or_insert(0.0) += 1.0,
                        Some(q) if q != s => *model.trans[q].entry(s).or_insert(0.0) += 1.0,
                        _ => {}
                    }
                    if prev != Some(s) {
                        state_paths[i].push(s);
                    }
                    prev = Some(s);
                }
            }
        }
        let used: BTreeSet<usize> = state_paths.iter().flatten().copied().collect();
        let old = model.retain(&used);
        let mut new_of = vec![usize::MAX; n];
        for (k, &o) in old.iter().enumerate() {
            new_of[o] = k;
        }
        let paths: Vec<Vec<usize>> = state_paths
            .iter()
            .map(|p| p.iter().map(|&s| new_of[s]).collect())
            .collect();
        let type_paths: Vec<Vec<usize>> = ids
            .iter()
            .map(|row| {
                let mut out: Vec<usize> = Vec::new();
                for &s in row {
                    let s = new_of[s];
                    if s != usize::MAX && out.last() != Some(&s) {
                        out.push(s);
                    }
                }
                out
            })
            .collect();
        // per-frame training scores along the alignment under the final states (emissions, and
        // start and transitions: a state held for n frames stays n - 1 times and moves once),
        // and the per-frame level of the segments in each state
        let rows = model.transition_rows();
        let log_p = |i: usize, j: usize| -> f64 {
            rows[i]
                .iter()
                .find(|(k, _)| *k == j)
                .map_or(f64::NEG_INFINITY, |(_, p)| p.ln())
        };
        let start = model.start_probs();
        let mut train = vec![f64::NAN; segs.len()];
        let mut trans_score = vec![f64::NAN; segs.len()];
        let mut levels: Vec<Vec<f64>> = vec![Vec::new(); model.n_states()];
        for (t, (p, m)) in profiles.iter().zip(members).enumerate() {
            for (a, &i) in p.assign.iter().zip(m) {
                let mut total = 0.0;
                let mut frames = 0.0;
                let mut trans = 0.0;
                let mut prev: Option<usize> = None;
                for (k, &j) in a.iter().enumerate() {
                    let s = new_of[ids[t][j]];
                    let ll = segs[i][k].log_lik(&model.states[s].components[0].1);
                    levels[s].push(ll / segs[i][k].n);
                    total += ll;
                    frames += segs[i][k].n;
                    trans += match prev {
                        None => start
                            .iter()
                            .find(|(q, _)| *q == s)
                            .map_or(f64::NEG_INFINITY, |(_, p)| p.ln()),
                        Some(q) if q != s => log_p(q, s),
                        Some(_) => log_p(s, s),
                    };
                    trans += (segs[i][k].n - 1.0) * log_p(s, s);
                    prev = Some(s);
                }
                train[i] = total / frames.max(1.0);
                trans_score[i] = trans / frames.max(1.0);
            }
        }
        // rests: states whose frames cover almost no arc length, per frame
        let mut arc_sum = vec![0.0f64; model.n_states()];
        let mut frame_sum = vec![0.0f64; model.n_states()];
        for (t, (p, m)) in profiles.iter().zip(members).enumerate() {
            for (a, &i) in p.assign.iter().zip(m) {
                for (k, &j) in a.iter().enumerate() {
                    let s = new_of[ids[t][j]];
                    arc_sum[s] += arcs[i][k];
                    frame_sum[s] += segs[i][k].n;
                }
            }
        }
        let still: Vec<bool> = arc_sum
            .iter()
            .zip(&frame_sum)
            .map(|(a, n)| {
                typical > 0.0 && a / n.max(1.0) < crate::profile::STILL_FRACTION * typical
            })
            .collect();
        // the spread of segment levels within states, pooled over all states
        let (mut ss, mut dof) = (0.0f64, 0.0f64);
        for v in &levels {
            if v.len() > 1 {
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                ss += v.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
                dof += (v.len() - 1) as f64;
            }
        }
        let spread = if dof > 0.0 { (ss / dof).sqrt() } else { 1.0 };
        let floors = levels
            .iter()
            .map(|v| {
                let mean = v.iter().sum::<f64>() / (v.len() as f64).max(1.0);
                let lowest = v.iter().copied().fold(f64::INFINITY, f64::min);
                lowest.min(mean - FLOOR_Z * spread)
            })
            .collect();
        Ok(Assembly {
            model,
            paths,
            type_paths,
            train,
            trans: trans_score,
            floors,
            still,
            new_of,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interrupt::Never;
    use crate::rng::SplitMix64;

    fn cfg(share: bool) -> PoolConfig {
        PoolConfig {
            profile: ProfileConfig {
                prior: vec![0.01, 0.01],
                shrink: 1.0,
                min_covar: 1e-9,
                iters: 10,
                sample: 40,
                scale: vec![1.0, 1.0],
            },
            theta: None,
            rule: MergeRule::Fusion,
            share,
            split: false,
        }
    }

    fn arcs(segs: &[Vec<SegStats>]) -> Vec<Vec<f64>> {
        segs.iter().map(|s| vec![1.0; s.len()]).collect()
    }

    /// Pushes from the origin along `dir` over `k` unit segments of 10 frames.
    fn push(dir: (f64, f64), k: usize, rng: &mut SplitMix64) -> Vec<SegStats> {
        (0..k)
            .map(|i| {
                let rows: Vec<f64> = (0..10)
                    .flat_map(|f| {
                        let s = i as f64 + f as f64 / 10.0;
                        [
                            s * dir.0 + 0.05 * rng.normal(),
                            s * dir.1 + 0.05 * rng.normal(),
                        ]
                    })
                    .collect();
                SegStats::from_rows(&rows, 2)
            })
            .collect()
    }

    #[test]
    fn types_share_their_common_start_and_the_model_saturates() {
        let mut rng = SplitMix64::new(4);
        let mut segs = Vec::new();
        let mut types = Vec::new();
        for rep in 0..30 {
            // right and up, both leaving the origin through the same first unit
            segs.push(push((1.0, 0.0), 5 + rep % 3, &mut rng));
            types.push(0);
            segs.push(push((0.0, 1.0), 5 + rep % 3, &mut rng));
            types.push(1);
        }
        let few = fit_pooled(
            &segs[..12],
            &segs[..12],
            &arcs(&segs[..12]),
            &types[..12],
            &cfg(true),
            &Never,
        )
        .unwrap();
        let many = fit_pooled(&segs, &segs, &arcs(&segs), &types, &cfg(true), &Never).unwrap();
        assert!(many.model.n_states() <= few.model.n_states() + 1);
        assert!(many.model.n_states() <= 14, "{}", many.model.n_states());
        // every demonstration follows a prefix of its type's path
        for (p, &t) in many.paths.iter().zip(&types) {
            assert_eq!(&many.type_paths[t][..p.len()], &p[..]);
        }
        // rows sum to one
        for row in many.model.transition_rows() {
            let s: f64 = row.iter().map(|(_, p)| p).sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
        assert!(many.loo.iter().all(|v| v.is_finite()));
        let kept = fit_pooled(&segs, &segs, &arcs(&segs), &types, &cfg(false), &Never).unwrap();
        assert!(kept.recognition.is_none());
        assert!(
            kept.model.n_states() > many.model.n_states()
                || many.type_paths[0][0] != many.type_paths[1][0]
        );
    }

    /// Along x for two units, then on along x or turning up for three.
    fn turn(up: bool, rng: &mut SplitMix64) -> Vec<SegStats> {
        (0..5)
            .map(|i| {
                let rows: Vec<f64> = (0..10)
                    .flat_map(|f| {
                        let s = i as f64 + f as f64 / 10.0;
                        let (x, y) = if up && s > 2.0 {
                            (2.0, s - 2.0)
                        } else {
                            (s, 0.0)
                        };
                        [x + 0.05 * rng.normal(), y + 0.05 * rng.normal()]
                    })
                    .collect();
                SegStats::from_rows(&rows, 2)
            })
            .collect()
    }

    #[test]
    fn recognition_keeps_each_types_own_states_where_the_model_shares_them() {
        let mut rng = SplitMix64::new(7);
        let mut segs = Vec::new();
        let mut types = Vec::new();
        for rep in 0..20 {
            segs.push(turn(rep % 2 == 1, &mut rng));
            types.push(rep % 2);
        }
        let many = fit_pooled(&segs, &segs, &arcs(&segs), &types, &cfg(true), &Never).unwrap();
        assert_eq!(
            many.type_paths[0][0], many.type_paths[1][0],
            "{:?}",
            many.type_paths
        );
        // recognition: every type its own states, each part of a shared state, and every
        // demonstration's path under it the shared path once mapped and collapsed
        let rec = many
            .recognition
            .as_ref()
            .expect("the types share their first unit");
        assert!(rec.model.n_states() > many.model.n_states());
        assert_eq!(rec.of.len(), rec.model.n_states());
        assert!(rec.of.iter().all(|&s| s < many.model.n_states()));
        for (own, shared) in rec.paths.iter().zip(&many.paths) {
            let mut mapped: Vec<usize> = own.iter().map(|&r| rec.of[r]).collect();
            mapped.dedup();
            assert_eq!(&mapped, shared);
        }
        for (own, &t) in rec.paths.iter().zip(&types) {
            assert!(own
                .iter()
                .all(|&r| rec.model.states[r].labels == BTreeSet::from([t])));
        }
        for row in rec.model.transition_rows() {
            let s: f64 = row.iter().map(|(_, p)| p).sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
        let own = fit_pooled(&segs, &segs, &arcs(&segs), &types, &cfg(false), &Never).unwrap();
        assert!(own.recognition.is_none());
        assert_eq!(own.model.n_states(), rec.model.n_states());
        // the scores are those of the types' own states
        assert_eq!(own.train, many.train);
    }

    #[test]
    fn the_model_is_the_same_on_one_thread_and_on_two() {
        // the profiles are built in parallel: the schedule must not change a bit
        let mut rng = SplitMix64::new(5);
        let mut segs = Vec::new();
        let mut types = Vec::new();
        for rep in 0..24 {
            segs.push(match rep % 3 {
                0 => push((1.0, 0.0), 4 + rep % 3, &mut rng),
                1 => push((0.0, 1.0), 4 + rep % 3, &mut rng),
                _ => turn(rep % 2 == 0, &mut rng),
            });
            types.push(rep % 3);
        }
        let fit = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| fit_pooled(&segs, &segs, &arcs(&segs), &types, &cfg(true), &Never))
                .unwrap()
        };
        let (one, two) = (fit(1), fit(2));
        assert_eq!(one.model.to_parts(), two.model.to_parts());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&one.loo), bits(&two.loo));
        assert_eq!(one.paths, two.paths);
        assert_eq!(one.type_paths, two.type_paths);
    }

    #[test]
    fn bad_types_are_refused() {
        let mut rng = SplitMix64::new(1);
        let segs = vec![push((1.0, 0.0), 3, &mut rng)];
        assert!(fit_pooled(&segs, &segs, &arcs(&segs), &[1], &cfg(true), &Never).is_err());
        assert!(fit_pooled(&segs, &segs, &arcs(&segs), &[0, 0], &cfg(true), &Never).is_err());
    }
}
