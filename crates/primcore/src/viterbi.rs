//! Log-space Viterbi on sparse models (thesis Sec. 4.2.4, 5.5).
//!
//! The model is given by predecessor lists, never a dense N x N matrix: one step costs
//! O(N + E) for N states and E transitions, a sequence O(T (N + E)) time and O(T N) memory
//! for the back-pointers (u32). Emissions come from a `t x n_base` log table; an optional
//! `map` lets several decoding states share one emission column, which is how the
//! grammar-constrained decoder ([`PathTrie`], compiled once as [`PathDecoder`]) reuses
//! the HMM's Gaussians.

use std::collections::BTreeMap;

/// A decoder's beam: states more than this many nats below the best are pruned. Positive;
/// infinite means exact decoding. Built only through [`Beam::new`], so every decoder can
/// rely on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beam(f64);

impl Beam {
    /// Exact decoding: nothing is pruned.
    pub const EXACT: Beam = Beam(f64::INFINITY);

    /// A beam of `nats` (positive; `f64::INFINITY` is exact).
    pub fn new(nats: f64) -> crate::Result<Beam> {
        if nats.is_nan() || nats <= 0.0 {
            return Err(crate::PrimError::param(
                "beam",
                format!("must be a positive number of nats, got {nats}"),
            ));
        }
        Ok(Beam(nats))
    }

    /// The width in nats (infinite when exact).
    pub fn nats(self) -> f64 {
        self.0
    }
}

/// Best state path and its natural-log joint probability ln P(x, path).
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub logprob: f64,
    pub path: Vec<usize>,
}

/// The inputs of one Viterbi run.
pub struct Lattice<'a> {
    /// ln start probability per decoding state (-inf: cannot start there).
    pub log_start: &'a [f64],
    /// `preds[j]` = (i, ln p_ij) for every transition into j.
    pub preds: &'a [Vec<(usize, f64)>],
    /// Row-major `t x n_base` table of ln emission densities.
    pub log_b: &'a [f64],
    pub n_base: usize,
    /// Emission column of each decoding state (identity when `None`).
    pub map: Option<&'a [usize]>,
    /// States the path may end in (all when `None`).
    pub accept: Option<&'a [bool]>,
}

/// Runs Viterbi over `t` frames. Returns `None` when no path has non-zero probability.
pub fn viterbi(lat: &Lattice<'_>, t: usize) -> Option<Decoded> {
    let n = lat.preds.len();
    if t == 0 || n == 0 {
        return None;
    }
    let col = |e: usize| lat.map.map_or(e, |m| m[e]);
    let mut delta: Vec<f64> = (0..n)
        .map(|e| lat.log_start[e] + lat.log_b[col(e)])
        .collect();
    let mut next = vec![f64::NEG_INFINITY; n];
    let mut back = vec![u32::MAX; t * n];
    for f in 1..t {
        let row = &lat.log_b[f * lat.n_base..(f + 1) * lat.n_base];
        let bp = &mut back[f * n..(f + 1) * n];
        for j in 0..n {
            let mut best = f64::NEG_INFINITY;
            let mut arg = u32::MAX;
            for &(i, lp) in &lat.preds[j] {
                let v = delta[i] + lp;
                if v > best {
                    best = v;
                    arg = i as u32;
                }
            }
            next[j] = best + row[col(j)];
            bp[j] = arg;
        }
        std::mem::swap(&mut delta, &mut next);
    }
    let mut end = None;
    let mut best = f64::NEG_INFINITY;
    for (j, &v) in delta.iter().enumerate() {
        if lat.accept.is_some_and(|a| !a[j]) {
            continue;
        }
        if v > best {
            best = v;
            end = Some(j);
        }
    }
    let mut s = end?;
    if !best.is_finite() {
        return None;
    }
    let mut path = vec![0usize; t];
    path[t - 1] = s;
    for f in (1..t).rev() {
        let p = back[f * n + s];
        if p == u32::MAX {
            return None;
        }
        s = p as usize;
        path[f - 1] = s;
    }
    Some(Decoded {
        logprob: best,
        path,
    })
}

/// Collapses immediate repeats: s1 s1 s2 s2 s2 s3 -> s1 s2 s3.
pub fn collapse(path: &[usize]) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    for &s in path {
        if out.last() != Some(&s) {
            out.push(s);
        }
    }
    out
}

/// The product of an HMM with the automaton of a finite set of valid state paths: a trie
/// over the paths whose nodes are decoding states emitting through their HMM state. Viterbi
/// on it returns the most probable *valid* path (thesis Sec. 5.5; docs/design.md §2).
#[derive(Debug, Clone)]
pub struct PathTrie {
    /// HMM state of each node.
    pub base: Vec<usize>,
    pub parent: Vec<Option<usize>>,
    /// Index of the path that ends at the node, if any.
    pub ends: Vec<Option<usize>>,
}

impl PathTrie {
    /// Builds the trie of `paths` (collapsed HMM state sequences). Empty paths are ignored.
    pub fn new(paths: &[Vec<usize>]) -> Self {
        let mut trie = PathTrie {
            base: Vec::new(),
            parent: Vec::new(),
            ends: Vec::new(),
        };
        let mut children: Vec<BTreeMap<usize, usize>> = Vec::new();
        let mut roots: BTreeMap<usize, usize> = BTreeMap::new();
        for (pi, p) in paths.iter().enumerate() {
            let mut cur: Option<usize> = None;
            for &s in p {
                let map = match cur {
                    None => &mut roots,
                    Some(c) => &mut children[c],
                };
                let node = match map.get(&s) {
                    Some(&nd) => nd,
                    None => {
                        let nd = trie.base.len();
                        map.insert(s, nd);
                        trie.base.push(s);
                        trie.parent.push(cur);
                        trie.ends.push(None);
                        children.push(BTreeMap::new());
                        nd
                    }
                };
                cur = Some(node);
            }
            if let Some(c) = cur {
                trie.ends[c].get_or_insert(pi);
            }
        }
        trie
    }

