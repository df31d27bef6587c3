//! The decoding graph every decoder relaxes over: nodes that emit through a column of an
//! emission table, predecessor lists in tie order, and at most one silent node.

use crate::error::{PrimError, Result};

/// A node without a column, scored after the emitting nodes of each frame as
/// `max over preds (score[i] + w) + bias` and entered by its successors at the next frame.
/// The looped trie of the stream uses one: an action ends in an accepting node, and the
/// next one starts at a root.
#[derive(Debug, Clone)]
pub(crate) struct Silent {
    /// (emitting node, ln weight) in tie order.
    pub(crate) preds: Vec<(u32, f64)>,
    /// Added after the maximum (kept apart so that the arithmetic is `(v + w) + bias`).
    pub(crate) bias: f64,
}

/// A sparse decoding graph in compressed rows. Node `j` of `n` emits column `col[j]`; its
/// candidates at frame f > 0 are `score[i] + lp` for its predecessors i in `preds(j)` order,
/// where `i == n` names the silent node. Cost of one frame: O(n + E).
#[derive(Debug, Clone)]
pub(crate) struct Graph {
    /// ln weight of occupying each node at frame 0 (-inf: cannot start there).
    pub(crate) start: Vec<f64>,
    /// ln weight of ending in each node (-inf: cannot end there; `None`: 0 for every node).
    pub(crate) end: Option<Vec<f64>>,
    pub(crate) col: Vec<u32>,
    off: Vec<u32>,
    src: Vec<u32>,
    lp: Vec<f64>,
    /// Successors of every source (the nodes, then the silent node): (node, ln weight, rank
    /// of the edge in the node's predecessor list).
    soff: Vec<u32>,
    succ: Vec<(u32, f64, u16)>,
    pub(crate) silent: Option<Silent>,
    /// Every node's first two predecessors as flat pairs (the dense kernel's layout).
    pub(crate) pairs: Pairs,
}

/// The first two predecessors of every node as flat arrays the dense kernel reads without
/// indirection: node j's candidates are `score[a[j]] + wa[j]` and then `score[b[j]] +
/// wb[j]`. A missing one is node j itself with weight -inf, which never wins (the kernel's
/// comparisons are strict), so the choices are those of the lists; the nodes with more
/// predecessors are listed in `wide`.
#[derive(Debug, Clone)]
pub(crate) struct Pairs {
    pub(crate) a: Vec<u32>,
    pub(crate) wa: Vec<f64>,
    pub(crate) b: Vec<u32>,
    pub(crate) wb: Vec<f64>,
    /// Every node's first candidate is itself (a trie: staying comes first).
    pub(crate) stay_first: bool,
    /// Node j emits column j.
    pub(crate) own_column: bool,
    /// The nodes with more than two predecessors.
    pub(crate) wide: Vec<u32>,
    /// The nodes in order as stretches the dense kernel treats alike, none across a
    /// multiple of 64 (a word of back-pointer bits).
    pub(crate) stretches: Vec<Stretch>,
    /// When the dense kernel sweeps instead (see [`Sweep`]).
    pub(crate) sweep: Option<Sweep>,
}

/// The dense kernel's sweep of a graph: each word's nodes (64, node 0 aside) as one run,
/// then the nodes outside runs patched. Used when every node emits its own column, all
/// runs order their candidates alike, and runs hold at least half of the nodes (each
/// patched node is computed twice). The sweep computes a patched node from the wrong
/// candidates, and the patch then overwrites its value, its bit and its sink's choice, so
/// the results are those of the stretches (nodes with more than two predecessors are
/// patched too, and then decided again over their whole list, as after the stretches).
#[derive(Debug, Clone)]
pub(crate) struct Sweep {
    /// The runs' candidate order (staying first, else coming from j - 1 first).
    pub(crate) stay_first: bool,
    /// The nodes outside runs, in increasing order, with their two candidates (the flat
    /// pairs' `a`, `wa`, `b`, `wb`) side by side: one record read per patched node.
    pub(crate) patch: Vec<Patched>,
    /// Per word k (nodes 64 k .. 64 k + 64): the end of its nodes in `patch` (they start
    /// where the word before ends) and their bits, so that the kernel overwrites a word's
    /// patched bits in one step.
    pub(crate) words: Vec<(u32, u64)>,
}

