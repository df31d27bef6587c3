//! Batch primitive extraction (thesis Sec. 4.2.4, Fig. 4.3; docs/design.md §2).
//!
//! 1. Repeatedly take the longest state substring common to two or more distinct paths
//!    ([`crate::lcs::longest_common`]), record it, and cut it out of every path piece.
//! 2. The result must be a *partition of the states*: every path a concatenation of whole
//!    primitives, each state in exactly one primitive. The coarsest such partition cuts a
//!    path between u and v unless u is always followed by v and v always preceded by u (and u
//!    never ends, v never starts, a path): its blocks are the unitigs of the path graph.
//! 3. The cuts of step 1 that fall inside a unitig split that unitig everywhere it occurs,
//!    which is how a common substring covering only part of a shorter path is split there
//!    (Fig. 5.7): one-, two- and three-square pushes become nested one-square primitives.
//!
//! Primitives are numbered by first appearance in the lexicographically sorted distinct
//! paths, so the result depends only on the set of paths, not on their order. Cost: one LCS
//! round per extracted substring, each O(n log s) for total path length n.

use crate::lcs::{longest_common, occurrences};
use std::collections::{BTreeMap, BTreeSet};

/// Primitives and the primitive path of every input path.
#[derive(Debug, Clone, PartialEq)]
pub struct Extraction {
    /// State ids of each primitive, in canonical order.
    pub primitives: Vec<Vec<usize>>,
    /// Whether a primitive occurs in two or more distinct paths (the set U of Sec. 4.2).
    pub shared: Vec<bool>,
    /// Primitive indices of each input path (same order as the input).
    pub paths: Vec<Vec<usize>>,
}

const START: usize = usize::MAX;
const END: usize = usize::MAX - 1;

/// Extracts primitives from collapsed state paths (no immediate repeats). Empty paths map
/// to empty primitive paths.
pub fn extract(paths: &[Vec<usize>]) -> Extraction {
    let distinct: Vec<Vec<usize>> = paths
        .iter()
        .filter(|p| !p.is_empty())
        .cloned()
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();

    // Step 1: LCS cuts, as (distinct path, position of the first state after the cut).
    let lcs_cuts = lcs_cuts(&distinct);

    // Step 2: unitig boundaries from successor / predecessor sets.
    let mut succ: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    let mut pred: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    for p in &distinct {
        for (i, &s) in p.iter().enumerate() {
            succ.entry(s)
                .or_default()
                .insert(p.get(i + 1).copied().unwrap_or(END));
            pred.entry(s)
                .or_default()
                .insert(if i == 0 { START } else { p[i - 1] });
        }
    }
    let joined = |u: usize, v: usize| {
        succ.get(&u).is_some_and(|s| s.len() == 1 && s.contains(&v))
            && pred.get(&v).is_some_and(|s| s.len() == 1 && s.contains(&u))
    };

    // Unitigs with the LCS cut offsets that fall inside them.
    let mut unitig_cuts: BTreeMap<Vec<usize>, BTreeSet<usize>> = BTreeMap::new();
    for (pi, p) in distinct.iter().enumerate() {
        let mut start = 0;
        for i in 1..=p.len() {
            if i == p.len() || !joined(p[i - 1], p[i]) {
                let offs = unitig_cuts.entry(p[start..i].to_vec()).or_default();
                for pos in start + 1..i {
                    if lcs_cuts.contains(&(pi, pos)) {
                        offs.insert(pos - start);
                    }
                }
                start = i;
            }
        }
    }
    // Step 3: split unitigs; map each state to (primitive key, is first state).
    let mut block_of: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (u, offs) in &unitig_cuts {
        let mut bounds: Vec<usize> = vec![0];
        bounds.extend(offs.iter().copied());
        bounds.push(u.len());
        for w in bounds.windows(2) {
            let block = u[w[0]..w[1]].to_vec();
            for &s in &block {
                block_of.insert(s, block.clone());
            }
        }
    }

    // Canonical numbering by first appearance over the sorted distinct paths.
    let mut index: BTreeMap<Vec<usize>, usize> = BTreeMap::new();
    let mut primitives: Vec<Vec<usize>> = Vec::new();
    let split =
        |p: &[usize], index: &mut BTreeMap<Vec<usize>, usize>, prims: &mut Vec<Vec<usize>>| {
            let mut out = Vec::new();
            let mut i = 0;
            while i < p.len() {
                let block = block_of.get(&p[i]).cloned().unwrap_or_else(|| vec![p[i]]);
                let id = *index.entry(block.clone()).or_insert_with(|| {
                    prims.push(block.clone());
                    prims.len() - 1
                });
                out.push(id);
                i += block.len().max(1);
            }
            out
        };
    let distinct_split: Vec<Vec<usize>> = distinct
        .iter()
        .map(|p| split(p, &mut index, &mut primitives))
        .collect();
    let mut n_paths = vec![0usize; primitives.len()];
    for dp in &distinct_split {
        for &id in dp.iter().collect::<BTreeSet<_>>() {
            n_paths[id] += 1;
        }
    }
    let lookup: BTreeMap<&Vec<usize>, &Vec<usize>> =
        distinct.iter().zip(distinct_split.iter()).collect();
    let out_paths = paths
        .iter()
        .map(|p| lookup.get(p).map(|v| (*v).clone()).unwrap_or_default())
        .collect();
    Extraction {
        shared: n_paths.iter().map(|&n| n >= 2).collect(),
        primitives,
        paths: out_paths,
    }
}