    /// Log transition weights of the trie's edges under an HMM given by `log_start` and
    /// sparse (normalised) transition rows. None when a path names a state the HMM lacks.
    pub fn weights(
        &self,
        log_start: &[f64],
        rows: &[Vec<(usize, f64)>],
        n_base: usize,
    ) -> Option<TrieWeights> {
        if self.base.iter().any(|&b| b >= n_base) {
            return None;
        }
        let lp = |i: usize, j: usize| -> f64 {
            rows.get(i)
                .and_then(|r| r.iter().find(|e| e.0 == j))
                .map_or(f64::NEG_INFINITY, |e| e.1.ln())
        };
        let n = self.base.len();
        let mut w = TrieWeights {
            log_self: self.base.iter().map(|&b| lp(b, b)).collect(),
            log_in: vec![f64::NEG_INFINITY; n],
            children: vec![Vec::new(); n],
            roots: Vec::new(),
        };
        for e in 0..n {
            let b = self.base[e];
            match self.parent[e] {
                None => {
                    w.log_in[e] = log_start.get(b).copied().unwrap_or(f64::NEG_INFINITY);
                    w.roots.push(e);
                }
                Some(p) => {
                    w.log_in[e] = lp(self.base[p], b);
                    if w.log_in[e].is_finite() {
                        w.children[p].push((e, w.log_in[e]));
                    }
                }
            }
        }
        Some(w)
    }

    /// Most probable valid path of a sequence with emission table `log_b` (`t x n_base`)
    /// under an HMM given by `log_start` and sparse transition rows. Returns the path index,
    /// ln P(x, path) and the HMM state of every frame.
    pub fn decode(
        &self,
        log_start: &[f64],
        rows: &[Vec<(usize, f64)>],
        log_b: &[f64],
        n_base: usize,
        t: usize,
    ) -> Option<(usize, Decoded)> {
        let w = self.weights(log_start, rows, n_base)?;
        self.viterbi_table(&w, log_b, n_base, &self.base, t)
    }

    /// Exact Viterbi over the trie. Node `e` emits `log_b[f * stride + col[e]]` at frame f.
    /// Nodes are numbered parents first, so each node has two candidates (stay, or come from
    /// the parent) and one back-pointer bit per node and frame: O(t n) time, t n / 8 bytes.
    pub fn viterbi_table(
        &self,
        w: &TrieWeights,
        log_b: &[f64],
        stride: usize,
        col: &[usize],
        t: usize,
    ) -> Option<(usize, Decoded)> {
        self.viterbi_table_prior(w, log_b, stride, col, t, None)
    }

    /// [`PathTrie::viterbi_table`] choosing the end by ln P(x, path) + `prior[path]` (the
    /// returned log-probability stays ln P(x, path)).
    pub fn viterbi_table_prior(
        &self,
        w: &TrieWeights,
        log_b: &[f64],
        stride: usize,
        col: &[usize],
        t: usize,
        prior: Option<&[f64]>,
    ) -> Option<(usize, Decoded)> {
        let n = self.base.len();
        if t == 0 || n == 0 {
            return None;
        }
        let words = n.div_ceil(64);
        let mut moved = vec![0u64; t * words];
        // roots "come from" themselves with weight -inf, so every node has two candidates
        let parent: Vec<usize> = (0..n).map(|e| self.parent[e].unwrap_or(e)).collect();
        let log_move: Vec<f64> = (0..n)
            .map(|e| {
                if self.parent[e].is_some() {
                    w.log_in[e]
                } else {
                    f64::NEG_INFINITY
                }
            })
            .collect();
        let mut prev: Vec<f64> = (0..n)
            .map(|e| {
                if self.parent[e].is_none() {
                    w.log_in[e] + log_b[col[e]]
                } else {
                    f64::NEG_INFINITY
                }
            })
            .collect();
        let mut cur = vec![f64::NEG_INFINITY; n];
        for f in 1..t {
            let row = &log_b[f * stride..(f + 1) * stride];
            let bits = &mut moved[f * words..(f + 1) * words];
            for (k, word) in bits.iter_mut().enumerate() {
                let (a, b) = (k * 64, ((k + 1) * 64).min(n));
                let mut acc = 0u64;
                for e in a..b {
                    let stay = prev[e] + w.log_self[e];
                    let from = prev[parent[e]] + log_move[e];
                    // ties stay (the rule of the general Viterbi: the first candidate wins)
                    let mv = from > stay;
                    acc |= (mv as u64) << (e - a);
                    // branch-free (equal values on ties; scores are never NaN)
                    cur[e] = stay.max(from) + row[col[e]];
                }
                *word = acc;
            }
            std::mem::swap(&mut prev, &mut cur);
        }
        let (end, best) = self.best_end((0..n).map(|e| (e, prev[e])), prior)?;
        let mut path = vec![0usize; t];
        let mut s = end;
        for f in (0..t).rev() {
            path[f] = self.base[s];
            if f > 0 && moved[f * words + s / 64] >> (s % 64) & 1 == 1 {
                s = parent[s];
            }
        }
        Some((
            self.ends[end]?,
            Decoded {
                logprob: best,
                path,
            },
        ))
    }

    /// As [`PathTrie::decode`] but evaluating emissions lazily, only for the decoding states
    /// alive at each frame, and keeping per frame only the states within `beam` nats of the
    /// best (`f64::INFINITY`: exact, the same result as `decode`). `emit(frame, state)` is
    /// the ln emission density. Cost O(sum over frames of the alive states x d^2); memory
    /// O(sum of alive states) for the back-pointers.
    pub fn decode_lazy(
        &self,
        log_start: &[f64],
        rows: &[Vec<(usize, f64)>],
        n_base: usize,
        t: usize,
        emit: &mut dyn FnMut(usize, usize) -> f64,
        beam: f64,
    ) -> Option<(usize, Decoded)> {
        let w = self.weights(log_start, rows, n_base)?;
        self.viterbi_lazy(&w, n_base, t, emit, beam)
    }

