//! The one relaxation of every decoder, in two forms over a [`Graph`]:
//!
//! - [`pull`]: every node takes the best of its candidates (dense; exact decoding);
//! - [`Frontier`]: the live nodes push their candidates to their successors (sparse; beams).
//!
//! Both follow the tie rule of the module ([`super`]): among equal candidates the one
//! earlier in the node's predecessor list wins.

use super::graph::Graph;

/// Receives the choices of one [`pull`] step.
pub(crate) trait Sink {
    /// Node `j` took its candidate of `rank` in its predecessor list, from source `src`.
    #[inline]
    fn choose(&mut self, _j: usize, _rank: u16, _src: u32) {}
    /// Node `j` took its second candidate (from `s1`) when `later`, else its first (from
    /// `s0`): the pair loop's form of [`Sink::choose`], for sinks that can select without
    /// a branch (which candidate wins is data dependent, and a mispredicted branch costs
    /// more than the rest of a node's work).
    #[inline]
    fn choose_pair(&mut self, j: usize, later: bool, s0: u32, s1: u32) {
        self.choose(j, u16::from(later), if later { s1 } else { s0 });
    }
    /// Nodes `lo..lo + m` of a run ([`super::graph::Stretch::Run`]): node `lo + i` took
    /// its second candidate when bit i of `later` is set (coming from j - 1 when
    /// `stay_first`, else staying). The run's form of [`Sink::choose_pair`].
    #[inline]
    fn run(&mut self, lo: usize, m: usize, stay_first: bool, later: u64) {
        for i in 0..m {
            let (j, l) = (lo + i, later >> i & 1 == 1);
            let (stay, from) = (j as u32, (j - 1) as u32);
            if stay_first {
                self.choose_pair(j, l, stay, from);
            } else {
                self.choose_pair(j, l, from, stay);
            }
        }
    }
    /// A label per node that each node's choice selects from its source (the stream's
    /// ancestor at the mark), as (this frame's, the next frame's), when the sink keeps
    /// them: a run then selects them in its own loop, by the mask of its comparisons, and
    /// [`Sink::run`] is not called (the other nodes still go through
    /// [`Sink::choose_pair`]).
    #[inline]
    fn labels(&mut self) -> Option<(&[u32], &mut [u32])> {
        None
    }
    /// Nodes `64 k .. 64 k + 64`: bit i is set when node `64 k + i` took a candidate other
    /// than its first (the whole choice when no node has more than two).
    #[inline]
    fn word(&mut self, _k: usize, _bits: u64) {}
}

/// Keeps nothing (a forward pass that only needs the scores).
pub(crate) struct NoBack;
impl Sink for NoBack {}

/// One rank per node (any in-degree).
pub(crate) struct Ranks<'a>(pub(crate) &'a mut [u16]);
impl Sink for Ranks<'_> {
    #[inline]
    fn choose(&mut self, j: usize, rank: u16, _src: u32) {
        self.0[j] = rank;
    }
}

/// One bit per node (in-degree at most two).
pub(crate) struct Bits<'a>(pub(crate) &'a mut [u64]);
impl Sink for Bits<'_> {
    #[inline]
    fn word(&mut self, k: usize, bits: u64) {
        self.0[k] = bits;
    }
}

/// One frame of the dense relaxation: `next[j]` = the best candidate of node j (its
/// predecessors' `score` plus the edge weights) plus `row[col[j]]`. `score` holds the
/// previous frame's scores (and at index n the silent node's, when the graph has one).
/// O(n + E). [`pull_best`] also returns the best `next` (exact decoding does not need it,
/// so it does not pay for the pass).
///
/// On x86-64 CPUs with AVX2 the same code runs compiled for AVX2, the runs' loops written
/// in AVX2 intrinsics (4 nodes per vector, their choices one movemask); adds, compares and
/// selects only, so the same bits on every CPU.
#[inline]
pub(crate) fn pull<S: Sink>(g: &Graph, score: &[f64], row: &[f64], next: &mut [f64], sink: &mut S) {
    dispatch::<S, false>(g, score, row, next, sink);
}

/// [`pull`], returning the best `next` ([`best_of`]).
#[inline]
pub(crate) fn pull_best<S: Sink>(
    g: &Graph,
    score: &[f64],
    row: &[f64],
    next: &mut [f64],
    sink: &mut S,
) -> f64 {
    dispatch::<S, true>(g, score, row, next, sink)
}