/// A node the [`Sweep`] patches: node `j`'s candidates are `score[s0] + w0`, then
/// `score[s1] + w1`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Patched {
    pub(crate) j: u32,
    pub(crate) s0: u32,
    pub(crate) s1: u32,
    pub(crate) w0: f64,
    pub(crate) w1: f64,
}

/// The [`Sweep`] of a graph's stretches, when it applies (`a`, `wa`, `b`, `wb`: the flat
/// pairs of [`Pairs`]).
fn sweep_of(
    stretches: &[Stretch],
    (a, wa, b, wb): (&[u32], &[f64], &[u32], &[f64]),
    own_column: bool,
) -> Option<Sweep> {
    let n = a.len();
    if !own_column {
        return None;
    }
    let mut order = None;
    let mut in_runs = 0;
    let mut patch = Vec::new();
    for st in stretches {
        match *st {
            Stretch::Run {
                lo, hi, stay_first, ..
            } => {
                if *order.get_or_insert(stay_first) != stay_first {
                    return None;
                }
                in_runs += (hi - lo) as usize;
            }
            Stretch::Pairs { lo, hi } => patch.extend((lo..hi).map(|j| {
                let k = j as usize;
                Patched {
                    j,
                    s0: a[k],
                    s1: b[k],
                    w0: wa[k],
                    w1: wb[k],
                }
            })),
        }
    }
    let stay_first = order?;
    let words = (0..n.div_ceil(64))
        .map(|k| {
            let end = patch.partition_point(|p| (p.j as usize) < 64 * k + 64);
            let bits = patch
                .iter()
                .filter(|p| p.j as usize / 64 == k)
                .fold(0u64, |bits, p| bits | 1 << (p.j % 64));
            (end as u32, bits)
        })
        .collect();
    (2 * in_runs >= n).then_some(Sweep {
        stay_first,
        patch,
        words,
    })
}

/// Nodes `lo..hi` of the dense kernel: a run or any pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stretch {
    /// Every node j stays or comes from node j - 1, and emits column `col0 + (j - lo)`: the
    /// layout of a trie's paths (each path's new nodes are numbered in order) and of a
    /// chain's states, which the kernel reads as contiguous slices. `stay_first`: staying
    /// is the first candidate (else coming from j - 1 is).
    Run {
        lo: u32,
        hi: u32,
        col0: u32,
        stay_first: bool,
    },
    /// Nodes read through the flat pairs.
    Pairs { lo: u32, hi: u32 },
}

/// Runs shorter than this are read as pairs (a run's loop pays off from a few vectors on).
const MIN_RUN: usize = 8;

/// The stretches of nodes `0..n`: maximal runs (see [`Stretch::Run`]) of at least
/// [`MIN_RUN`] nodes, the rest as pairs, all cut at multiples of 64.
fn stretches(preds: &[Vec<(usize, f64)>], col: &[u32]) -> Vec<Stretch> {
    let n = preds.len();
    // the order of a node's two candidates: 1 staying first, 2 coming first, 0 not a run
    let kind = |j: usize| -> u8 {
        if j == 0 || preds[j].len() != 2 || col[j] != col[j - 1].wrapping_add(1) {
            return 0;
        }
        match (preds[j][0].0, preds[j][1].0) {
            (a, b) if a == j && b == j - 1 => 1,
            (a, b) if a == j - 1 && b == j => 2,
            _ => 0,
        }
    };
    let mut out = Vec::new();
    let mut push = |lo: usize, hi: usize, run: u8| {
        let mut a = lo;
        while a < hi {
            let b = hi.min((a / 64 + 1) * 64);
            out.push(if run > 0 {
                Stretch::Run {
                    lo: a as u32,
                    hi: b as u32,
                    col0: col[a],
                    stay_first: run == 1,
                }
            } else {
                Stretch::Pairs {
                    lo: a as u32,
                    hi: b as u32,
                }
            });
            a = b;
        }
    };
    let (mut pairs_from, mut j) = (0, 0);
    while j < n {
        let k = kind(j);
        if k == 0 {
            j += 1;
            continue;
        }
        let lo = j;
        while j < n && kind(j) == k {
            j += 1;
        }
        if j - lo >= MIN_RUN {
            push(pairs_from, lo, 0);
            push(lo, j, k);
            pairs_from = j;
        }
    }
    push(pairs_from, n, 0);
    out
}