    /// The accepting node with the best ln P(x, path) + prior, and its ln P(x, path).
    fn best_end(
        &self,
        scores: impl Iterator<Item = (usize, f64)>,
        prior: Option<&[f64]>,
    ) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64, f64)> = None;
        for (e, v) in scores {
            let Some(pi) = self.ends[e] else { continue };
            let key = v + prior.map_or(0.0, |p| p.get(pi).copied().unwrap_or(f64::NEG_INFINITY));
            if best.is_none_or(|b| key > b.2) {
                best = Some((e, v, key));
            }
        }
        let (e, v, key) = best?;
        if !(key.is_finite() && v.is_finite()) {
            return None;
        }
        Some((e, v))
    }

    /// The lazy, beam-pruned Viterbi of [`PathTrie::decode_lazy`] on precomputed weights.
    pub fn viterbi_lazy(
        &self,
        w: &TrieWeights,
        n_base: usize,
        t: usize,
        emit: &mut dyn FnMut(usize, usize) -> f64,
        beam: f64,
    ) -> Option<(usize, Decoded)> {
        self.viterbi_lazy_prior(w, n_base, t, emit, beam, None)
    }

    /// [`PathTrie::viterbi_lazy`] with a log prior per path (see `viterbi_table_prior`).
    pub fn viterbi_lazy_prior(
        &self,
        w: &TrieWeights,
        n_base: usize,
        t: usize,
        emit: &mut dyn FnMut(usize, usize) -> f64,
        beam: f64,
        prior: Option<&[f64]>,
    ) -> Option<(usize, Decoded)> {
        let n = self.base.len();
        if t == 0 || n == 0 {
            return None;
        }
        // emission cache for the current frame
        let mut em = vec![0.0f64; n_base];
        let mut em_stamp = vec![usize::MAX; n_base];
        let mut emission = |f: usize, b: usize, em: &mut Vec<f64>, st: &mut Vec<usize>| -> f64 {
            if st[b] != f {
                st[b] = f;
                em[b] = emit(f, b);
            }
            em[b]
        };
        let mut delta = vec![f64::NEG_INFINITY; n];
        let mut next = vec![f64::NEG_INFINITY; n];
        let mut pred = vec![u32::MAX; n];
        // per frame: alive (node, predecessor) sorted by node
        let mut back: Vec<Vec<(u32, u32)>> = Vec::with_capacity(t);
        let mut alive: Vec<usize> = Vec::new();
        for &r in &w.roots {
            let s0 = w.log_in[r];
            if s0.is_finite() {
                delta[r] = s0 + emission(0, self.base[r], &mut em, &mut em_stamp);
                alive.push(r);
            }
        }
        alive.sort_unstable();
        prune(&mut alive, &mut delta, beam);
        back.push(alive.iter().map(|&e| (e as u32, u32::MAX)).collect());
        let mut touched: Vec<usize> = Vec::new();
        for f in 1..t {
            touched.clear();
            for &a in &alive {
                let da = delta[a];
                // ties: staying wins, as in the table decoder (`from > stay`), whatever the
                // order in which the candidates arrive
                let mut relax = |c: usize, v: f64, stay: bool, touched: &mut Vec<usize>| {
                    if next[c] == f64::NEG_INFINITY {
                        touched.push(c);
                    }
                    if v > next[c] || (stay && v == next[c]) {
                        next[c] = v;
                        pred[c] = a as u32;
                    }
                };
                if w.log_self[a].is_finite() {
                    relax(a, da + w.log_self[a], true, &mut touched);
                }
                for &(c, v) in &w.children[a] {
                    relax(c, da + v, false, &mut touched);
                }
            }
            for &a in &alive {
                delta[a] = f64::NEG_INFINITY;
            }
            for &c in &touched {
                delta[c] = next[c] + emission(f, self.base[c], &mut em, &mut em_stamp);
                next[c] = f64::NEG_INFINITY;
            }
            alive.clear();
            alive.extend(
                touched
                    .iter()
                    .copied()
                    .filter(|&c| delta[c] > f64::NEG_INFINITY),
            );
            alive.sort_unstable();
            prune(&mut alive, &mut delta, beam);
            back.push(alive.iter().map(|&e| (e as u32, pred[e])).collect());
            if alive.is_empty() {
                return None;
            }
        }
        let (end, best) = self.best_end(alive.iter().map(|&e| (e, delta[e])), prior)?;
        let mut path = vec![0usize; t];
        let mut s = end;
        for f in (0..t).rev() {
            path[f] = self.base[s];
            if f == 0 {
                break;
            }
            let row = &back[f];
            let k = row.binary_search_by_key(&(s as u32), |e| e.0).ok()?;
            s = row[k].1 as usize;
        }
        Some((
            self.ends[end]?,
            Decoded {
                logprob: best,
                path,
            },
        ))
    }
}

/// Log weights of a [`PathTrie`]'s edges: self-loops, the edge into each node (the start
/// probability for roots), and the children lists the lazy decoder walks.
#[derive(Debug, Clone)]
pub struct TrieWeights {
    pub log_self: Vec<f64>,
    pub log_in: Vec<f64>,
    pub children: Vec<Vec<(usize, f64)>>,
    pub roots: Vec<usize>,
}

/// A grammar-constrained decoder compiled once for a model and a set of valid state paths
/// (the trie, its weights, and the model's emission parameters) and reused for every
/// sequence: no per-call setup. Exact decoding fills the emission table of the states the
/// paths use in frame blocks and runs [`PathTrie::viterbi_table`]; a finite beam runs the
/// lazy decoder, which evaluates emissions only for the states alive.
#[derive(Debug, Clone)]
pub struct PathDecoder {
    pub(crate) trie: PathTrie,
    pub(crate) weights: TrieWeights,
    pub(crate) emissions: crate::emission::Emissions,
    /// The HMM states the paths use, and each node's column among them.
    pub(crate) used: Vec<usize>,
    pub(crate) col: Vec<usize>,
    /// ln prior of each path (Sec. 5.6.4: the grammar decides where the data cannot).
    pub(crate) prior: Option<Vec<f64>>,
}