/// [`pull_impl`] compiled for AVX2 where the CPU has it; with `BEST`, then the best `next`
/// (else -inf).
#[inline]
fn dispatch<S: Sink, const BEST: bool>(
    g: &Graph,
    score: &[f64],
    row: &[f64],
    next: &mut [f64],
    sink: &mut S,
) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the running CPU supports AVX2 (checked just above).
            return unsafe { pull_avx2::<S, BEST>(g, score, row, next, sink) };
        }
    }
    pull_impl::<S, BEST, false>(g, score, row, next, sink)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn pull_avx2<S: Sink, const BEST: bool>(
    g: &Graph,
    score: &[f64],
    row: &[f64],
    next: &mut [f64],
    sink: &mut S,
) -> f64 {
    pull_impl::<S, BEST, true>(g, score, row, next, sink)
}

/// `AVX2`: compiled in [`pull_avx2`] (the runs' loop in AVX2 intrinsics).
#[inline(always)]
fn pull_impl<S: Sink, const BEST: bool, const AVX2: bool>(
    g: &Graph,
    score: &[f64],
    row: &[f64],
    next: &mut [f64],
    sink: &mut S,
) -> f64 {
    let p = &g.pairs;
    match (p.stay_first, p.own_column) {
        (true, true) => pull_pairs::<S, true, true, AVX2>(g, p, score, row, next, sink),
        (true, false) => pull_pairs::<S, true, false, AVX2>(g, p, score, row, next, sink),
        (false, true) => pull_pairs::<S, false, true, AVX2>(g, p, score, row, next, sink),
        (false, false) => pull_pairs::<S, false, false, AVX2>(g, p, score, row, next, sink),
    }
    // nodes with more than two predecessors: the pair loop saw their first two; decide them
    // again over the whole list. Graphs with such nodes keep ranks, never bits, so `word`
    // was unused.
    for &j in &p.wide {
        let j = j as usize;
        let (src, lp) = g.preds(j);
        let mut best = f64::NEG_INFINITY;
        let mut rank = 0u16;
        let mut from = j as u32;
        for (r, (&i, &w)) in src.iter().zip(lp).enumerate() {
            let v = score[i as usize] + w;
            if v > best {
                best = v;
                rank = r as u16;
                from = i;
            }
        }
        sink.choose(j, rank, from);
        next[j] = best + row[g.col[j] as usize];
    }
    if BEST {
        best_of(&next[..g.n()])
    } else {
        f64::NEG_INFINITY
    }
}

/// The pair loop of [`pull`]: every node's first two candidates (all of them on chains and
/// tries, the hot loop of exact decoding), stretch by stretch. A run (a trie path's nodes)
/// reads contiguous slices ([`run_choices`]); other nodes read the flat pairs.
/// `STAY_FIRST`: every node's first candidate is itself, read from `score[j]` directly;
/// `OWN_COLUMN`: node j emits `row[j]`. The choices of a word's 64 nodes are gathered as
/// its bits (a run's as one word from [`run_choices`]).
#[inline(always)]
fn pull_pairs<S: Sink, const STAY_FIRST: bool, const OWN_COLUMN: bool, const AVX2: bool>(
    g: &Graph,
    p: &super::graph::Pairs,
    score: &[f64],
    row: &[f64],
    next: &mut [f64],
    sink: &mut S,
) {
    use super::graph::Stretch;
    let n = g.n();
    let (a, wa, b, wb, col) = (&p.a[..n], &p.wa[..n], &p.b[..n], &p.wb[..n], &g.col[..n]);
    let next = &mut next[..n];
    if let Some(sw) = &p.sweep {
        sweep::<S, AVX2>(g, p, sw, score, row, next, sink);
        return;
    }
    // the choices of the current word's nodes, bit j % 64 for node j
    let mut word = 0u64;
    for st in &p.stretches {
        let (lo, hi) = match *st {
            Stretch::Run { lo, hi, .. } | Stretch::Pairs { lo, hi } => (lo as usize, hi as usize),
        };
        match *st {
            Stretch::Run {
                col0, stay_first, ..
            } => {
                let c0 = col0 as usize;
                let e = &row[c0..c0 + (hi - lo)];
                let later =
                    run_stretch::<S, AVX2>(lo, hi, stay_first, score, wa, wb, e, next, sink);
                word |= later << (lo % 64);
            }
            Stretch::Pairs { .. } => {
                for j in lo..hi {
                    let (l, v, s0, s1) = pair_choice::<STAY_FIRST>(j, a, wa, b, wb, score);
                    word |= u64::from(l) << (j % 64);
                    sink.choose_pair(j, l, s0, s1);
                    next[j] = v + row[if OWN_COLUMN { j } else { col[j] as usize }];
                }
            }
        }
        if hi % 64 == 0 || hi == n {
            sink.word((hi - 1) / 64, word);
            word = 0;
        }
    }
}

