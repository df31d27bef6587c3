//! Sequence types (thesis Sec. 4.2.2): the kinds of demonstration one profile explains.
//!
//! A label sometimes holds motions that are not one motion (LASA's multi-model shapes start
//! from separate regions; a user's label may cover two ways of doing a task). One profile of
//! such a label would align unrelated demonstrations and blur its states, so a label is split
//! into types when its demonstrations fall into two groups that are clearly apart: the
//! 2-medoid partition under open-end DTW of the segment means
//! ([`crate::profile::open_dtw`]) is kept when its mean silhouette is at least
//! [`SILHOUETTE`] (Kaufman and Rousseeuw's "strong structure"; a demonstration alone on its
//! side counts 0, their convention, so it splits off only when the rest is tight), and each
//! group is split again the same way. A continuum of variants (pushes fanning over 40 degrees) has no gap and
//! stays one type; so do labels of fewer than [`MIN_SPLIT`] demonstrations.
//!
//! Everything runs in a canonical order of the chains, so the result does not depend on the
//! order of the input. The medoids and the silhouette come from a canonical sample of at
//! most [`SAMPLE`] demonstrations; the others join the nearer medoid. Cost per attempt:
//! O(s^2 + n) DTWs for a type of n demonstrations (each O(k^2 d) for chains of k segments).

use crate::interrupt::{check, Interrupt};
use crate::profile::{canonical_chain_order, open_dtw_by_dim, MeansByDim, SegStats};

/// Smallest number of demonstrations of a type that is tried for a split.
pub const MIN_SPLIT: usize = 4;

/// Fewest demonstrations on a side of a split.
pub const MIN_SIDE: usize = 1;

/// Mean silhouette a split must reach.
pub const SILHOUETTE: f64 = 0.71;

/// Largest number of demonstrations the medoids and the silhouette are computed on.
pub const SAMPLE: usize = 60;

/// The open-end DTW distance of two chains, the shorter against a prefix of the longer (the
/// first given when both are as long), each with its means laid out by dimension.
fn dist(a: (&[SegStats], &MeansByDim), b: (&[SegStats], &MeansByDim), scale: &[f64]) -> f64 {
    if a.0.len() <= b.0.len() {
        open_dtw_by_dim(a.0, b.1, scale).0
    } else {
        open_dtw_by_dim(b.0, a.1, scale).0
    }
}

/// The 2-medoid partition of a distance matrix (row-major n x n) seeded by the two members
/// furthest apart around the medoid: the side of every member, the mean silhouette and the
/// two medoids; None when a side would have fewer than [`MIN_SIDE`] members. A member alone
/// on its side counts with silhouette 0.
fn two_medoids(dm: &[f64], n: usize) -> Option<(Vec<bool>, f64, usize, usize)> {
    let total = |a: usize| dm[a * n..(a + 1) * n].iter().sum::<f64>();
    let med = (0..n).min_by(|&a, &b| total(a).total_cmp(&total(b)).then(a.cmp(&b)))?;
    let far = |from: usize| {
        (0..n).max_by(|&a, &b| {
            dm[from * n + a]
                .total_cmp(&dm[from * n + b])
                .then(b.cmp(&a))
        })
    };
    let (mut ca, mut cb) = (far(med)?, 0);
    cb = far(ca).unwrap_or(cb);
    if ca == cb {
        return None;
    }
    let mut side = vec![false; n];
    for _ in 0..20 {
        for (k, s) in side.iter_mut().enumerate() {
            *s = dm[k * n + cb] < dm[k * n + ca];
        }
        let medoid = |want: bool| {
            let group: Vec<usize> = (0..n).filter(|&k| side[k] == want).collect();
            group.iter().copied().min_by(|&a, &b| {
                let ta: f64 = group.iter().map(|&g| dm[a * n + g]).sum();
                let tb: f64 = group.iter().map(|&g| dm[b * n + g]).sum();
                ta.total_cmp(&tb).then(a.cmp(&b))
            })
        };
        let (na, nb) = (medoid(false)?, medoid(true)?);
        if (na, nb) == (ca, cb) {
            break;
        }
        (ca, cb) = (na, nb);
    }
    let n_b = side.iter().filter(|&&s| s).count();
    if n_b < MIN_SIDE || n - n_b < MIN_SIDE {
        return None;
    }
    let mut sil = 0.0;
    for i in 0..n {
        let mean_to = |want: bool| {
            let (sum, cnt) = (0..n)
                .filter(|&j| j != i && side[j] == want)
                .fold((0.0, 0usize), |(s, c), j| (s + dm[i * n + j], c + 1));
            sum / cnt.max(1) as f64
        };
        // a member alone on its side has silhouette 0 (Kaufman and Rousseeuw's convention),
        // so a split that isolates one demonstration rests on how tight the rest is
        let alone = side.iter().filter(|&&s| s == side[i]).count() == 1;
        let (a, b) = (mean_to(side[i]), mean_to(!side[i]));
        let m = a.max(b);
        sil += if m > 0.0 && !alone { (b - a) / m } else { 0.0 };
    }
    Some((side, sil / n as f64, ca, cb))
}