impl PathDecoder {
    /// [`PathDecoder::new`] with a log prior probability per path, added to ln P(x, path)
    /// when the best path is chosen (maximum a posteriori); the returned log-probability is
    /// still ln P(x, path).
    pub fn with_prior(
        model: &crate::hmm::Model,
        paths: &[Vec<usize>],
        prior: Vec<f64>,
    ) -> crate::Result<Self> {
        if prior.len() != paths.len() || prior.iter().any(|p| p.is_nan() || *p > 0.0) {
            return Err(crate::PrimError::InvalidInput(format!(
                "need one log prior <= 0 per path ({} paths, {} priors)",
                paths.len(),
                prior.len()
            )));
        }
        let mut d = Self::new(model, paths)?;
        d.prior = Some(prior);
        Ok(d)
    }

    /// Compiles the decoder; a path naming a state the model lacks is an error.
    pub fn new(model: &crate::hmm::Model, paths: &[Vec<usize>]) -> crate::Result<Self> {
        let trie = PathTrie::new(paths);
        let n_base = model.n_states();
        let weights = trie
            .weights(&model.log_start(), &model.transition_rows(), n_base)
            .ok_or_else(|| {
                crate::PrimError::InvalidInput(format!(
                    "a valid path names a state the model does not have ({n_base} states)"
                ))
            })?;
        let used: Vec<usize> = trie
            .base
            .iter()
            .copied()
            .collect::<std::collections::BTreeSet<usize>>()
            .into_iter()
            .collect();
        let mut col_of = vec![usize::MAX; n_base];
        for (k, &b) in used.iter().enumerate() {
            col_of[b] = k;
        }
        let col = trie.base.iter().map(|&b| col_of[b]).collect();
        Ok(PathDecoder {
            trie,
            weights,
            emissions: crate::emission::Emissions::new(model),
            used,
            col,
            prior: None,
        })
    }

    pub fn dim(&self) -> usize {
        self.emissions.dim()
    }

    /// Number of trie nodes (decoding states).
    pub fn n_nodes(&self) -> usize {
        self.trie.base.len()
    }

    /// Most probable valid path of `seq`: (path index, ln P(x, path), HMM state per frame),
    /// or None when no valid path has non-zero probability. [`Beam::EXACT`] is exact:
    /// O(t (U d^2 + n)) for U used states and n nodes.
    pub fn decode(
        &self,
        seq: crate::seq::Seq<'_>,
        beam: Beam,
    ) -> crate::Result<Option<(usize, Decoded)>> {
        if seq.d != self.dim() {
            return Err(crate::PrimError::InvalidInput(format!(
                "sequence has dimension {} but the model was fitted on dimension {}",
                seq.d,
                self.dim()
            )));
        }
        Ok(self.decode_frames(seq.data, seq.t, beam.nats()))
    }

    fn decode_frames(&self, data: &[f64], t: usize, beam: f64) -> Option<(usize, Decoded)> {
        if beam.is_finite() {
            let em = &self.emissions;
            let d = em.dim();
            let mut emit = |f: usize, b: usize| em.log_pdf(b, &data[f * d..(f + 1) * d]);
            return self.trie.viterbi_lazy_prior(
                &self.weights,
                em.n_states(),
                t,
                &mut emit,
                beam,
                self.prior.as_deref(),
            );
        }
        let u = self.used.len();
        let mut table = vec![0.0; t * u];
        self.emissions.fill_columns(data, t, &self.used, &mut table);
        self.trie.viterbi_table_prior(
            &self.weights,
            &table,
            u,
            &self.col,
            t,
            self.prior.as_deref(),
        )
    }
}

/// Memory budget (bytes) of the back-pointers of one pass of [`decode_long`]; longer
/// sequences are decoded in checkpointed segments.
const BACK_BUDGET: usize = 64 << 20;

/// Exact Viterbi of a sparse HMM over a sequence of any length, without T x N tables:
/// emissions are computed in blocks of frames ([`crate::emission::Emissions`]), and each
/// back-pointer is the index of the chosen predecessor in the state's predecessor list (u16).
/// When T x N back-pointers would exceed 64 MiB, the forward pass keeps only a checkpoint of
/// the scores every K ~ sqrt(T) frames; the backtrace then recomputes one segment at a time
/// (twice the forward work, memory O(sqrt(T) N) plus the path). The result is the same either
/// way. `preds[j]` = (i, ln p_ij); `data` is `t x d` row-major. Cost O(T (N d^2 + E)).
pub fn decode_long(
    log_start: &[f64],
    preds: &[Vec<(usize, f64)>],
    em: &crate::emission::Emissions,
    data: &[f64],
    t: usize,
    stop: &dyn crate::interrupt::Interrupt,
) -> crate::Result<Option<Decoded>> {
    decode_long_budget(log_start, preds, em, data, t, stop, BACK_BUDGET)
}