/// Step 1 of [`extract`]: the boundaries of the repeatedly extracted longest common
/// substrings, as (path index, position).
fn lcs_cuts(distinct: &[Vec<usize>]) -> BTreeSet<(usize, usize)> {
    let mut cuts = BTreeSet::new();
    // pieces: (owner path, offset of the piece in the path, symbols)
    let mut pieces: Vec<(usize, usize, Vec<u32>)> = distinct
        .iter()
        .enumerate()
        .map(|(i, p)| (i, 0, p.iter().map(|&s| s as u32).collect()))
        .collect();
    loop {
        let refs: Vec<&[u32]> = pieces.iter().map(|p| p.2.as_slice()).collect();
        let owners: Vec<usize> = pieces.iter().map(|p| p.0).collect();
        let Some(common) = longest_common(&refs, &owners) else {
            break;
        };
        let mut next = Vec::new();
        for (owner, off, sym) in pieces {
            let occ = occurrences(&sym, &common);
            let mut last = 0;
            for o in occ {
                cuts.insert((owner, off + o));
                cuts.insert((owner, off + o + common.len()));
                if o > last {
                    next.push((owner, off + last, sym[last..o].to_vec()));
                }
                last = o + common.len();
            }
            if last < sym.len() {
                next.push((owner, off + last, sym[last..].to_vec()));
            }
        }
        pieces = next;
    }
    cuts
}