impl Pairs {
    fn new(preds: &[Vec<(usize, f64)>], col: &[u32]) -> Self {
        let pad = |j: usize, k: usize| {
            preds[j]
                .get(k)
                .map_or((j as u32, f64::NEG_INFINITY), |&(i, w)| (i as u32, w))
        };
        let (a, wa): (Vec<u32>, Vec<f64>) = (0..preds.len()).map(|j| pad(j, 0)).unzip();
        let (b, wb): (Vec<u32>, Vec<f64>) = (0..preds.len()).map(|j| pad(j, 1)).unzip();
        let stay_first = a.iter().enumerate().all(|(j, &i)| i as usize == j);
        let own_column = col.iter().enumerate().all(|(j, &c)| c as usize == j);
        let wide: Vec<u32> = (0..preds.len() as u32)
            .filter(|&j| preds[j as usize].len() > 2)
            .collect();
        let stretches = stretches(preds, col);
        let sweep = sweep_of(&stretches, (&a, &wa, &b, &wb), own_column);
        Pairs {
            a,
            wa,
            b,
            wb,
            stay_first,
            own_column,
            wide,
            stretches,
            sweep,
        }
    }
}

impl Graph {
    /// Builds the graph. `preds[j]` lists (i, ln p_ij) in tie order (`i == preds.len()`
    /// names `silent`); `col[j]` is node j's emission column.
    pub(crate) fn new(
        start: Vec<f64>,
        preds: &[Vec<(usize, f64)>],
        col: Vec<u32>,
        end: Option<Vec<f64>>,
        silent: Option<Silent>,
    ) -> Result<Self> {
        let n = preds.len();
        let sources = n + usize::from(silent.is_some());
        if start.len() != n || col.len() != n || end.as_ref().is_some_and(|e| e.len() != n) {
            return Err(PrimError::Internal(format!(
                "decoding graph of {n} nodes with {} starts, {} columns",
                start.len(),
                col.len()
            )));
        }
        let max_in = preds.iter().map(Vec::len).max().unwrap_or(0);
        if max_in > u16::MAX as usize {
            return Err(PrimError::ResourceLimit(format!(
                "a state has {max_in} predecessors; the decoder handles at most {}",
                u16::MAX
            )));
        }
        let mut off = Vec::with_capacity(n + 1);
        let (mut src, mut lp) = (Vec::new(), Vec::new());
        let mut out_deg = vec![0u32; sources];
        off.push(0u32);
        for p in preds {
            for &(i, w) in p {
                if i >= sources {
                    return Err(PrimError::Internal(format!(
                        "decoding graph edge from node {i} of {sources}"
                    )));
                }
                src.push(i as u32);
                lp.push(w);
                out_deg[i] += 1;
            }
            off.push(src.len() as u32);
        }
        let mut soff = Vec::with_capacity(sources + 1);
        soff.push(0u32);
        for d in &out_deg {
            soff.push(soff.last().copied().unwrap_or(0) + d);
        }
        let mut fill: Vec<u32> = soff[..sources].to_vec();
        let mut succ = vec![(0u32, 0.0f64, 0u16); src.len()];
        for (j, p) in preds.iter().enumerate() {
            for (rank, &(i, w)) in p.iter().enumerate() {
                succ[fill[i] as usize] = (j as u32, w, rank as u16);
                fill[i] += 1;
            }
        }
        let pairs = Pairs::new(preds, &col);
        Ok(Graph {
            start,
            end,
            col,
            off,
            src,
            lp,
            soff,
            succ,
            silent,
            pairs,
        })
    }

    /// Number of emitting nodes.
    pub(crate) fn n(&self) -> usize {
        self.start.len()
    }