/// Splits every type while its demonstrations fall into clearly separate groups (see the
/// module doc). Returns the new type of every sequence (the types of each given type
/// numbered consecutively, in the order of the given types) and the given type of every new
/// type.
pub fn split_types(
    chains: &[&[SegStats]],
    types: &[usize],
    scale: &[f64],
    stop: &dyn Interrupt,
) -> crate::Result<(Vec<usize>, Vec<usize>)> {
    let n_types = types.iter().copied().max().map_or(0, |m| m + 1);
    // the types are split independently: in parallel, each by the same code (the same
    // result on any number of threads), then numbered in the order of the given types
    let groups =
        crate::batch::par_map(n_types, |t| split_one(chains, types, t, scale, stop), stop)?;
    let mut out = vec![0usize; types.len()];
    let mut parents = Vec::new();
    for (t, done) in groups.into_iter().enumerate() {
        for g in done {
            let id = parents.len();
            parents.push(t);
            for i in g {
                out[i] = id;
            }
        }
    }
    Ok((out, parents))
}

/// The groups type `t` splits into (see [`split_types`]): the sequences of each, groups in
/// a canonical order (by the canonical rank of their first member).
fn split_one(
    chains: &[&[SegStats]],
    types: &[usize],
    t: usize,
    scale: &[f64],
    stop: &dyn Interrupt,
) -> crate::Result<Vec<Vec<usize>>> {
    let members: Vec<usize> = (0..types.len()).filter(|&i| types[i] == t).collect();
    let local: Vec<&[SegStats]> = members.iter().map(|&i| chains[i]).collect();
    let order: Vec<usize> = canonical_chain_order(&local)
        .into_iter()
        .map(|k| members[k])
        .collect();
    let mut rank = vec![0usize; types.len()];
    for (r, &i) in order.iter().enumerate() {
        rank[i] = r;
    }
    let mut done: Vec<Vec<usize>> = Vec::new();
    let mut todo = vec![order];
    while let Some(g) = todo.pop() {
        check(stop)?;
        if g.len() >= MIN_SPLIT {
            // g is in canonical order: an evenly spaced sample of it is canonical too
            let step = g.len().div_ceil(SAMPLE).max(1);
            let sample: Vec<usize> = g.iter().copied().step_by(step).collect();
            let n = sample.len();
            let by_dim: Vec<MeansByDim> =
                sample.iter().map(|&i| MeansByDim::new(chains[i])).collect();
            let at = |k: usize| (chains[sample[k]], &by_dim[k]);
            let mut dm = vec![0.0; n * n];
            for a in 0..n {
                for b in a + 1..n {
                    let v = dist(at(a), at(b), scale);
                    dm[a * n + b] = v;
                    dm[b * n + a] = v;
                }
            }
            if let Some((side, sil, ma, mb)) = two_medoids(&dm, n) {
                if sil >= SILHOUETTE && n >= MIN_SPLIT {
                    let (ra, rb) = (at(ma), at(mb));
                    let mut in_sample = std::collections::BTreeMap::new();
                    for (k, &i) in sample.iter().enumerate() {
                        in_sample.insert(i, side[k]);
                    }
                    let (mut a, mut b) = (Vec::new(), Vec::new());
                    for &i in &g {
                        let to_b = match in_sample.get(&i) {
                            Some(&s) => s,
                            None => {
                                let own = MeansByDim::new(chains[i]);
                                let c = (chains[i], &own);
                                dist(c, rb, scale) < dist(c, ra, scale)
                            }
                        };
                        if to_b {
                            b.push(i);
                        } else {
                            a.push(i);
                        }
                    }
                    todo.push(b);
                    todo.push(a);
                    continue;
                }
            }
        }
        done.push(g);
    }
    // sub-types in a canonical order: by the canonical rank of their first member
    done.sort_by_key(|g| g.iter().map(|&i| rank[i]).min());
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interrupt::Never;
    use crate::rng::SplitMix64;

    fn line(dir: (f64, f64), k: usize, lateral: f64, rng: &mut SplitMix64) -> Vec<SegStats> {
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
    fn a_label_of_two_motions_splits_and_a_fan_does_not() {
        let mut rng = SplitMix64::new(2);
        let mut chains = Vec::new();
        let mut types = Vec::new();
        for i in 0..12 {
            // label 0: right or up; label 1: a continuum of lateral offsets
            let dir = if i % 2 == 0 { (1.0, 0.0) } else { (0.0, 1.0) };
            chains.push(line(dir, 6, 0.0, &mut rng));
            types.push(0);
            chains.push(line((-1.0, 0.0), 6, -1.0 + i as f64 / 5.5, &mut rng));
            types.push(1);
        }
        let c: Vec<&[SegStats]> = chains.iter().map(|v| v.as_slice()).collect();
        let (new, parents) = split_types(&c, &types, &[1.0, 1.0], &Never).unwrap();
        assert_eq!(parents, vec![0, 0, 1]);
        for i in 0..12 {
            assert_eq!(new[2 * i + 1], 2, "the fan stays one type");
            assert_eq!(new[2 * i] == new[0], i % 2 == 0, "right and up apart");
        }
    }

    /// The types are split in parallel: one thread or two give the same types.
    #[test]
    fn splits_are_the_same_on_one_thread_and_on_two() {
        let mut rng = SplitMix64::new(5);
        let mut chains = Vec::new();
        let mut types = Vec::new();
        for i in 0..60 {
            let dir = if i % 2 == 0 { (1.0, 0.0) } else { (0.0, 1.0) };
            chains.push(line(dir, 4 + i % 4, 0.0, &mut rng));
            types.push(i % 5);
        }
        let c: Vec<&[SegStats]> = chains.iter().map(|v| v.as_slice()).collect();
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| split_types(&c, &types, &[1.0, 1.0], &Never).unwrap())
        };
        let one = on(1);
        assert_eq!(
            one.1.len(),
            10,
            "every label of two directions splits in two"
        );
        assert_eq!(one, on(2));
    }

    #[test]
    fn large_types_split_on_a_sample_and_assign_the_rest() {
        let mut rng = SplitMix64::new(4);
        let chains: Vec<Vec<SegStats>> = (0..150)
            .map(|i| {
                line(
                    if i % 3 == 0 { (1.0, 0.0) } else { (0.0, 1.0) },
                    5,
                    0.0,
                    &mut rng,
                )
            })
            .collect();
        let c: Vec<&[SegStats]> = chains.iter().map(|v| v.as_slice()).collect();
        let (new, parents) = split_types(&c, &vec![0; 150], &[1.0, 1.0], &Never).unwrap();
        assert_eq!(parents, vec![0, 0]);
        for i in 0..150 {
            assert_eq!(new[i] == new[0], i % 3 == 0, "sequence {i}");
        }
    }

    #[test]
    fn one_demonstration_apart_splits_off_only_when_the_rest_is_tight() {
        // four demonstrations right and one up: the lone one is its own type (LASA's
        // multi-model shapes, where a sub-motion has one training demonstration)
        let mut rng = SplitMix64::new(6);
        let dirs = [(1.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 0.0)];
        let chains: Vec<Vec<SegStats>> = dirs.iter().map(|&d| line(d, 5, 0.0, &mut rng)).collect();
        let c: Vec<&[SegStats]> = chains.iter().map(|v| v.as_slice()).collect();
        let (new, parents) = split_types(&c, &[0; 5], &[1.0, 1.0], &Never).unwrap();
        assert_eq!(parents, vec![0, 0]);
        assert!((0..5).all(|i| (new[i] == new[2]) == (i == 2)));
        // a spread-out rest: the lone one's silhouette is 0 and the others' do not make up
        // for it, so no split
        let chains: Vec<Vec<SegStats>> = (0..5)
            .map(|i| {
                let dir = if i == 2 { (0.0, 1.0) } else { (1.0, 0.0) };
                line(dir, 5, [-3.0, 3.0, 0.0, -1.0, 1.0][i], &mut rng)
            })
            .collect();
        let c: Vec<&[SegStats]> = chains.iter().map(|v| v.as_slice()).collect();
        let (new, _) = split_types(&c, &[0; 5], &[1.0, 1.0], &Never).unwrap();
        assert_eq!(new, vec![0; 5]);
    }

    #[test]
    fn small_types_stay_whole() {
        let mut rng = SplitMix64::new(3);
        let chains: Vec<Vec<SegStats>> = (0..3)
            .map(|i| {
                line(
                    if i == 0 { (1.0, 0.0) } else { (0.0, 1.0) },
                    5,
                    0.0,
                    &mut rng,
                )
            })
            .collect();
        let c: Vec<&[SegStats]> = chains.iter().map(|v| v.as_slice()).collect();
        let (new, parents) = split_types(&c, &[0, 0, 0], &[1.0, 1.0], &Never).unwrap();
        assert_eq!(new, vec![0, 0, 0]);
        assert_eq!(parents, vec![0]);
    }
}