/// The thesis's own extraction (Sec. 4.2.4, Alg. 4.2.1) without forcing a partition: the
/// longest substring common to paths of two or more owners is cut out of every path piece
/// and kept as a shared primitive, again and again until no piece shares anything with a
/// piece of another owner; the pieces left are the unique primitives. `owners[i]` is the
/// owner of `paths[i]` (its action type; pass the path index to mean "distinct paths"), and
/// a path several owners share belongs to the lowest. A state may then lie in several
/// primitives: on `[1,2,3]`, `[1,2,4]`, `[5,2,3]` (three owners) the primitives are `[1,2]` and `[3]`
/// (shared), `[4]` and `[5,2]` (unique). Numbered like [`extract`], by first appearance in the
/// sorted distinct paths. Cost: one LCS round per extracted substring.
pub fn extract_lcs(paths: &[Vec<usize>], owners: &[usize]) -> Extraction {
    let mut owner_of: BTreeMap<Vec<usize>, usize> = BTreeMap::new();
    for (i, p) in paths.iter().enumerate() {
        if p.is_empty() {
            continue;
        }
        let o = owners.get(i).copied().unwrap_or(i);
        let e = owner_of.entry(p.clone()).or_insert(o);
        *e = (*e).min(o);
    }
    let distinct: Vec<Vec<usize>> = owner_of.keys().cloned().collect();
    // pieces: (distinct path, offset, symbols); found: (distinct path, offset, substring)
    let mut pieces: Vec<(usize, usize, Vec<u32>)> = distinct
        .iter()
        .enumerate()
        .map(|(i, p)| (i, 0, p.iter().map(|&s| s as u32).collect()))
        .collect();
    let mut found: Vec<(usize, usize, Vec<usize>)> = Vec::new();
    loop {
        let refs: Vec<&[u32]> = pieces.iter().map(|p| p.2.as_slice()).collect();
        let piece_owners: Vec<usize> = pieces.iter().map(|p| owner_of[&distinct[p.0]]).collect();
        let Some(common) = longest_common(&refs, &piece_owners) else {
            break;
        };
        let states: Vec<usize> = common.iter().map(|&s| s as usize).collect();
        let mut next = Vec::new();
        for (path, off, sym) in pieces {
            let mut last = 0;
            for o in occurrences(&sym, &common) {
                found.push((path, off + o, states.clone()));
                if o > last {
                    next.push((path, off + last, sym[last..o].to_vec()));
                }
                last = o + common.len();
            }
            if last < sym.len() {
                next.push((path, off + last, sym[last..].to_vec()));
            }
        }
        pieces = next;
    }
    for (path, off, sym) in pieces {
        found.push((path, off, sym.iter().map(|&s| s as usize).collect()));
    }
    found.sort();
    let mut index: BTreeMap<Vec<usize>, usize> = BTreeMap::new();
    let mut primitives: Vec<Vec<usize>> = Vec::new();
    let mut split: Vec<Vec<usize>> = vec![Vec::new(); distinct.len()];
    let mut owners_of: Vec<BTreeSet<usize>> = Vec::new();
    for (path, _, states) in found {
        let id = *index.entry(states.clone()).or_insert_with(|| {
            primitives.push(states);
            owners_of.push(BTreeSet::new());
            primitives.len() - 1
        });
        owners_of[id].insert(owner_of[&distinct[path]]);
        split[path].push(id);
    }
    let lookup: BTreeMap<&Vec<usize>, &Vec<usize>> = distinct.iter().zip(split.iter()).collect();
    Extraction {
        shared: owners_of.iter().map(|o| o.len() >= 2).collect(),
        primitives,
        paths: paths
            .iter()
            .map(|p| lookup.get(p).map(|v| (*v).clone()).unwrap_or_default())
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn names(e: &Extraction, i: usize) -> Vec<Vec<usize>> {
        e.paths[i]
            .iter()
            .map(|&p| e.primitives[p].clone())
            .collect()
    }

    #[test]
    fn lcs_extraction_gives_the_thesis_worked_example() {
        let paths = vec![vec![1, 2, 3], vec![1, 2, 4], vec![5, 2, 3]];
        let e = extract_lcs(&paths, &[0, 1, 2]);
        assert_eq!(names(&e, 0), vec![vec![1, 2], vec![3]]);
        assert_eq!(names(&e, 1), vec![vec![1, 2], vec![4]]);
        assert_eq!(names(&e, 2), vec![vec![5, 2], vec![3]]);
        let shared: BTreeSet<Vec<usize>> = e
            .primitives
            .iter()
            .zip(&e.shared)
            .filter(|(_, s)| **s)
            .map(|(p, _)| p.clone())
            .collect();
        assert_eq!(shared, BTreeSet::from([vec![1, 2], vec![3]]));
        // the partition cuts at every branch instead
        assert_eq!(extract(&paths).primitives.len(), 5);
        // within one owner nothing is shared: each distinct path is one unique primitive
        let one = extract_lcs(&paths, &[0, 0, 0]);
        assert_eq!(one.primitives.len(), 3);
        assert!(one.shared.iter().all(|s| !s));
        // the two curves: the common start is shared, the ends are unique
        let c = extract_lcs(&[vec![0, 1, 2, 3, 4], vec![0, 1, 2, 7, 8]], &[0, 1]);
        assert_eq!(c.primitives, vec![vec![0, 1, 2], vec![3, 4], vec![7, 8]]);
        assert_eq!(c.shared, vec![true, false, false]);
    }

    proptest! {
        #[test]
        fn lcs_pieces_concatenate_to_each_path(
            paths in proptest::collection::vec(proptest::collection::vec(0usize..6, 1..8), 1..6),
            owners in proptest::collection::vec(0usize..3, 6),
        ) {
            let e = extract_lcs(&paths, &owners);
            for (i, p) in paths.iter().enumerate() {
                let joined: Vec<usize> = e.paths[i].iter().flat_map(|&k| e.primitives[k].clone()).collect();
                prop_assert_eq!(&joined, p);
            }
            let mut order: Vec<Vec<usize>> = paths.clone();
            order.reverse();
            let mut rev_owners: Vec<usize> = owners[..paths.len()].to_vec();
            rev_owners.reverse();
            prop_assert_eq!(extract_lcs(&order, &rev_owners).primitives, e.primitives);
        }
    }

    #[test]
    fn two_curves_give_three_primitives() {
        let e = extract(&[vec![0, 1, 2, 3, 4, 5, 6, 7], vec![0, 1, 2, 3, 8, 9, 10]]);
        assert_eq!(e.primitives.len(), 3);
        assert_eq!(names(&e, 0), vec![vec![0, 1, 2, 3], vec![4, 5, 6, 7]]);
        assert_eq!(names(&e, 1), vec![vec![0, 1, 2, 3], vec![8, 9, 10]]);
        assert_eq!(e.shared, vec![true, false, false]);
    }

    #[test]
    fn nested_pushes_are_one_square_primitives() {
        let one = vec![0, 1, 2];
        let two = vec![0, 1, 2, 3, 4, 5];
        let three = vec![0, 1, 2, 3, 4, 5, 6, 7, 8];
        let e = extract(&[three, one, two]);
        assert_eq!(e.paths[1], vec![0]);
        assert_eq!(e.paths[2], vec![0, 1]);
        assert_eq!(e.paths[0], vec![0, 1, 2]);
        assert_eq!(
            e.primitives,
            vec![vec![0, 1, 2], vec![3, 4, 5], vec![6, 7, 8]]
        );
    }

    #[test]
    fn worked_example_of_the_design() {
        // class 1 = P1 P2 P5, class 2 = P1 P2 P3, class 3 = P1 P4 P5 P6 (states 10x)
        let p = |v: &[usize]| {
            v.iter()
                .flat_map(|&k| [10 * k, 10 * k + 1])
                .collect::<Vec<_>>()
        };
        let e = extract(&[p(&[1, 2, 5]), p(&[1, 2, 3]), p(&[1, 4, 5, 6])]);
        assert_eq!(e.primitives.len(), 6);
    }

    #[test]
    fn identical_paths_are_one_primitive() {
        let e = extract(&[vec![3, 4, 5], vec![3, 4, 5]]);
        assert_eq!(e.primitives, vec![vec![3, 4, 5]]);
        assert_eq!(e.paths, vec![vec![0], vec![0]]);
    }

    proptest! {
        /// Partition: each path is the concatenation of its primitives, each state lies in
        /// exactly one primitive, and the result does not depend on the order of the paths.
        #[test]
        fn is_an_order_independent_partition(
            raw in prop::collection::vec(prop::collection::vec(0usize..7, 1..8), 1..6),
            rot in 0usize..6,
        ) {
            let paths: Vec<Vec<usize>> = raw.iter().map(|p| crate::decode::collapse(p)).collect();
            let e = extract(&paths);
            for (i, p) in paths.iter().enumerate() {
                let cat: Vec<usize> = e.paths[i].iter().flat_map(|&k| e.primitives[k].clone()).collect();
                prop_assert_eq!(&cat, p);
            }
            let mut owner: BTreeMap<usize, usize> = BTreeMap::new();
            for (k, prim) in e.primitives.iter().enumerate() {
                for s in prim {
                    if let Some(prev) = owner.insert(*s, k) {
                        prop_assert_eq!(prev, k, "state {} in two primitives", s);
                    }
                }
            }
            let mut rotated = paths.clone();
            let n = rotated.len();
            rotated.rotate_left(rot % n);
            let e2 = extract(&rotated);
            prop_assert_eq!(&e2.primitives, &e.primitives);
        }
    }
}