fn decode_long_budget(
    log_start: &[f64],
    preds: &[Vec<(usize, f64)>],
    em: &crate::emission::Emissions,
    data: &[f64],
    t: usize,
    stop: &dyn crate::interrupt::Interrupt,
    budget: usize,
) -> crate::Result<Option<Decoded>> {
    let n = preds.len();
    if t == 0 || n == 0 {
        return Ok(None);
    }
    if preds.iter().any(|p| p.len() > u16::MAX as usize) {
        return Err(crate::PrimError::ResourceLimit(
            "a state has more than 65535 predecessors".into(),
        ));
    }
    let d = em.dim();
    let all: Vec<usize> = (0..n).collect();
    // predecessors flattened (CSR): one contiguous scan per frame instead of N small vectors
    let mut off = Vec::with_capacity(n + 1);
    let mut src: Vec<u32> = Vec::new();
    let mut wts: Vec<f64> = Vec::new();
    off.push(0usize);
    for p in preds {
        for &(i, lp) in p {
            src.push(i as u32);
            wts.push(lp);
        }
        off.push(src.len());
    }
    let per_frame = n * 2;
    let seg = if t.saturating_mul(per_frame) <= budget {
        t
    } else {
        ((t as f64).sqrt().ceil() as usize).clamp(1, (budget / per_frame).max(1))
    };
    const B: usize = 128;
    let mut table = vec![0.0f64; B * n];
    // one forward sweep over frames a..b from `delta` (the scores at frame a - 1, or None for
    // a == 0), writing back-pointers for frames a..b when `back` is given
    let sweep = |a: usize,
                 b: usize,
                 delta: &mut Vec<f64>,
                 mut back: Option<&mut Vec<u16>>,
                 table: &mut Vec<f64>|
     -> crate::Result<()> {
        let mut next = vec![f64::NEG_INFINITY; n];
        let mut f0 = a;
        while f0 < b {
            crate::interrupt::check(stop)?;
            let f1 = (f0 + B).min(b);
            em.fill_columns(&data[f0 * d..f1 * d], f1 - f0, &all, table);
            for f in f0..f1 {
                let row = &table[(f - f0) * n..(f - f0 + 1) * n];
                if f == 0 {
                    for j in 0..n {
                        delta[j] = log_start[j] + row[j];
                    }
                    continue;
                }
                let bk = back
                    .as_deref_mut()
                    .map(|b| &mut b[(f - a) * n..(f - a + 1) * n]);
                match bk {
                    Some(bk) => {
                        for (j, (nx, bp)) in next.iter_mut().zip(bk.iter_mut()).enumerate() {
                            let (lo, hi) = (off[j], off[j + 1]);
                            if hi - lo == 2 {
                                // the common case of a left-right chain (stay or advance),
                                // straight-line; the same rule as the loop below
                                let v0 = delta[src[lo] as usize] + wts[lo];
                                let v1 = delta[src[lo + 1] as usize] + wts[lo + 1];
                                let better = v1 > v0;
                                *nx = if better { v1 } else { v0 } + row[j];
                                *bp = u16::from(better);
                                continue;
                            }
                            let mut best = f64::NEG_INFINITY;
                            let mut arg = 0u16;
                            for (k, (&i, &lp)) in src[lo..hi].iter().zip(&wts[lo..hi]).enumerate() {
                                let v = delta[i as usize] + lp;
                                // a select, not a branch: which predecessor wins changes
                                // unpredictably from frame to frame
                                let better = v > best;
                                best = if better { v } else { best };
                                arg = if better { k as u16 } else { arg };
                            }
                            *nx = best + row[j];
                            *bp = arg;
                        }
                    }
                    None => {
                        for (j, nx) in next.iter_mut().enumerate() {
                            let (lo, hi) = (off[j], off[j + 1]);
                            if hi - lo == 2 {
                                let v0 = delta[src[lo] as usize] + wts[lo];
                                let v1 = delta[src[lo + 1] as usize] + wts[lo + 1];
                                *nx = v0.max(v1) + row[j];
                                continue;
                            }
                            let mut best = f64::NEG_INFINITY;
                            for (&i, &lp) in src[lo..hi].iter().zip(&wts[lo..hi]) {
                                best = best.max(delta[i as usize] + lp);
                            }
                            *nx = best + row[j];
                        }
                    }
                }
                std::mem::swap(delta, &mut next);
            }
            f0 = f1;
        }
        Ok(())
    };
    let n_seg = t.div_ceil(seg);
    let mut delta = vec![f64::NEG_INFINITY; n];
    let mut checkpoints: Vec<Vec<f64>> = Vec::with_capacity(n_seg);
    let mut back: Vec<u16> = Vec::new();
    if n_seg == 1 {
        back = vec![0u16; t * n];
        checkpoints.push(delta.clone());
        sweep(0, t, &mut delta, Some(&mut back), &mut table)?;
    } else {
        for s in 0..n_seg {
            checkpoints.push(delta.clone());
            sweep(
                s * seg,
                ((s + 1) * seg).min(t),
                &mut delta,
                None,
                &mut table,
            )?;
        }
    }
    let (mut state, best) =
        delta
            .iter()
            .copied()
            .enumerate()
            .fold((usize::MAX, f64::NEG_INFINITY), |acc, (j, v)| {
                if v > acc.1 {
                    (j, v)
                } else {
                    acc
                }
            });
    if !best.is_finite() {
        return Ok(None);
    }
    let mut path = vec![0usize; t];
    for s in (0..n_seg).rev() {
        let (a, b) = (s * seg, ((s + 1) * seg).min(t));
        if n_seg > 1 {
            let mut dl = checkpoints[s].clone();
            back.resize((b - a) * n, 0);
            sweep(a, b, &mut dl, Some(&mut back), &mut table)?;
        }
        for f in (a..b).rev() {
            path[f] = state;
            if f > 0 {
                let k = back[(f - a) * n + state] as usize;
                match preds[state].get(k) {
                    Some(&(i, _)) => state = i,
                    None => return Ok(None),
                }
            }
        }
    }
    Ok(Some(Decoded {
        logprob: best,
        path,
    }))
}

/// Most back-pointer entries [`decode_beam`] keeps (8 bytes each) before it gives up.
const BEAM_BACK_MAX: usize = 1 << 27;