/// [`pull_pairs`] as a sweep ([`super::graph::Sweep`]): each word's nodes (node 0 aside)
/// as one run, by every run's rule and candidate order (`sink.run` records them so); then
/// the nodes outside runs computed again from their candidates (the flat pairs', one
/// record per patched node), which overwrites their value, their bit and, by
/// `sink.choose_pair`, their sink's choice. Per frame a dozen runs of 64 nodes instead of
/// a stretch loop over dozens of short ones (the chess stream: 716 nodes in 40 runs and 32
/// single nodes).
#[inline(always)]
fn sweep<S: Sink, const AVX2: bool>(
    g: &Graph,
    p: &super::graph::Pairs,
    sw: &super::graph::Sweep,
    score: &[f64],
    row: &[f64],
    next: &mut [f64],
    sink: &mut S,
) {
    let n = g.n();
    let stay_first = sw.stay_first;
    let (wa, wb) = (&p.wa[..n], &p.wb[..n]);
    let mut p0 = 0;
    for (k, &(p1, patched)) in sw.words.iter().enumerate() {
        let (lo, hi) = ((64 * k).max(1), (64 * k + 64).min(n));
        let mut word = 0u64;
        if lo < hi {
            let later =
                run_stretch::<S, AVX2>(lo, hi, stay_first, score, wa, wb, &row[lo..hi], next, sink);
            word = later << (lo % 64);
        }
        let mut bits = 0u64;
        for p in &sw.patch[p0..p1 as usize] {
            let j = p.j as usize;
            let (l, v) = better(score[p.s0 as usize] + p.w0, score[p.s1 as usize] + p.w1);
            bits |= u64::from(l) << (j % 64);
            sink.choose_pair(j, l, p.s0, p.s1);
            next[j] = v + row[j];
        }
        p0 = p1 as usize;
        sink.word(k, (word & !patched) | bits);
    }
}

/// Nodes `lo..hi` as a run (each stays or comes from the node before it, its candidates in
/// the order `stay_first` says; `e`: their emissions): their values into `next[lo..hi]`
/// ([`run_choices`]), the sink told (`sink.run`); returns the choice bits (bit i: node
/// lo + i took its second candidate).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn run_stretch<S: Sink, const AVX2: bool>(
    lo: usize,
    hi: usize,
    stay_first: bool,
    score: &[f64],
    wa: &[f64],
    wb: &[f64],
    e: &[f64],
    next: &mut [f64],
    sink: &mut S,
) -> u64 {
    // the scores of each node's first and second candidates
    let (stay, from) = (&score[lo..hi], &score[lo - 1..hi - 1]);
    let (first, second) = if stay_first {
        (stay, from)
    } else {
        (from, stay)
    };
    let (wa, wb, out) = (&wa[lo..hi], &wb[lo..hi], &mut next[lo..hi]);
    if let Some((lab, lab_next)) = sink.labels() {
        // the labels of the same candidates, selected in the runs' loop
        let (stay, from) = (&lab[lo..hi], &lab[lo - 1..hi - 1]);
        let (l0, l1) = if stay_first {
            (stay, from)
        } else {
            (from, stay)
        };
        let l_out = &mut lab_next[lo..hi];
        return run_choices::<AVX2, true>(first, second, wa, wb, e, out, l0, l1, l_out);
    }
    let later = run_choices::<AVX2, false>(first, second, wa, wb, e, out, &[], &[], &mut []);
    sink.run(lo, hi - lo, stay_first, later);
    later
}

/// Node j's choice through the flat pairs: whether its second candidate won (strictly), the
/// winner's score (before the emission), and both candidates' sources.
#[inline(always)]
fn pair_choice<const STAY_FIRST: bool>(
    j: usize,
    a: &[u32],
    wa: &[f64],
    b: &[u32],
    wb: &[f64],
    score: &[f64],
) -> (bool, f64, u32, u32) {
    let s0 = if STAY_FIRST { j } else { a[j] as usize };
    let s1 = b[j];
    let (l, v) = better(score[s0] + wa[j], score[s1 as usize] + wb[j]);
    (l, v, s0 as u32, s1)
}