    /// The predecessor of `j` at `rank` in its list.
    pub(crate) fn pred(&self, j: usize, rank: u16) -> Option<usize> {
        let k = self.off[j] as usize + rank as usize;
        (k < self.off[j + 1] as usize).then(|| self.src[k] as usize)
    }

    /// `j`'s predecessor list as (sources, ln weights).
    #[inline]
    pub(crate) fn preds(&self, j: usize) -> (&[u32], &[f64]) {
        let (lo, hi) = (self.off[j] as usize, self.off[j + 1] as usize);
        (&self.src[lo..hi], &self.lp[lo..hi])
    }

    /// Successors of source `i` (`i == n`: the silent node) as (node, ln weight, rank).
    #[inline]
    pub(crate) fn succ(&self, i: usize) -> &[(u32, f64, u16)] {
        &self.succ[self.soff[i] as usize..self.soff[i + 1] as usize]
    }

    /// ln weight of ending in `j`.
    #[inline]
    pub(crate) fn end_weight(&self, j: usize) -> f64 {
        self.end.as_ref().map_or(0.0, |e| e[j])
    }

    /// The node where the best path ends among `scores` (node, ln score), by score + end
    /// weight, the earlier node on ties; its score without the end weight. `None` when no
    /// node can end with a finite score.
    pub(crate) fn best_end(
        &self,
        scores: impl Iterator<Item = (usize, f64)>,
    ) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64, f64)> = None;
        for (j, v) in scores {
            let key = v + self.end_weight(j);
            if key == f64::NEG_INFINITY {
                continue;
            }
            if best.is_none_or(|b| key > b.2) {
                best = Some((j, v, key));
            }
        }
        let (j, v, key) = best?;
        (key.is_finite() && v.is_finite()).then_some((j, v))
    }

    /// Scores the silent node from this frame's scores: (score, the predecessor chosen, or
    /// `u32::MAX` when none has a finite score).
    pub(crate) fn silent_score(&self, score: &[f64]) -> (f64, u32) {
        let Some(s) = &self.silent else {
            return (f64::NEG_INFINITY, u32::MAX);
        };
        let mut best = f64::NEG_INFINITY;
        let mut arg = u32::MAX;
        for &(i, w) in &s.preds {
            let v = score[i as usize] + w;
            if v > best {
                best = v;
                arg = i;
            }
        }
        (best + s.bias, arg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn successor_ranks_are_positions_in_the_predecessor_lists() {
        // 0 -> 0, 0 -> 1, 1 -> 1, silent (2) -> 0
        let preds = vec![vec![(0, -0.1), (2, -0.5)], vec![(1, -0.2), (0, -0.3)]];
        let silent = Silent {
            preds: vec![(1, 0.0)],
            bias: -1.0,
        };
        let g = Graph::new(
            vec![0.0, f64::NEG_INFINITY],
            &preds,
            vec![0, 1],
            None,
            Some(silent),
        )
        .unwrap();
        assert_eq!(g.succ(0), &[(0, -0.1, 0), (1, -0.3, 1)]);
        assert_eq!(g.succ(1), &[(1, -0.2, 0)]);
        assert_eq!(g.succ(2), &[(0, -0.5, 1)]);
        assert_eq!(g.pred(1, 1), Some(0));
        assert_eq!(g.pred(1, 2), None);
        assert!(g.pairs.wide.is_empty(), "two predecessors at most");
        assert_eq!(g.silent_score(&[0.0, -2.0]), (-3.0, 1));
    }

    #[test]
    fn the_earliest_of_equal_ends_wins_and_end_weights_count() {
        let preds = vec![vec![], vec![], vec![]];
        let end = Some(vec![f64::NEG_INFINITY, -1.0, 0.0]);
        let g = Graph::new(vec![0.0; 3], &preds, vec![0; 3], end, None).unwrap();
        let scores = [5.0, -1.0, -2.0];
        // node 0 cannot end; nodes 1 and 2 tie at -2 with their weights: the earlier wins
        assert_eq!(
            g.best_end(scores.iter().copied().enumerate()),
            Some((1, -1.0))
        );
    }
}