/// Viterbi of a sparse HMM with beam pruning: per frame only the states within `beam` nats
/// of the best are kept, and densities are evaluated only for the successors of those
/// ([`crate::emission::Emissions::log_pdf`]). `succ[i]` = (j, ln p_ij). Back-pointers are
/// (state, predecessor) pairs of the kept states only: memory O(T x kept), refused with an
/// error beyond 2^27 entries (use exact decoding, which checkpoints). Equals
/// [`decode_long`] whenever the best path never falls out of the beam.
pub fn decode_beam(
    log_start: &[f64],
    succ: &[Vec<(usize, f64)>],
    em: &crate::emission::Emissions,
    data: &[f64],
    t: usize,
    beam: f64,
    stop: &dyn crate::interrupt::Interrupt,
) -> crate::Result<Option<Decoded>> {
    let n = succ.len();
    if t == 0 || n == 0 {
        return Ok(None);
    }
    let d = em.dim();
    let mut delta = vec![f64::NEG_INFINITY; n];
    let mut next = vec![f64::NEG_INFINITY; n];
    let mut pred = vec![u32::MAX; n];
    let mut alive: Vec<usize> = Vec::new();
    let mut touched: Vec<usize> = Vec::new();
    let mut back: Vec<(u32, u32)> = Vec::new();
    let mut back_start: Vec<usize> = Vec::with_capacity(t + 1);
    let x0 = &data[..d];
    for (j, &s0) in log_start.iter().enumerate() {
        if s0 > f64::NEG_INFINITY {
            delta[j] = s0 + em.log_pdf(j, x0);
            alive.push(j);
        }
    }
    prune(&mut alive, &mut delta, beam);
    back_start.push(0);
    back.extend(alive.iter().map(|&j| (j as u32, u32::MAX)));
    for f in 1..t {
        if f % 4096 == 0 {
            crate::interrupt::check(stop)?;
        }
        touched.clear();
        for &i in &alive {
            let di = delta[i];
            for &(j, lp) in &succ[i] {
                let v = di + lp;
                if next[j] == f64::NEG_INFINITY {
                    if v == f64::NEG_INFINITY {
                        continue;
                    }
                    touched.push(j);
                }
                // ties: the lower predecessor, as in the exact decoder's ordered scan
                if v > next[j] || (v == next[j] && (i as u32) < pred[j]) {
                    next[j] = v;
                    pred[j] = i as u32;
                }
            }
        }
        for &i in &alive {
            delta[i] = f64::NEG_INFINITY;
        }
        let x = &data[f * d..(f + 1) * d];
        alive.clear();
        for &j in &touched {
            delta[j] = next[j] + em.log_pdf(j, x);
            next[j] = f64::NEG_INFINITY;
            if delta[j] > f64::NEG_INFINITY {
                alive.push(j);
            }
        }
        alive.sort_unstable();
        prune(&mut alive, &mut delta, beam);
        back_start.push(back.len());
        back.extend(alive.iter().map(|&j| (j as u32, pred[j])));
        for &j in &touched {
            pred[j] = u32::MAX;
        }
        if back.len() > BEAM_BACK_MAX {
            return Err(crate::PrimError::ResourceLimit(format!(
                "the beam keeps too many states over {t} frames for its back-pointers; \
                 decode exactly (beam=None), which checkpoints, or narrow the beam"
            )));
        }
        if alive.is_empty() {
            return Ok(None);
        }
    }
    back_start.push(back.len());
    let Some((mut s, best)) =
        alive
            .iter()
            .map(|&j| (j, delta[j]))
            .fold(None, |acc: Option<(usize, f64)>, x| match acc {
                Some(a) if a.1 >= x.1 => Some(a),
                _ => Some(x),
            })
    else {
        return Ok(None);
    };
    if !best.is_finite() {
        return Ok(None);
    }
    let mut path = vec![0usize; t];
    for f in (0..t).rev() {
        path[f] = s;
        if f == 0 {
            break;
        }
        let row = &back[back_start[f]..back_start[f + 1]];
        let k = match row.binary_search_by_key(&(s as u32), |e| e.0) {
            Ok(k) => k,
            Err(_) => return Ok(None),
        };
        s = row[k].1 as usize;
    }
    Ok(Some(Decoded {
        logprob: best,
        path,
    }))
}