/// The one-node rule: whether the second candidate `v1` wins (strictly: the first on ties),
/// and the winner's value.
#[inline(always)]
fn better(v0: f64, v1: f64) -> (bool, f64) {
    let l = v1 > v0;
    // a select, not a branch: which candidate wins is data dependent
    (l, if l { v1 } else { v0 })
}

/// A run's nodes (at most 64): `out[i]` = the better of `first[i] + wa[i]` and `second[i] +
/// wb[i]` (the first on ties) plus `e[i]`; bit i of the result set when the second won.
/// With `AVX2` (only from [`pull_avx2`]) 4 nodes per vector, their choices one movemask:
/// the same adds, the same ordered comparison and a select, so the same bits.
///
/// With `LABELS`, also `lab_out[i]` = `lab_second[i]` when the second won, else
/// `lab_first[i]` (a sink's labels, see [`Sink::labels`]), selected in the same pass by the
/// comparison's own mask; without, the label slices are not read (pass them empty). In
/// AVX2 code 8 nodes' labels go through one 8-lane blend (two quads' masks narrowed into
/// one vector, which also gives their 8 bits in one movemask): in a microbenchmark of this
/// loop over 716 nodes (2-core AMD EPYC, Zen 3) the labels' cost per node went from
/// 0.14-0.28 ns to 0.10-0.15 ns (from 4-lane selects); the chess stream end to end did not
/// move beyond the machine's noise.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn run_choices<const AVX2: bool, const LABELS: bool>(
    first: &[f64],
    second: &[f64],
    wa: &[f64],
    wb: &[f64],
    e: &[f64],
    out: &mut [f64],
    lab_first: &[u32],
    lab_second: &[u32],
    lab_out: &mut [u32],
) -> u64 {
    let m = out.len();
    assert!(m <= 64 && first.len() == m && second.len() == m);
    assert!(wa.len() == m && wb.len() == m && e.len() == m);
    assert!(!LABELS || (lab_first.len() == m && lab_second.len() == m && lab_out.len() == m));
    let mut i = 0;
    let mut later = 0u64;
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: AVX2 is only true in code compiled for AVX2 and run on a CPU that has it
        // (`pull_avx2`); the slices hold m values each (asserted above; the labels' too
        // when LABELS, and only then are they read), and every access is at i..i + 4,
        // i..i + 8 or i..i + 16 <= m, as the loop conditions check.
        unsafe {
            use std::arch::x86_64::*;
            let o = out.as_mut_ptr();
            let (l0, l1, lo) = (
                lab_first.as_ptr(),
                lab_second.as_ptr(),
                lab_out.as_mut_ptr(),
            );
            // the low 32 bits of each 64-bit lane, gathered into the low 128 bits
            let halves = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
            // 4 nodes at `i`: their values stored, their comparison mask returned (macros,
            // not closures, so that they are compiled in this AVX2 function for certain)
            macro_rules! values {
                ($i:expr) => {{
                    let i = $i;
                    let v0 = _mm256_add_pd(
                        _mm256_loadu_pd(first.as_ptr().add(i)),
                        _mm256_loadu_pd(wa.as_ptr().add(i)),
                    );
                    let v1 = _mm256_add_pd(
                        _mm256_loadu_pd(second.as_ptr().add(i)),
                        _mm256_loadu_pd(wb.as_ptr().add(i)),
                    );
                    let gt = _mm256_cmp_pd::<_CMP_GT_OQ>(v1, v0);
                    let best = _mm256_blendv_pd(v0, v1, gt);
                    let v = _mm256_add_pd(best, _mm256_loadu_pd(e.as_ptr().add(i)));
                    _mm256_storeu_pd(o.add(i), v);
                    gt
                }};
            }
            // 4 nodes at `i`: their values (and labels) stored, their choice bits returned
            macro_rules! quad {
                ($i:expr) => {{
                    let i = $i;
                    let gt = values!(i);
                    if LABELS {
                        let gt32 = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(
                            _mm256_castpd_si256(gt),
                            halves,
                        ));
                        let a0 = _mm_castsi128_ps(_mm_loadu_si128(l0.add(i).cast()));
                        let a1 = _mm_castsi128_ps(_mm_loadu_si128(l1.add(i).cast()));
                        let pick = _mm_blendv_ps(a0, a1, _mm_castsi128_ps(gt32));
                        _mm_storeu_si128(lo.add(i).cast(), _mm_castps_si128(pick));
                    }
                    _mm256_movemask_pd(gt) as u64
                }};
            }
            // 8 nodes at `i` with labels: the two quads' masks narrowed into one vector of
            // 8 32-bit masks in node order (a shuffle gives [a0 a1 b0 b1 | a2 a3 b2 b3], a
            // permute of 64-bit pairs puts them in order), which selects the 8 labels in
            // one blend and gives the 8 choice bits in one movemask: half the instructions
            // of two quads' label selects
            macro_rules! oct {
                ($i:expr) => {{
                    let i = $i;
                    let (ga, gb) = (values!(i), values!(i + 4));
                    let ab = _mm256_shuffle_ps::<0x88>(_mm256_castpd_ps(ga), _mm256_castpd_ps(gb));
                    let m = _mm256_castpd_ps(_mm256_permute4x64_pd::<0xD8>(_mm256_castps_pd(ab)));
                    let a0 = _mm256_loadu_ps(l0.add(i).cast());
                    let a1 = _mm256_loadu_ps(l1.add(i).cast());
                    _mm256_storeu_ps(lo.add(i).cast(), _mm256_blendv_ps(a0, a1, m));
                    _mm256_movemask_ps(m) as u64
                }};
            }
            // 16 nodes per pass: one shift of their 16 bits into the word (the loop's
            // bookkeeping and the variable shifts had cost as much as the arithmetic)
            if LABELS {
                while i + 16 <= m {
                    later |= (oct!(i) | oct!(i + 8) << 8) << i;
                    i += 16;
                }
                while i + 8 <= m {
                    later |= oct!(i) << i;
                    i += 8;
                }
            } else {
                while i + 16 <= m {
                    let bits =
                        quad!(i) | quad!(i + 4) << 4 | quad!(i + 8) << 8 | quad!(i + 12) << 12;
                    later |= bits << i;
                    i += 16;
                }
            }
            while i + 4 <= m {
                later |= quad!(i) << i;
                i += 4;
            }
        }
    }
    while i < m {
        let (l, v) = better(first[i] + wa[i], second[i] + wb[i]);
        later |= u64::from(l) << i;
        out[i] = v + e[i];
        if LABELS {
            lab_out[i] = if l { lab_second[i] } else { lab_first[i] };
        }
        i += 1;
    }
    later
}

