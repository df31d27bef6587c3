//! Consolidation: merging model states that ended up closer than `theta` to each other.
//!
//! Merging chains one by one is greedy: whether a state of a new sequence merges depends on
//! what the model looked like when it arrived, so learning the same data in another order or
//! in other chunks can leave two states within `theta` of each other that one pass over the
//! data would have merged. Consolidation merges such pairs afterwards, closest pair first,
//! wherever the model stays acyclic, with the order-independent fusion of the pair (the
//! count-weighted information form). Cost O(N^2 d^2) distances plus O(N E / 64) per merge for
//! the reachability bitsets; candidate pairs wait in a priority queue (closest first) and a
//! pair whose states changed since it was queued is re-measured when it comes up.

use crate::gaussian::Gaussian;
use crate::hmm::{MergeRule, Model};
use std::cmp::{Ordering, Reverse};
use std::collections::{BTreeMap, BinaryHeap};

/// A queued pair: (distance, state a, state b, version of a, version of b).
type Candidate = (Dist, usize, usize, u32, u32);

/// A distance with a total order (no NaN reaches here: NaN distances are infinite).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Dist(f64);
impl Eq for Dist {}
impl PartialOrd for Dist {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Dist {
    fn cmp(&self, o: &Self) -> Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// Reachability in the DAG (self-loops ignored): `reach[i]` has bit j when j is reachable
/// from i by one or more transitions.
fn reachability(model: &Model) -> Vec<Vec<u64>> {
    let n = model.n_states();
    let words = n.div_ceil(64);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(model.rank[i]));
    let mut reach = vec![vec![0u64; words]; n];
    for &i in &order {
        let mut acc = vec![0u64; words];
        for &j in model.trans[i].keys() {
            if j != i {
                acc[j / 64] |= 1 << (j % 64);
                for (a, b) in acc.iter_mut().zip(&reach[j]) {
                    *a |= b;
                }
            }
        }
        reach[i] = acc;
    }
    reach
}

fn bit(v: &[u64], j: usize) -> bool {
    v[j / 64] >> (j % 64) & 1 == 1
}

/// Count-weighted information-form fusion of two states (order independent).
fn fuse(a: &Gaussian, na: usize, b: &Gaussian, nb: usize) -> Option<Gaussian> {
    let (wa, wb) = (na as f64 / (na + nb) as f64, nb as f64 / (na + nb) as f64);
    let prec = a.precision() * wa + b.precision() * wb;
    let cov = prec.clone().cholesky()?.inverse();
    let mean = &cov * (a.precision() * a.mean_vector() * wa + b.precision() * b.mean_vector() * wb);
    Gaussian::new(mean.as_slice().to_vec(), cov, 0.0).ok()
}

/// Merges states closer than `theta` (see the module doc). Returns, for every old state id,
/// its new id; the model is renumbered in rank order. Only single-Gaussian states (fusion and
/// moment rules) are consolidated.
pub fn consolidate(model: &mut Model, theta: f64) -> Vec<usize> {
    consolidate_with(model, theta, &crate::interrupt::Never).unwrap_or_default()
}

/// [`consolidate`], asking `stop` every 64 merges whether to give up (the model is then
/// left half-consolidated: callers work on a copy).
pub fn consolidate_with(
    model: &mut Model,
    theta: f64,
    stop: &dyn crate::interrupt::Interrupt,
) -> crate::Result<Vec<usize>> {
    let n = model.n_states();
    if n < 2 || model.rule == MergeRule::Mixture || !(theta.is_finite() && theta > 0.0) {
        // nothing to merge; still renumber in rank order
        let old = model.retain(&(0..n).collect());
        let mut new_of = vec![0; n];
        for (k, &o) in old.iter().enumerate() {
            new_of[o] = k;
        }
        return Ok(new_of);
    }
    // union-find of merged states; representatives keep the fused parameters
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    // candidate pairs, closest first; `version` marks a state whose parameters changed since
    // a pair was queued, so stale distances are recomputed when popped
    let mut version = vec![0u32; n];
    let mut alive = vec![true; n];
    let mut heap: BinaryHeap<Reverse<Candidate>> = BinaryHeap::new();
    for a in 0..n {
        for b in a + 1..n {
            let d = model.states[a].distance(&model.states[b].components[0].1);
            if d < theta {
                heap.push(Reverse((Dist(d), a, b, 0, 0)));
            }
        }
    }
    let mut reach = reachability(model);
    let mut merges = 0usize;
    while let Some(Reverse((_, a, b, va, vb))) = heap.pop() {
        if !alive[a] || !alive[b] {
            continue;
        }
        if va != version[a] || vb != version[b] {
            let d = model.states[a].distance(&model.states[b].components[0].1);
            if d < theta {
                heap.push(Reverse((Dist(d), a, b, version[a], version[b])));
            }
            continue;
        }
        // merging a and b must not close a cycle: no path of two or more steps between them
        // (a direct edge just becomes the self-loop)
        let direct_ab = model.trans[a].contains_key(&b);
        let direct_ba = model.trans[b].contains_key(&a);
        let long_ab = model.trans[a]
            .keys()
            .any(|&k| k != a && k != b && bit(&reach[k], b));
        let long_ba = model.trans[b]
            .keys()
            .any(|&k| k != b && k != a && bit(&reach[k], a));
        if long_ab || long_ba || (direct_ab && direct_ba) {
            continue;
        }
        let (ga, gb) = (
            &model.states[a].components[0].1,
            &model.states[b].components[0].1,
        );
        let Some(g) = fuse(ga, model.states[a].n, gb, model.states[b].n) else {
            continue;
        };
        // keep the lower-ranked state; move the other's counts and edges onto it
        let (keep, gone) = if model.rank[a] <= model.rank[b] {
            (a, b)
        } else {
            (b, a)
        };
        model.states[keep].components[0].1 = g;
        model.states[keep].n += model.states[gone].n;
        let labels = model.states[gone].labels.clone();
        model.states[keep].labels.extend(labels);
        let out: Vec<(usize, f64)> = model.trans[gone].iter().map(|(j, c)| (*j, *c)).collect();
        model.trans[gone].clear();
        for (j, c) in out {
            let j = if j == gone { keep } else { j };
            *model.trans[keep].entry(j).or_insert(0.0) += c;
        }
        for row in model.trans.iter_mut() {
            if let Some(c) = row.remove(&gone) {
                *row.entry(keep).or_insert(0.0) += c;
            }
        }
        if let Some(c) = model.start.remove(&gone) {
            *model.start.entry(keep).or_insert(0.0) += c;
        }
        parent[gone] = keep;
        alive[gone] = false;
        merges += 1;
        if merges.is_multiple_of(64) {
            crate::interrupt::check(stop)?;
        }
        model.states[gone].n = 0;
        version[keep] += 1;
        relink_ranks(model);
        reach = reachability(model);
        for (c, _) in alive.iter().enumerate().filter(|&(c, &on)| on && c != keep) {
            {
                let d = model.states[keep].distance(&model.states[c].components[0].1);
                if d < theta {
                    let (x, y) = if keep < c { (keep, c) } else { (c, keep) };
                    heap.push(Reverse((Dist(d), x, y, version[x], version[y])));
                }
            }
        }
    }
    // renumber: drop merged-away states
    let keepers: std::collections::BTreeSet<usize> =
        (0..n).filter(|&i| find(&mut parent, i) == i).collect();
    let old = model.retain(&keepers);
    let mut new_of_rep = BTreeMap::new();
    for (k, &o) in old.iter().enumerate() {
        new_of_rep.insert(o, k);
    }
    Ok((0..n)
        .map(|i| {
            let r = find(&mut parent, i);
            new_of_rep[&r]
        })
        .collect())
}

/// Recomputes a topological rank (ties by the old rank).
fn relink_ranks(model: &mut Model) {
    if let Some(order) = model.topological_order(|i| model.rank[i]) {
        for (pos, &i) in order.iter().enumerate() {
            model.rank[i] = pos;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::covering::Chain;
    use nalgebra::DMatrix;

    fn g(m: f64) -> Gaussian {
        Gaussian::new(vec![m], DMatrix::identity(1, 1), 0.0).unwrap()
    }

    fn chain(ms: &[f64]) -> Chain {
        Chain {
            states: ms.iter().map(|&m| g(m)).collect(),
            frames: vec![3; ms.len()],
            starts: (0..ms.len()).map(|i| 3 * i).collect(),
        }
    }

    #[test]
    fn merges_close_states_left_apart_by_the_greedy_pass() {
        let mut m = Model::empty(1, MergeRule::Fusion, 0.0);
        m.merge_chain(&chain(&[0.0, 10.0, 20.0]), 0.01).unwrap();
        m.merge_chain(&chain(&[0.3, 30.0]), 0.01).unwrap(); // 0.3 did not merge at theta 0.01
        assert_eq!(m.n_states(), 5);
        let map = consolidate(&mut m, 0.5);
        assert_eq!(m.n_states(), 4);
        assert_eq!(map[0], map[3], "0 and 0.3 are one state now");
        assert!((m.states[map[0]].components[0].1.mean()[0] - 0.15).abs() < 1e-12);
        for row in m.transition_rows() {
            assert!((row.iter().map(|e| e.1).sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn never_closes_a_cycle() {
        // a -> b -> c with a and c nearly equal: merging them would make a loop
        let mut m = Model::empty(1, MergeRule::Fusion, 0.0);
        m.merge_chain(&chain(&[0.0, 10.0, 0.2]), 0.01).unwrap();
        consolidate(&mut m, 0.5);
        assert_eq!(m.n_states(), 3);
    }
}