/// Drops the alive states more than `beam` nats below the best (and resets their scores).
fn prune(alive: &mut Vec<usize>, delta: &mut [f64], beam: f64) {
    if !beam.is_finite() || alive.is_empty() {
        return;
    }
    let best = alive
        .iter()
        .map(|&e| delta[e])
        .fold(f64::NEG_INFINITY, f64::max);
    alive.retain(|&e| {
        let keep = delta[e] >= best - beam;
        if !keep {
            delta[e] = f64::NEG_INFINITY;
        }
        keep
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Enumerates every state path: the reference for tiny models.
    fn brute_force(start: &[f64], logp: &[Vec<f64>], log_b: &[f64], t: usize) -> f64 {
        let n = start.len();
        let mut best = f64::NEG_INFINITY;
        let total = n.pow(t as u32);
        for code in 0..total {
            let mut c = code;
            let path: Vec<usize> = (0..t)
                .map(|_| {
                    let s = c % n;
                    c /= n;
                    s
                })
                .collect();
            let mut v = start[path[0]] + log_b[path[0]];
            for f in 1..t {
                v += logp[path[f - 1]][path[f]] + log_b[f * n + path[f]];
            }
            best = best.max(v);
        }
        best
    }

    proptest! {
        #[test]
        fn equals_brute_force(
            n in 1usize..4,
            t in 1usize..6,
            seed in prop::collection::vec(0.0f64..1.0, 64),
            mask in prop::collection::vec(any::<bool>(), 16),
        ) {
            // random sparse model: some transitions removed, rows renormalised
            let mut logp = vec![vec![f64::NEG_INFINITY; n]; n];
            let mut k = 0;
            for i in 0..n {
                let mut row: Vec<f64> = (0..n).map(|j| {
                    k += 1;
                    if j == i || mask[(i * n + j) % 16] { seed[k % 64] + 0.05 } else { 0.0 }
                }).collect();
                let s: f64 = row.iter().sum();
                for v in &mut row { *v /= s; }
                for j in 0..n { if row[j] > 0.0 { logp[i][j] = row[j].ln(); } }
            }
            let start: Vec<f64> = (0..n).map(|i| if i == 0 || mask[i] { -(n as f64).ln() } else { f64::NEG_INFINITY }).collect();
            let log_b: Vec<f64> = (0..t * n).map(|i| -5.0 * seed[(i * 7 + 3) % 64]).collect();
            let preds: Vec<Vec<(usize, f64)>> = (0..n).map(|j| (0..n).filter(|&i| logp[i][j].is_finite()).map(|i| (i, logp[i][j])).collect()).collect();
            let lat = Lattice { log_start: &start, preds: &preds, log_b: &log_b, n_base: n, map: None, accept: None };
            let bf = brute_force(&start, &logp, &log_b, t);
            match viterbi(&lat, t) {
                Some(d) => {
                    prop_assert!((d.logprob - bf).abs() < 1e-9, "{} vs {}", d.logprob, bf);
                    // the returned path achieves the returned score
                    let mut v = start[d.path[0]] + log_b[d.path[0]];
                    for f in 1..t { v += logp[d.path[f-1]][d.path[f]] + log_b[f * n + d.path[f]]; }
                    prop_assert!((v - d.logprob).abs() < 1e-9);
                }
                None => prop_assert!(bf == f64::NEG_INFINITY),
            }
        }
    }

    #[test]
    fn trie_decoding_only_returns_valid_paths() {
        // HMM: 0 -> 1 -> 2 and 0 -> 3; valid paths [0,1] and [0,3]; data favours 0,1,2.
        let rows = vec![
            vec![(0, 0.5), (1, 0.25), (3, 0.25)],
            vec![(1, 0.5), (2, 0.5)],
            vec![(2, 1.0)],
            vec![(3, 1.0)],
        ];
        let log_start = vec![0.0, f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        let t = 3;
        let mut log_b = vec![-10.0; t * 4];
        log_b[0] = 0.0; // frame 0 in state 0
        log_b[4 + 1] = 0.0; // frame 1 in state 1
        log_b[8 + 2] = 0.0; // frame 2 in state 2 (invalid: no path ends in 2)
        let trie = PathTrie::new(&[vec![0, 1], vec![0, 3]]);
        let (which, d) = trie.decode(&log_start, &rows, &log_b, 4, t).unwrap();
        assert_eq!(which, 0);
        assert_eq!(d.path, vec![0, 1, 1]);
    }

    proptest! {
        /// The lazy decoder with an unbounded beam equals the table-based one.
        #[test]
        fn lazy_equals_table(
            seed in prop::collection::vec(0.0f64..1.0, 64),
            t in 1usize..12,
        ) {
            // chain model 0->1->2->3 with a branch 1->4; paths [0,1,2,3], [0,1,4], [0,1]
            let rows = vec![
                vec![(0, 0.6), (1, 0.4)],
                vec![(1, 0.5), (2, 0.3), (4, 0.2)],
                vec![(2, 0.7), (3, 0.3)],
                vec![(3, 1.0)],
                vec![(4, 1.0)],
            ];
            let start = vec![0.0, f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
            let log_b: Vec<f64> = (0..t * 5).map(|i| -10.0 * seed[(i * 13 + 5) % 64]).collect();
            let trie = PathTrie::new(&[vec![0, 1, 2, 3], vec![0, 1, 4], vec![0, 1]]);
            let a = trie.decode(&start, &rows, &log_b, 5, t);
            let mut emit = |f: usize, b: usize| log_b[f * 5 + b];
            let b = trie.decode_lazy(&start, &rows, 5, t, &mut emit, f64::INFINITY);
            match (a, b) {
                (None, None) => {}
                (Some((wa, da)), Some((wb, db))) => {
                    prop_assert!((da.logprob - db.logprob).abs() < 1e-9);
                    prop_assert_eq!(wa, wb);
                    prop_assert_eq!(da.path, db.path);
                }
                (x, y) => prop_assert!(false, "{:?} vs {:?}", x, y),
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// The compiled decoder (batched emissions, bit back-pointers) equals the trie
        /// decoder on the model's own emission table, exactly and with an unbounded beam.
        #[test]
        fn compiled_decoder_equals_the_reference(seed in 0u64..1000, t in 2usize..80) {
            use crate::fit::{fit, FitConfig};
            use crate::hmm::MergeRule;
            use crate::seq::Seq;
            let mut rng = crate::rng::SplitMix64::new(seed);
            let ends = [(6.0, 2.0), (5.0, -3.0), (2.0, 5.0)];
            let data: Vec<Vec<f64>> = (0..5)
                .map(|k| {
                    let e = ends[k % 3];
                    let per = 30 + 3 * k;
                    (0..2 * per)
                        .flat_map(|i| {
                            let (a, b) = if i < per {
                                (3.0 * i as f64 / per as f64, 0.0)
                            } else {
                                let u = (i - per) as f64 / per as f64;
                                (3.0 + u * (e.0 - 3.0), u * e.1)
                            };
                            [a + 0.03 * rng.normal(), b + 0.03 * rng.normal()]
                        })
                        .collect()
                })
                .collect();
            let seqs: Vec<Seq> = data.iter().map(|x| Seq::new(x, x.len() / 2, 2).unwrap()).collect();
            let cfg = FitConfig {
                cover: crate::covering::test_config(1.0, 0.2),
                theta: None,
                rule: MergeRule::Fusion,
                online: false,
            };
            let f = fit(&seqs, &cfg).unwrap();
            let dec = PathDecoder::new(&f.model, &f.paths).unwrap();
            let target = ends[(seed % 3) as usize];
            let x: Vec<f64> = (0..t).flat_map(|i| {
                let u = i as f64 / t as f64;
                [target.0 * u + 0.5 * rng.normal(), target.1 * u * u + 0.5 * rng.normal()]
            }).collect();
            let trie = PathTrie::new(&f.paths);
            let log_b = f.model.log_emissions(&x, t);
            let rows = f.model.transition_rows();
            let reference = trie.decode(&f.model.log_start(), &rows, &log_b, f.model.n_states(), t);
            let sq = crate::seq::Seq::new(&x, t, 2).unwrap();
            let decode = |b: f64| dec.decode(sq, Beam::new(b).unwrap()).unwrap();
            for got in [decode(f64::INFINITY), decode(1e300)] {
                match (&reference, got) {
                    (None, None) => {}
                    (Some((wa, da)), Some((wb, db))) => {
                        prop_assert!((da.logprob - db.logprob).abs() <= 1e-9 * (1.0 + da.logprob.abs()));
                        prop_assert_eq!(*wa, wb);
                        prop_assert_eq!(&da.path, &db.path);
                    }
                    (a, b) => prop_assert!(false, "{:?} vs {:?}", a, b),
                }
            }
        }
    }

    #[test]
    fn the_prior_decides_between_equally_likely_paths() {
        // 0 -> 1 and 0 -> 2 with equal probabilities; states 1 and 2 emit identically
        let rows = vec![
            vec![(0, 0.5), (1, 0.25), (2, 0.25)],
            vec![(1, 1.0)],
            vec![(2, 1.0)],
        ];
        let start = vec![0.0, f64::NEG_INFINITY, f64::NEG_INFINITY];
        let t = 4;
        let log_b = vec![-1.0; t * 3];
        let trie = PathTrie::new(&[vec![0, 1], vec![0, 2]]);
        let w = trie.weights(&start, &rows, 3).unwrap();
        for (prior, want) in [
            ([0.9f64.ln(), 0.1f64.ln()], 0),
            ([0.1f64.ln(), 0.9f64.ln()], 1),
        ] {
            let (which, d) = trie
                .viterbi_table_prior(&w, &log_b, 3, &trie.base, t, Some(&prior))
                .unwrap();
            assert_eq!(which, want);
            let mut emit = |f: usize, b: usize| log_b[f * 3 + b];
            let (lw, ld) = trie
                .viterbi_lazy_prior(&w, 3, t, &mut emit, f64::INFINITY, Some(&prior))
                .unwrap();
            assert_eq!(lw, want);
            // the returned score is the likelihood, without the prior
            assert!((d.logprob - ld.logprob).abs() < 1e-12);
            let (_, plain) = trie.viterbi_table(&w, &log_b, 3, &trie.base, t).unwrap();
            assert!((d.logprob - plain.logprob).abs() < 1e-12);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(16))]
        /// The long-sequence decoder equals the table Viterbi, with one pass or checkpointed.
        #[test]
        fn long_decoder_equals_the_table_viterbi(seed in 0u64..500, t in 1usize..700) {
            use crate::fit::{fit, FitConfig};
            use crate::hmm::MergeRule;
            use crate::seq::Seq;
            let mut rng = crate::rng::SplitMix64::new(seed);
            let data: Vec<Vec<f64>> = (0..4)
                .map(|k| {
                    (0..60)
                        .flat_map(|i| {
                            let u = i as f64 / 60.0;
                            [5.0 * u + 0.05 * rng.normal(), (k as f64 - 1.5) * u * u + 0.05 * rng.normal()]
                        })
                        .collect()
                })
                .collect();
            let seqs: Vec<Seq> = data.iter().map(|x| Seq::new(x, 60, 2).unwrap()).collect();
            let cfg = FitConfig {
                cover: crate::covering::test_config(0.7, 0.2),
                theta: None,
                rule: MergeRule::Fusion,
                online: false,
            };
            let model = fit(&seqs, &cfg).unwrap().model;
            let x: Vec<f64> = (0..t)
                .flat_map(|i| {
                    let u = (i % 80) as f64 / 80.0;
                    [5.0 * u + 0.3 * rng.normal(), u + 0.3 * rng.normal()]
                })
                .collect();
            let preds = model.log_predecessors();
            let start = model.log_start();
            let log_b = model.log_emissions(&x, t);
            let lat = Lattice { log_start: &start, preds: &preds, log_b: &log_b, n_base: model.n_states(), map: None, accept: None };
            let want = viterbi(&lat, t);
            let em = crate::emission::Emissions::new(&model);
            let never = crate::interrupt::Never;
            for budget in [usize::MAX, 64, 1] {
                let got = decode_long_budget(&start, &preds, &em, &x, t, &never, budget).unwrap();
                match (&want, &got) {
                    (None, None) => {}
                    (Some(a), Some(b)) => {
                        prop_assert_eq!(a.logprob.to_bits(), b.logprob.to_bits());
                        prop_assert_eq!(&a.path, &b.path);
                    }
                    _ => prop_assert!(false, "{:?} vs {:?}", want.is_some(), got.is_some()),
                }
            }
        }
    }

    #[test]
    fn beam_decoder_with_a_wide_beam_equals_the_exact_one() {
        use crate::fit::{fit, FitConfig};
        use crate::hmm::MergeRule;
        use crate::seq::Seq;
        let mut rng = crate::rng::SplitMix64::new(9);
        let data: Vec<Vec<f64>> = (0..4)
            .map(|k| {
                (0..60)
                    .flat_map(|i| {
                        let u = i as f64 / 60.0;
                        [
                            5.0 * u + 0.05 * rng.normal(),
                            (k as f64 - 1.5) * u * u + 0.05 * rng.normal(),
                        ]
                    })
                    .collect()
            })
            .collect();
        let seqs: Vec<Seq> = data.iter().map(|x| Seq::new(x, 60, 2).unwrap()).collect();
        let cfg = FitConfig {
            cover: crate::covering::test_config(0.7, 0.2),
            theta: None,
            rule: MergeRule::Fusion,
            online: false,
        };
        let model = fit(&seqs, &cfg).unwrap().model;
        let em = crate::emission::Emissions::new(&model);
        let preds = model.log_predecessors();
        let mut succ = vec![Vec::new(); model.n_states()];
        for (j, p) in preds.iter().enumerate() {
            for &(i, lp) in p {
                succ[i].push((j, lp));
            }
        }
        let never = crate::interrupt::Never;
        for x in &data {
            let exact = decode_long(&model.log_start(), &preds, &em, x, 60, &never).unwrap();
            let wide = decode_beam(&model.log_start(), &succ, &em, x, 60, 1e6, &never).unwrap();
            let (a, b) = (exact.unwrap(), wide.unwrap());
            assert_eq!(a.path, b.path);
            assert!((a.logprob - b.logprob).abs() < 1e-9);
        }
    }

    #[test]
    fn collapse_removes_repeats() {
        assert_eq!(collapse(&[1, 1, 2, 2, 2, 3, 1]), vec![1, 2, 3, 1]);
    }
}