/// The largest of `v` (-inf when empty), as sixteen independent maxima (scores are never
/// NaN, so the order does not change the result): in AVX2 code four vectors, so that the
/// maxima do not wait on each other (four maxima had been compiled as two 2-lane chains of
/// 4-cycle maxima: about a tenth of the stream's dense step).
#[inline(always)]
pub(crate) fn best_of(v: &[f64]) -> f64 {
    const W: usize = 16;
    let mut acc = [f64::NEG_INFINITY; W];
    let mut chunks = v.chunks_exact(W);
    for c in &mut chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a = if x > *a { x } else { *a };
        }
    }
    for (a, &x) in acc.iter_mut().zip(chunks.remainder()) {
        *a = if x > *a { x } else { *a };
    }
    acc.iter()
        .fold(f64::NEG_INFINITY, |m, &x| if x > m { x } else { m })
}

/// The candidates pushed in one sparse frame: per node the best so far, its rank and
/// source, and the nodes touched (untouched nodes hold -inf).
#[derive(Debug, Clone)]
pub(crate) struct Frontier {
    pub(crate) next: Vec<f64>,
    pub(crate) rank: Vec<u16>,
    pub(crate) src: Vec<u32>,
    pub(crate) touched: Vec<usize>,
}

impl Frontier {
    pub(crate) fn new(n: usize) -> Self {
        Frontier {
            next: vec![f64::NEG_INFINITY; n],
            rank: vec![u16::MAX; n],
            src: vec![u32::MAX; n],
            touched: Vec::new(),
        }
    }

    /// Offers node `j` the candidate `v` of `rank` from `src` (the tie rule: on equal
    /// scores the lower rank wins, whatever the order in which candidates arrive).
    #[inline]
    pub(crate) fn relax(&mut self, j: usize, v: f64, rank: u16, src: u32) {
        if self.next[j] == f64::NEG_INFINITY {
            if v == f64::NEG_INFINITY {
                return;
            }
            self.touched.push(j);
        }
        if v > self.next[j] || (v == self.next[j] && rank < self.rank[j]) {
            self.next[j] = v;
            self.rank[j] = rank;
            self.src[j] = src;
        }
    }

    /// Pushes source `i` (score `v`; `i == n` is the silent node) to its successors.
    #[inline]
    pub(crate) fn expand(&mut self, g: &Graph, i: usize, v: f64) {
        for &(j, w, rank) in g.succ(i) {
            self.relax(j as usize, v + w, rank, i as u32);
        }
    }

    /// The best candidate offered this frame.
    pub(crate) fn best(&self) -> f64 {
        self.touched
            .iter()
            .map(|&j| self.next[j])
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Forgets this frame's candidates.
    pub(crate) fn clear(&mut self) {
        for &j in &self.touched {
            self.next[j] = f64::NEG_INFINITY;
            self.rank[j] = u16::MAX;
        }
        self.touched.clear();
    }
}

/// Drops the live nodes more than `beam` nats below the best (and resets their scores).
pub(crate) fn prune(alive: &mut Vec<usize>, score: &mut [f64], beam: f64) {
    if !beam.is_finite() || alive.is_empty() {
        return;
    }
    let best = alive
        .iter()
        .map(|&e| score[e])
        .fold(f64::NEG_INFINITY, f64::max);
    alive.retain(|&e| {
        let keep = score[e] >= best - beam;
        if !keep {
            score[e] = f64::NEG_INFINITY;
        }
        keep
    });
}

#[cfg(test)]
mod tests {
    use super::{best_of, run_choices};
    use proptest::prelude::*;

    /// A score drawn from a few values, so that ties and -inf (absent candidates) occur.
    fn score() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(f64::NEG_INFINITY),
            Just(0.0),
            Just(-1.5),
            -50.0f64..10.0,
        ]
    }

    proptest! {
        /// The runs' loop gives the same scores (bit for bit), the same choices and the same
        /// selected labels whichever form runs it: the AVX2 intrinsics where this CPU has them, and the portable loop
        /// that CPUs without AVX2 run, against the one-node rule (the second candidate only
        /// when strictly better).
        #[test]
        fn run_choices_agree_with_the_one_node_rule(
            vals in prop::collection::vec((score(), score(), score(), score(), -20.0f64..0.0), 0..=64),
        ) {
            let pick = |k: usize| -> Vec<f64> {
                vals.iter().map(|v| [v.0, v.1, v.2, v.3, v.4][k]).collect()
            };
            let (first, second, wa, wb, e) = (pick(0), pick(1), pick(2), pick(3), pick(4));
            let m = vals.len();
            let mut want = vec![0.0; m];
            let mut want_bits = 0u64;
            for i in 0..m {
                let (v0, v1) = (first[i] + wa[i], second[i] + wb[i]);
                let l = v1 > v0;
                want_bits |= u64::from(l) << i;
                want[i] = (if l { v1 } else { v0 }) + e[i];
            }
            // labels: the first candidates' 0.., the second's 100..
            let (lab0, lab1): (Vec<u32>, Vec<u32>) = (0..m as u32).map(|i| (i, 100 + i)).unzip();
            let want_lab: Vec<u32> = (0..m).map(|i| if want_bits >> i & 1 == 1 { lab1[i] } else { lab0[i] }).collect();
            let mut out = vec![0.0; m];
            let bits = run_choices::<false, false>(&first, &second, &wa, &wb, &e, &mut out, &[], &[], &mut []);
            prop_assert_eq!(bits, want_bits);
            prop_assert!(out.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()));
            let (mut out, mut lab) = (vec![0.0; m], vec![u32::MAX; m]);
            let bits = run_choices::<false, true>(&first, &second, &wa, &wb, &e, &mut out, &lab0, &lab1, &mut lab);
            prop_assert_eq!(bits, want_bits);
            prop_assert!(out.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()));
            prop_assert_eq!(&lab, &want_lab);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut out = vec![0.0; m];
                let bits = run_choices::<true, false>(&first, &second, &wa, &wb, &e, &mut out, &[], &[], &mut []);
                prop_assert_eq!(bits, want_bits);
                prop_assert!(out.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()));
                let (mut out, mut lab) = (vec![0.0; m], vec![u32::MAX; m]);
                let bits = run_choices::<true, true>(&first, &second, &wa, &wb, &e, &mut out, &lab0, &lab1, &mut lab);
                prop_assert_eq!(bits, want_bits);
                prop_assert!(out.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()));
                prop_assert_eq!(&lab, &want_lab);
            }
        }

        /// The sixteen running maxima give the largest value of any slice (-inf when it is
        /// empty or all -inf), against a plain fold.
        #[test]
        fn best_of_is_the_largest_value(v in prop::collection::vec(score(), 0..=100)) {
            let want = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            prop_assert_eq!(best_of(&v).to_bits(), want.to_bits());
        }
    }
}
