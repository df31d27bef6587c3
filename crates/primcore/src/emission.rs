//! Log emission densities of all states of a model, in batches over frames: the hot loop of
//! every decoder.
//!
//! Each Gaussian component is stored flat as its mean, the inverse of its Cholesky factor
//! W = L^-1 (lower triangular, packed by rows) and a bias ln(weight) + log-normaliser, so
//! that ln N(x) = bias - |W (x - mu)|^2 / 2 costs d subtractions and d(d+3)/2 + 1
//! multiply-adds (fused where the CPU has FMA), and no division: the triangular form.
//! For d >= 3 the same density is expanded into one dot product of d(d+3)/2 features of the
//! frame, shared by all states (module `quad`), and a table becomes a matrix product
//! computed with 8 states x 6 frames of sums in registers; models whose states lie too far
//! from the centre relative to their spread for the expansion's rounding, and frames beyond
//! its range, keep the triangular form (see module `quad` for the bound).
//! In the triangular form, for d <= 4 a frame's row is computed in place, vectorised over
//! states (4 states per lane group, their parameters side by side). For larger d, tables
//! are filled state by state over blocks of frames transposed to one array per dimension
//! (the block's frames stay in L1), vectorised over frames: lane groups held in registers
//! for d = 5, 6, and for larger d lane groups of 32 frames whose differences x - mu are
//! computed once (see [`Emissions::fill_columns`]); the results are written back to
//! frame-major rows in 4 x 4 squares. Every variant of a form computes the same sums in the
//! same order, each multiply-add one `mul_add` (one rounding), and the form depends on the
//! model and the frame only, so the values do not depend on the kernel or the CPU. Cost
//! O(t N d^2); memory O(N d^2) for the parameters.

use std::borrow::Cow;
use std::sync::OnceLock;

use crate::hmm::Model;

mod quad;

const BLOCK: usize = 128;
/// States per tile of [`Emissions::fill_columns`] (one cache line of output per frame).
const GROUP: usize = 8;
/// Frames per lane group of the kernel for d > 6: eight AVX2 vectors, eight independent
/// chains of multiply-adds, enough to cover the latency of FMA on two pipes (32 frames
/// instead of 16: 146 -> 129 us for 256 frames of 100 9-D states).
const DYN_LANES: usize = 32;

/// Precomputed emission parameters of a model's states.
#[derive(Debug, Clone)]
pub struct Emissions {
    d: usize,
    n: usize,
    /// Components of state j: `comp_start[j]..comp_start[j + 1]`.
    comp_start: Vec<usize>,
    mean: Vec<f64>,
    /// Packed lower-triangular W per component, d(d+1)/2 values.
    w: Vec<f64>,
    bias: Vec<f64>,
    /// For d <= 4: the parameters of the columns last laid out by lane group (a decoder
    /// asks for the same columns at every call), so that a call does not lay them out
    /// again (about 5 us for 716 states, as much as 10 frames of their emissions).
    by_state: OnceLock<ByState>,
    /// For d >= 3, the expanded form of every component (module `quad`), unless some
    /// component's spread is too large for it.
    quad: Option<quad::Quad>,
    /// The expanded form's columns last laid out by tiles (as `by_state`).
    quad_tiles: OnceLock<quad::QuadTiles>,
}

/// A frame prepared for [`Emissions::log_pdf_batch`] (reused from frame to frame).
#[derive(Debug, Clone, Default)]
pub struct Frame {
    phi: Vec<f64>,
    expanded: bool,
}

/// The parameters of a list of columns laid out for the by-state kernel: 4 states per lane
/// group (means, packed weights and biases side by side), and the mixture states, which
/// the kernel computes one by one.
#[derive(Debug, Clone)]
struct Lanes<const D: usize, const T: usize> {
    cols: Vec<usize>,
    mu: Vec<[[f64; 4]; D]>,
    w: Vec<[[f64; 4]; T]>,
    bias: Vec<[f64; 4]>,
    /// (position in the columns, state)
    mixtures: Vec<(usize, usize)>,
}

/// [`Lanes`] for each dimension the by-state kernel takes.
#[derive(Debug, Clone)]
enum ByState {
    D1(Lanes<1, 1>),
    D2(Lanes<2, 3>),
    D3(Lanes<3, 6>),
    D4(Lanes<4, 10>),
}

/// The layout of the columns `cols` kept in `cell` when it was made for them (a decoder
/// asks for the same columns at every call, the first call's layout is kept), else one
/// made for this call by `build`.
fn layout<'a, T: Clone>(
    cell: &'a OnceLock<T>,
    cols: &[usize],
    cols_of: impl Fn(&T) -> &[usize],
    build: impl Fn() -> T,
) -> Cow<'a, T> {
    let kept = cell.get_or_init(&build);
    if cols_of(kept) == cols {
        Cow::Borrowed(kept)
    } else {
        Cow::Owned(build())
    }
}

/// Writes the `GROUP x m` tile (row r: state r of a group, BLOCK frames) into the rows of
/// `out` (frame f at `out[f * n..]`, the group's states contiguous) in 4 x 4 squares, so
/// loads and stores stay whole vectors instead of one value per state and frame.
#[inline(always)]
fn transpose_tile(tile: &[f64], m: usize, out: &mut [f64], n: usize) {
    let whole = m / 4 * 4;
    for f in (0..whole).step_by(4) {
        for r in (0..GROUP).step_by(4) {
            let mut sq = [[0.0f64; 4]; 4];
            for (rr, row) in sq.iter_mut().enumerate() {
                row.copy_from_slice(&tile[(r + rr) * BLOCK + f..(r + rr) * BLOCK + f + 4]);
            }
            for ff in 0..4 {
                let dst = &mut out[(f + ff) * n + r..(f + ff) * n + r + 4];
                for rr in 0..4 {
                    dst[rr] = sq[rr][ff];
                }
            }
        }
    }
    for f in whole..m {
        for r in 0..GROUP {
            out[f * n + r] = tile[r * BLOCK + f];
        }
    }
}

/// Whether the CPU has AVX2 and FMA (detected once; later calls read a cached flag).
#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// Whether the CPU has AVX-512F besides AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx512_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx512f") && has_avx2_fma()
}

/// |W (x - mu)|^2 for a packed lower-triangular W.
#[inline(always)]
fn maha<const D: usize>(x: &[f64], mu: &[f64], w: &[f64]) -> f64 {
    let mut diff = [0.0f64; D];
    for k in 0..D {
        diff[k] = x[k] - mu[k];
    }
    let mut acc = 0.0;
    let mut off = 0;
    for i in 0..D {
        let mut z = w[off] * diff[0];
        for k in 1..=i {
            z = w[off + k].mul_add(diff[k], z);
        }
        off += i + 1;
        acc = if i == 0 { z * z } else { z.mul_add(z, acc) };
    }
    acc
}

#[inline(always)]
fn maha_dyn(x: &[f64], mu: &[f64], w: &[f64]) -> f64 {
    let d = mu.len();
    let mut acc = 0.0;
    let mut off = 0;
    for i in 0..d {
        let mut z = w[off] * (x[0] - mu[0]);
        for k in 1..=i {
            z = w[off + k].mul_add(x[k] - mu[k], z);
        }
        off += i + 1;
        acc = if i == 0 { z * z } else { z.mul_add(z, acc) };
    }
    acc
}

/// |W (x - mu)|^2 of `L` lanes at once from their differences x - mu (`diff[k]`, dimension
/// k) and the packed rows of W (`w(k)`: weight k of every lane), with the sums of [`maha`]
/// in its order; each starts from its first term, not from 0.0 + it: the same bits (only
/// -0.0 + 0.0 differs, and a square is never -0.0), one add fewer per term.
// the index loop over k: with the iterator form clippy suggests, a one-thread decode of a
// 6-D sequence took 20 % longer (47.7-48.6 against 38.3-44.6 ms, 116 states, 10^5 frames)
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn maha_lanes<const D: usize, const L: usize, const F: usize>(
    w: impl Fn(usize) -> [f64; L],
    diff: &[[[f64; L]; D]; F],
) -> [[f64; L]; F] {
    let mut q = [[0.0f64; L]; F];
    let mut off = 0;
    for i in 0..D {
        let w0 = w(off);
        let mut z = [[0.0f64; L]; F];
        for f in 0..F {
            for l in 0..L {
                z[f][l] = w0[l] * diff[f][0][l];
            }
        }
        for k in 1..=i {
            let wk = w(off + k);
            for f in 0..F {
                for l in 0..L {
                    z[f][l] = wk[l].mul_add(diff[f][k][l], z[f][l]);
                }
            }
        }
        off += i + 1;
        for f in 0..F {
            for l in 0..L {
                q[f][l] = if i == 0 {
                    z[f][l] * z[f][l]
                } else {
                    z[f][l].mul_add(z[f][l], q[f][l])
                };
            }
        }
    }
    q
}

/// ln N of `F` frames `x` under the `L` states of one lane group (means `mu[k]`, packed
/// weights `w[k]` and biases of the group's states side by side): [`maha_lanes`]'s sums.
#[inline(always)]
fn group_lanes<const D: usize, const T: usize, const L: usize, const F: usize>(
    x: &[[f64; D]; F],
    mu: &[[f64; L]; D],
    w: &[[f64; L]; T],
    bias: &[f64; L],
) -> [[f64; L]; F] {
    let mut diff = [[[0.0f64; L]; D]; F];
    for ff in 0..F {
        for k in 0..D {
            for l in 0..L {
                diff[ff][k][l] = x[ff][k] - mu[k][l];
            }
        }
    }
    let q = maha_lanes::<D, L, F>(|k| w[k], &diff);
    let mut v = [[0.0f64; L]; F];
    for ff in 0..F {
        for l in 0..L {
            v[ff][l] = (-0.5f64).mul_add(q[ff][l], bias[l]);
        }
    }
    v
}

impl ByState {
    fn cols(&self) -> &[usize] {
        match self {
            ByState::D1(l) => &l.cols,
            ByState::D2(l) => &l.cols,
            ByState::D3(l) => &l.cols,
            ByState::D4(l) => &l.cols,
        }
    }
}

impl Emissions {
    /// Precomputes the parameters of every state of `model`. O(N d^3).
    pub fn new(model: &Model) -> Self {
        let d = model.d;
        let tri = d * (d + 1) / 2;
        let mut e = Emissions {
            d,
            n: model.states.len(),
            comp_start: vec![0],
            mean: Vec::new(),
            w: Vec::with_capacity(model.states.len() * tri),
            bias: Vec::new(),
            by_state: OnceLock::new(),
            quad: None,
            quad_tiles: OnceLock::new(),
        };
        for s in &model.states {
            let total: f64 = s.components.iter().map(|c| c.0).sum();
            for (wt, g) in &s.components {
                e.mean.extend_from_slice(g.mean());
                let l = g.chol_factor();
                // W = L^-1 by forward substitution on the unit vectors, row by row
                let mut inv = vec![0.0f64; d * d];
                for col in 0..d {
                    for i in col..d {
                        let mut v = if i == col { 1.0 } else { 0.0 };
                        for k in col..i {
                            v -= l[i * d + k] * inv[k * d + col];
                        }
                        inv[i * d + col] = v / l[i * d + i];
                    }
                }
                for i in 0..d {
                    e.w.extend_from_slice(&inv[i * d..i * d + i + 1]);
                }
                let lw = if s.components.len() == 1 {
                    0.0
                } else {
                    (wt / total).ln()
                };
                e.bias.push(lw + g.log_norm());
            }
            e.comp_start.push(e.bias.len());
        }
        e.quad = quad::Quad::build(d, &e.mean, &e.w, &e.bias);
        e
    }

    /// The same emissions in the triangular form only, for comparing the two forms
    /// (benchmarks, tests): the values agree to rounding, not to the bit.
    pub fn triangular(mut self) -> Self {
        self.quad = None;
        self.quad_tiles = OnceLock::new();
        self
    }

    /// Whether the tables are computed in the expanded form (module `quad`).
    pub fn expanded(&self) -> bool {
        self.quad.is_some()
    }

    /// State j's component when it has one, else `None` (a mixture).
    #[inline]
    fn single(&self, j: usize) -> Option<usize> {
        let c = self.comp_start[j];
        (self.comp_start[j + 1] == c + 1).then_some(c)
    }

    pub fn n_states(&self) -> usize {
        self.n
    }

    pub fn dim(&self) -> usize {
        self.d
    }

    #[inline(always)]
    fn comp(&self, c: usize, x: &[f64]) -> f64 {
        if let Some(v) = self.quad.as_ref().and_then(|q| q.value(c, x)) {
            return v;
        }
        let d = self.d;
        let tri = d * (d + 1) / 2;
        let (mu, w) = (
            &self.mean[c * d..(c + 1) * d],
            &self.w[c * tri..(c + 1) * tri],
        );
        let m = match d {
            1 => maha::<1>(x, mu, w),
            2 => maha::<2>(x, mu, w),
            3 => maha::<3>(x, mu, w),
            4 => maha::<4>(x, mu, w),
            _ => maha_dyn(x, mu, w),
        };
        (-0.5f64).mul_add(m, self.bias[c])
    }

    /// ln b_j(x) for one state and one frame (length d). O(c d^2). The bits of the tables of
    /// [`Self::fill_columns`].
    #[inline]
    pub fn log_pdf(&self, j: usize, x: &[f64]) -> f64 {
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2_fma() {
                // SAFETY: the running CPU supports AVX2 and FMA (checked just above).
                return unsafe { self.log_pdf_fma(j, x) };
            }
        }
        self.log_pdf_impl(j, x)
    }

    /// [`Self::log_pdf`] compiled with FMA (without it, each `mul_add` is a library call);
    /// never inlined, so that the table kernels, which call it for mixture states, keep
    /// their registers for their own loops.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline(never)]
    unsafe fn log_pdf_fma(&self, j: usize, x: &[f64]) -> f64 {
        self.log_pdf_impl(j, x)
    }

    #[inline(always)]
    fn log_pdf_impl(&self, j: usize, x: &[f64]) -> f64 {
        self.state_of(j, |c| self.comp(c, x))
    }

    /// ln b_j from its components' ln N (`comp(c)`): the one component's, or the
    /// log-sum-exp of a mixture's.
    #[inline(always)]
    fn state_of(&self, j: usize, comp: impl Fn(usize) -> f64) -> f64 {
        let (a, b) = (self.comp_start[j], self.comp_start[j + 1]);
        if b == a + 1 {
            return comp(a);
        }
        let mut best = f64::NEG_INFINITY;
        let mut vals = [0.0f64; 8];
        let mut heap = Vec::new();
        let v: &mut [f64] = if b - a <= 8 {
            &mut vals[..b - a]
        } else {
            heap.resize(b - a, 0.0);
            &mut heap
        };
        for (k, c) in (a..b).enumerate() {
            v[k] = comp(c);
            best = best.max(v[k]);
        }
        if best == f64::NEG_INFINITY {
            return best;
        }
        best + v.iter().map(|&u| (u - best).exp()).sum::<f64>().ln()
    }

    /// Prepares frame `x` for [`Self::log_pdf_batch`]: in the expanded form its features,
    /// computed once for all the states asked about it (decoders that evaluate only some
    /// states per frame, such as beams). O(d^2).
    pub fn prepare(&self, x: &[f64], frame: &mut Frame) {
        frame.expanded = self
            .quad
            .as_ref()
            .is_some_and(|q| q.prepare(x, &mut frame.phi));
    }

    /// [`Self::log_pdf`] of each of `states` at the frame `x` prepared in `frame`
    /// ([`Self::prepare`]), into `out` (as long): the same bits, a state costing only its dot
    /// product. In the
    /// expanded form, single-Gaussian states go four at a time, their dot products
    /// interleaved (one state's is a chain of d(d+3)/2 dependent multiply-adds: alone it
    /// waits on their latency).
    pub fn log_pdf_batch(&self, states: &[usize], x: &[f64], frame: &Frame, out: &mut [f64]) {
        if let (Some(q), true) = (&self.quad, frame.expanded) {
            #[cfg(target_arch = "x86_64")]
            {
                if has_avx2_fma() {
                    // SAFETY: the running CPU supports AVX2 and FMA (checked just above).
                    unsafe { self.batch_fma(q, states, &frame.phi, out) };
                    return;
                }
            }
            self.batch_impl(q, states, &frame.phi, out);
            return;
        }
        for (v, &j) in out.iter_mut().zip(states) {
            *v = self.log_pdf(j, x);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline(never)]
    unsafe fn batch_fma(&self, q: &quad::Quad, states: &[usize], phi: &[f64], out: &mut [f64]) {
        self.batch_impl(q, states, phi, out)
    }

    #[inline(always)]
    fn batch_impl(&self, q: &quad::Quad, states: &[usize], phi: &[f64], out: &mut [f64]) {
        let single = |j| self.single(j);
        let mut k = 0;
        while k < states.len() {
            if k + 4 <= states.len() {
                let s = [states[k], states[k + 1], states[k + 2], states[k + 3]];
                if let [Some(a), Some(b), Some(c), Some(e)] = s.map(single) {
                    out[k..k + 4].copy_from_slice(&q.dot4([a, b, c, e], phi));
                    k += 4;
                    continue;
                }
            }
            out[k] = self.state_of(states[k], |c| q.dot(c, phi));
            k += 1;
        }
    }

    /// Fills `out` (row-major `t x cols.len()`) with ln b_j(x_f) for the states `cols`.
    /// In the expanded form (module `quad`) when the model has it (d >= 3; the whole tiles
    /// in AVX2 and FMA where the CPU has them). In the triangular form,
    /// for d <= 4 row by row, vectorised over states (`fill_by_state`); otherwise
    /// on blocks of frames transposed to one array per dimension, so the loop over the
    /// block's frames for one Gaussian is straight-line arithmetic the compiler vectorises;
    /// states are done in groups of `GROUP` whose results are written back as contiguous
    /// pieces of the output rows.
    ///
    /// On x86-64 CPUs with AVX2 and FMA the same code runs compiled for them (4 doubles per
    /// vector instead of SSE2's 2, one instruction per multiply-add), and the triangular
    /// form for d = 5, 6 on CPUs with AVX-512F with 8-frame vectors. Every multiply-add is
    /// written as [`f64::mul_add`], one rounding, so the results are the same bits on every
    /// CPU: where the hardware has no FMA (x86-64 before 2013), a library routine computes
    /// it exactly rounded in software, much more slowly.
    pub fn fill_columns(&self, data: &[f64], t: usize, cols: &[usize], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if self.quad.is_none() && (5..=6).contains(&self.d) && has_avx512_fma() {
                // SAFETY: the running CPU supports AVX-512F, AVX2 and FMA (checked just above).
                unsafe { self.fill_columns_avx512(data, t, cols, out) };
                return;
            }
            if has_avx2_fma() {
                // SAFETY: the running CPU supports AVX2 and FMA (checked just above).
                unsafe { self.fill_columns_avx2(data, t, cols, out) };
                return;
            }
        }
        self.fill_columns_impl::<false, false>(data, t, cols, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn fill_columns_avx2(&self, data: &[f64], t: usize, cols: &[usize], out: &mut [f64]) {
        self.fill_columns_impl::<false, true>(data, t, cols, out)
    }

    /// [`Self::fill_columns`] for d = 5, 6 with the block kernel of 8-frame AVX-512 vectors.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn fill_columns_avx512(&self, data: &[f64], t: usize, cols: &[usize], out: &mut [f64]) {
        self.fill_columns_impl::<true, true>(data, t, cols, out)
    }

    #[inline(always)]
    fn fill_columns_impl<const WIDE: bool, const AVX2: bool>(
        &self,
        data: &[f64],
        t: usize,
        cols: &[usize],
        out: &mut [f64],
    ) {
        if let Some(q) = &self.quad {
            let build = || quad::QuadTiles::new(q, cols, |j| self.single(j));
            let tiles = layout(&self.quad_tiles, cols, |l| &l.cols, build);
            quad::fill::<AVX2>(q, &tiles, data, t, out, |j, x| self.log_pdf(j, x));
            return;
        }
        if self.d <= 4 {
            let lanes = layout(&self.by_state, cols, ByState::cols, || {
                self.by_state_of(cols)
            });
            match &*lanes {
                ByState::D1(l) => self.fill_by_state::<1, 1, 1>(l, data, t, out),
                ByState::D2(l) => self.fill_by_state::<2, 3, 4>(l, data, t, out),
                ByState::D3(l) => self.fill_by_state::<3, 6, 1>(l, data, t, out),
                ByState::D4(l) => self.fill_by_state::<4, 10, 1>(l, data, t, out),
            }
            return;
        }
        let (d, n) = (self.d, cols.len());
        debug_assert!(data.len() >= t * d && out.len() >= t * n);
        let mut soa = vec![0.0f64; d * BLOCK];
        let mut tile = vec![0.0f64; GROUP * BLOCK];
        let mut diff = vec![[0.0f64; DYN_LANES]; d];
        let mut f0 = 0;
        while f0 < t {
            let f1 = (f0 + BLOCK).min(t);
            let m = f1 - f0;
            for f in 0..m {
                for k in 0..d {
                    soa[k * BLOCK + f] = data[(f0 + f) * d + k];
                }
            }
            for (g, group) in cols.chunks(GROUP).enumerate() {
                for (r, &j) in group.iter().enumerate() {
                    // the whole row of the tile: kernels may fill it in whole lanes
                    let acc = &mut tile[r * BLOCK..(r + 1) * BLOCK];
                    if let Some(c) = self.single(j) {
                        self.block_single::<WIDE>(c, &soa, m, acc, &mut diff);
                    } else {
                        for (f, a) in acc[..m].iter_mut().enumerate() {
                            *a = self.log_pdf(j, &data[(f0 + f) * d..(f0 + f + 1) * d]);
                        }
                    }
                }
                let k0 = g * GROUP;
                let out = &mut out[f0 * n..];
                if group.len() == GROUP {
                    transpose_tile(&tile, m, &mut out[k0..], n);
                } else {
                    for f in 0..m {
                        let row = &mut out[f * n + k0..f * n + k0 + group.len()];
                        for (r, v) in row.iter_mut().enumerate() {
                            *v = tile[r * BLOCK + f];
                        }
                    }
                }
            }
            f0 = f1;
        }
    }

    /// The by-state layout of `cols` (d <= 4). O(N d^2).
    fn by_state_of(&self, cols: &[usize]) -> ByState {
        match self.d {
            1 => ByState::D1(self.lanes_of(cols)),
            2 => ByState::D2(self.lanes_of(cols)),
            3 => ByState::D3(self.lanes_of(cols)),
            _ => ByState::D4(self.lanes_of(cols)),
        }
    }

    fn lanes_of<const D: usize, const T: usize>(&self, cols: &[usize]) -> Lanes<D, T> {
        const L: usize = 4;
        debug_assert!(self.d == D && D * (D + 1) / 2 == T);
        let groups = cols.len().div_ceil(L);
        let mut mu = vec![[[0.0f64; L]; D]; groups];
        let mut w = vec![[[0.0f64; L]; T]; groups];
        let mut bias = vec![[0.0f64; L]; groups];
        let mut mixtures = Vec::new();
        for (s, &j) in cols.iter().enumerate() {
            let (g, l) = (s / L, s % L);
            let Some(c) = self.single(j) else {
                mixtures.push((s, j));
                continue;
            };
            for (lanes, &v) in mu[g].iter_mut().zip(&self.mean[c * D..(c + 1) * D]) {
                lanes[l] = v;
            }
            for (lanes, &v) in w[g].iter_mut().zip(&self.w[c * T..(c + 1) * T]) {
                lanes[l] = v;
            }
            bias[g][l] = self.bias[c];
        }
        Lanes {
            cols: cols.to_vec(),
            mu,
            w,
            bias,
            mixtures,
        }
    }

    /// [`Self::fill_columns`] for d <= 4 (`T` = d(d+1)/2 packed weights), vectorised over
    /// states instead of frames: each frame's row is computed in place, 4 states per lane
    /// group, from parameters laid out by lane group (the means, weights and biases of 4
    /// states side by side). With so few multiply-adds per state, writing a frame-major
    /// block back from frame lanes would cost as much as the arithmetic (measured on AVX2,
    /// ns per state and frame: d = 1 0.58 -> 0.42, d = 2 0.79-1.02 -> 0.62-0.64, d = 3 1.12
    /// -> 0.79, d = 4 1.87-2.05 -> 1.78-1.90; at d = 5 the two were within noise, at d = 6
    /// the frame lanes win, 2.35 against 4.2; end to end the chess stream and a 2-D sequence
    /// of 10^5 frames change by 0-7 %, as the recursion dominates them). The sums are those
    /// of [`maha`], in its order. Mixture states are computed by [`Self::log_pdf`] after
    /// the lanes (their lanes hold placeholders until then).
    ///
    /// `F` frames go through each lane group at once, so its parameters are loaded once for
    /// all of them; the whole groups' values are stored from registers straight into the
    /// rows and the last, partial group apart (before, every group's values went through a
    /// stack copy for the partial case). Measured on AVX2, alternating with the build before
    /// (ns per state and frame, a random model, 256 frames; `cargo bench -p primcore --bench
    /// kernels -- emissions_by_dim`): d = 1 (F = 1) 0.59-0.63 -> 0.26, d = 2 (F = 4)
    /// 0.72-0.76 -> 0.43-0.44, d = 3 (F = 1) 1.06-1.08 -> 0.79-0.82, d = 4 (F = 1) 1.45-1.51
    /// -> 1.04-1.16. Other choices of F measured slower, for d = 4 much slower (F = 2, the
    /// registers spill), and d = 2 with F = 1 slower than before.
    #[inline(always)]
    fn fill_by_state<const D: usize, const T: usize, const F: usize>(
        &self,
        lanes: &Lanes<D, T>,
        data: &[f64],
        t: usize,
        out: &mut [f64],
    ) {
        const L: usize = 4;
        let (mu, w, bias, mixtures) = (&lanes.mu, &lanes.w, &lanes.bias, &lanes.mixtures);
        let n = lanes.cols.len();
        let groups = mu.len();
        let whole = n / L;
        let mut f = 0;
        while f < t {
            let nf = (t - f).min(F);
            let mut x = [[0.0f64; D]; F];
            for (k, xk) in x.iter_mut().enumerate().take(nf) {
                xk.copy_from_slice(&data[(f + k) * D..(f + k + 1) * D]);
            }
            let rows = &mut out[f * n..(f + nf) * n];
            for g in 0..whole {
                let v = group_lanes::<D, T, L, F>(&x, &mu[g], &w[g], &bias[g]);
                for (ff, vf) in v.iter().enumerate().take(nf) {
                    rows[ff * n + g * L..ff * n + g * L + L].copy_from_slice(vf);
                }
            }
            if whole < groups {
                let v = group_lanes::<D, T, L, F>(&x, &mu[whole], &w[whole], &bias[whole]);
                for (ff, vf) in v.iter().enumerate().take(nf) {
                    rows[ff * n + whole * L..(ff + 1) * n].copy_from_slice(&vf[..n - whole * L]);
                }
            }
            for ff in 0..nf {
                for &(s, j) in mixtures {
                    rows[ff * n + s] = self.log_pdf(j, &x[ff]);
                }
            }
            f += nf;
        }
    }

    /// ln N(x_f) of single-Gaussian component `c` for the `m` frames of a transposed block,
    /// into `acc[..m]` (`acc` is a whole tile row of BLOCK frames; beyond `m` it is scratch).
    #[inline(always)]
    fn block_single<const WIDE: bool>(
        &self,
        c: usize,
        soa: &[f64],
        m: usize,
        acc: &mut [f64],
        diff: &mut [[f64; DYN_LANES]],
    ) {
        // measured on AVX2: the differences of a lane group of 4 frames held in registers
        // for d = 5, 6; beyond, the registers spill and eight independent sums over 32
        // frames win (d <= 4 goes by state, see `fill_by_state`)
        #[cfg(target_arch = "x86_64")]
        if WIDE {
            // SAFETY: WIDE is set only by `fill_columns_avx512`, on a CPU with AVX-512F.
            unsafe {
                match self.d {
                    5 => self.block_lanes_avx512::<5, 15>(c, soa, m, acc),
                    6 => self.block_lanes_avx512::<6, 21>(c, soa, m, acc),
                    _ => self.block_lanes_dyn(c, soa, m, acc, diff),
                }
            }
            return;
        }
        match self.d {
            5 => self.block_lanes::<5, 15>(c, soa, m, acc),
            6 => self.block_lanes::<6, 21>(c, soa, m, acc),
            _ => self.block_lanes_dyn(c, soa, m, acc, diff),
        }
    }

    /// [`Self::block_single`] for d > 6: [`Self::block_lanes`] with the dimension known at
    /// run time and lane groups of [`DYN_LANES`] frames, their differences kept in `diff`
    /// (one row per dimension, in L1) and each row of W applied to them: x - mu is computed
    /// once per frame and dimension, and each z_i is eight independent vector sums, so the
    /// adds' latency is hidden.
    #[inline(always)]
    fn block_lanes_dyn(
        &self,
        c: usize,
        soa: &[f64],
        m: usize,
        out: &mut [f64],
        diff: &mut [[f64; DYN_LANES]],
    ) {
        const L: usize = DYN_LANES;
        let d = self.d;
        let tri = d * (d + 1) / 2;
        let mu = &self.mean[c * d..(c + 1) * d];
        let w = &self.w[c * tri..(c + 1) * tri];
        let diff = &mut diff[..d];
        let bias = self.bias[c];
        for (g, dst) in out.chunks_exact_mut(L).take(m.div_ceil(L)).enumerate() {
            let base = g * L;
            for (k, (dk, &mk)) in diff.iter_mut().zip(mu).enumerate() {
                let Some(x) = soa[k * BLOCK + base..].first_chunk::<L>() else {
                    return;
                };
                for l in 0..L {
                    dk[l] = x[l] - mk;
                }
            }
            let mut q = [0.0f64; L];
            let mut off = 0;
            for i in 0..d {
                let row = &w[off..off + i + 1];
                let mut z = [0.0f64; L];
                for l in 0..L {
                    z[l] = row[0] * diff[0][l];
                }
                for (&wk, dk) in row[1..].iter().zip(&diff[1..]) {
                    for l in 0..L {
                        z[l] = wk.mul_add(dk[l], z[l]);
                    }
                }
                off += i + 1;
                for l in 0..L {
                    q[l] = if i == 0 {
                        z[l] * z[l]
                    } else {
                        z[l].mul_add(z[l], q[l])
                    };
                }
            }
            for l in 0..L {
                dst[l] = (-0.5f64).mul_add(q[l], bias);
            }
        }
    }

    /// [`Self::block_single`] for d = 5, 6 (T = d(d+1)/2 packed weights): frames in lanes
    /// of 4, each dimension's differences one vector register, the whole quadratic form in
    /// registers. The block's arrays are padded to whole lanes (BLOCK is a multiple of 4), so
    /// every lane group, the last included, is computed and stored whole: `out` holds whole
    /// lanes (its frames beyond the block's `m` are scratch), which keeps the last steps
    /// (the sum of squares and the store) in vector registers.
    #[inline(always)]
    fn block_lanes<const D: usize, const T: usize>(
        &self,
        c: usize,
        soa: &[f64],
        m: usize,
        out: &mut [f64],
    ) {
        const L: usize = 4;
        let mut mu = [0.0f64; D];
        mu.copy_from_slice(&self.mean[c * D..(c + 1) * D]);
        let mut w = [0.0f64; T];
        w.copy_from_slice(&self.w[c * T..(c + 1) * T]);
        let bias = self.bias[c];
        let lanes = m.div_ceil(L);
        for (g, dst) in out.chunks_exact_mut(L).take(lanes).enumerate() {
            let base = g * L;
            let mut diff = [[0.0f64; L]; D];
            for k in 0..D {
                let Some(x) = soa[k * BLOCK + base..].first_chunk::<L>() else {
                    return;
                };
                for l in 0..L {
                    diff[k][l] = x[l] - mu[k];
                }
            }
            let [q] = maha_lanes::<D, L, 1>(|k| [w[k]; L], &[diff]);
            for l in 0..L {
                dst[l] = (-0.5f64).mul_add(q[l], bias);
            }
        }
    }

    /// [`Self::block_lanes`] in 8-frame AVX-512 vectors (the same operations in the same
    /// order, so the same bits): the 32 vector registers hold a lane group's differences and
    /// sums, and each weight is a broadcast operand of its multiply-add. Measured on an
    /// Intel Xeon with two 512-bit FMA pipes (256 frames of 116 6-D states): 63 -> 48 us.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[inline]
    unsafe fn block_lanes_avx512<const D: usize, const T: usize>(
        &self,
        c: usize,
        soa: &[f64],
        m: usize,
        out: &mut [f64],
    ) {
        use std::arch::x86_64::*;
        const L: usize = 8;
        let mut mu = [0.0f64; D];
        mu.copy_from_slice(&self.mean[c * D..(c + 1) * D]);
        let mut w = [0.0f64; T];
        w.copy_from_slice(&self.w[c * T..(c + 1) * T]);
        let (half, bias) = (_mm512_set1_pd(-0.5), _mm512_set1_pd(self.bias[c]));
        // BLOCK is a multiple of 8: every lane group is whole (beyond `m`, scratch)
        for (g, dst) in out.chunks_exact_mut(L).take(m.div_ceil(L)).enumerate() {
            let base = g * L;
            let mut diff = [_mm512_setzero_pd(); D];
            for (k, dk) in diff.iter_mut().enumerate() {
                let x = &soa[k * BLOCK + base..k * BLOCK + base + L];
                // SAFETY: `x` holds 8 values (the slice above is bounds-checked)
                *dk = _mm512_sub_pd(
                    unsafe { _mm512_loadu_pd(x.as_ptr()) },
                    _mm512_set1_pd(mu[k]),
                );
            }
            let mut q = _mm512_setzero_pd();
            let mut off = 0;
            for i in 0..D {
                let mut z = _mm512_mul_pd(_mm512_set1_pd(w[off]), diff[0]);
                for k in 1..=i {
                    z = _mm512_fmadd_pd(_mm512_set1_pd(w[off + k]), diff[k], z);
                }
                off += i + 1;
                q = if i == 0 {
                    _mm512_mul_pd(z, z)
                } else {
                    _mm512_fmadd_pd(z, z, q)
                };
            }
            // SAFETY: `dst` holds 8 values (a whole chunk)
            unsafe { _mm512_storeu_pd(dst.as_mut_ptr(), _mm512_fmadd_pd(half, q, bias)) };
        }
    }

    /// The `t x N` table of ln b_j(x_f) for all states.
    pub fn table(&self, data: &[f64], t: usize) -> Vec<f64> {
        let cols: Vec<usize> = (0..self.n).collect();
        let mut out = vec![0.0; t * self.n];
        self.fill_columns(data, t, &cols, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gaussian::Gaussian;
    use crate::hmm::{MergeRule, State};
    use crate::rng::SplitMix64;
    use nalgebra::DMatrix;

    fn random_model(d: usize, n: usize, mixture: bool, rng: &mut SplitMix64) -> Model {
        let mut m = Model::empty(d, MergeRule::Mixture, 1e-6);
        for _ in 0..n {
            let mut comps = Vec::new();
            for _ in 0..if mixture { 3 } else { 1 } {
                let a = DMatrix::from_fn(d, d, |_, _| rng.normal());
                let cov = &a * a.transpose() + DMatrix::identity(d, d) * 0.1;
                let mean = (0..d).map(|_| 3.0 * rng.normal()).collect();
                comps.push((0.5 + rng.uniform(), Gaussian::new(mean, cov, 0.0).unwrap()));
            }
            let mut s = State::new(comps[0].1.clone(), 0);
            s.components = comps;
            m.states.push(s);
        }
        m
    }

    /// Tables of single-Gaussian and mixture states side by side, over a subset of the
    /// columns in any order: every value the bits of the one-frame density.
    #[test]
    fn mixed_tables_equal_the_one_frame_densities() {
        let mut rng = SplitMix64::new(11);
        for d in [1, 2, 3, 4, 5, 6, 8] {
            let mut m = random_model(d, 13, false, &mut rng);
            let mixed = random_model(d, 13, true, &mut rng);
            for j in (1..13).step_by(3) {
                m.states[j] = mixed.states[j].clone();
            }
            let e = Emissions::new(&m);
            // 9 columns: two whole lane groups of 4 and one state apart; 1-3 and 37 frames:
            // passes of fewer frames than a kernel's frames per pass. Other columns in
            // between: the by-state layout kept from the first call must not serve them.
            let (first, other): (&[usize], &[usize]) =
                (&[12, 0, 1, 4, 7, 3, 10, 11, 2], &[5, 6, 8]);
            for (t, cols) in [(1, first), (2, other), (3, first), (37, other), (37, first)] {
                let x: Vec<f64> = (0..t * d).map(|_| 2.0 * rng.normal()).collect();
                let mut out = vec![0.0; t * cols.len()];
                e.fill_columns(&x, t, cols, &mut out);
                for f in 0..t {
                    for (k, &j) in cols.iter().enumerate() {
                        let one = e.log_pdf(j, &x[f * d..(f + 1) * d]);
                        assert_eq!(
                            one.to_bits(),
                            out[f * cols.len() + k].to_bits(),
                            "d={d} t={t} f={f} j={j}"
                        );
                    }
                }
            }
        }
    }

    /// The kernels compiled without FMA (each `mul_add` then an exactly rounded library
    /// call, as on a CPU without FMA), with AVX2 and FMA, and with AVX-512 give the same bits.
    #[test]
    fn portable_kernels_give_the_same_bits() {
        let mut rng = SplitMix64::new(5);
        for d in [1, 2, 3, 4, 5, 6, 7, 9] {
            let mut m = random_model(d, 11, false, &mut rng);
            m.states[3] = random_model(d, 1, true, &mut rng).states[0].clone();
            let e = Emissions::new(&m);
            let t = 133;
            let x: Vec<f64> = (0..t * d).map(|_| 2.0 * rng.normal()).collect();
            let cols: Vec<usize> = (0..11).rev().collect();
            let (mut fast, mut portable) = (vec![0.0; t * 11], vec![0.0; t * 11]);
            e.fill_columns(&x, t, &cols, &mut fast);
            e.fill_columns_impl::<false, false>(&x, t, &cols, &mut portable);
            for (f, (a, b)) in fast.iter().zip(&portable).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "d={d} value {f}");
            }
            // on a CPU with AVX-512 `fast` came from its kernel: the AVX2 one gives the same
            #[cfg(target_arch = "x86_64")]
            if has_avx2_fma() {
                let mut avx2 = vec![0.0; t * 11];
                // SAFETY: the CPU has AVX2 and FMA (checked just above)
                unsafe { e.fill_columns_avx2(&x, t, &cols, &mut avx2) };
                for (f, (a, b)) in avx2.iter().zip(&portable).enumerate() {
                    assert_eq!(a.to_bits(), b.to_bits(), "d={d} AVX2 value {f}");
                }
            }
            for f in 0..t {
                let xf = &x[f * d..(f + 1) * d];
                for j in 0..11 {
                    let (a, b) = (e.log_pdf(j, xf), e.log_pdf_impl(j, xf));
                    assert_eq!(a.to_bits(), b.to_bits(), "d={d} frame {f} state {j}");
                }
            }
        }
    }

    #[test]
    fn equals_the_state_densities() {
        let mut rng = SplitMix64::new(4);
        for d in [1, 2, 3, 4, 5, 6, 7, 9, 12] {
            for mixture in [false, true] {
                let m = random_model(d, 19, mixture, &mut rng);
                let e = Emissions::new(&m);
                let t = 300;
                let x: Vec<f64> = (0..t * d).map(|_| 2.0 * rng.normal()).collect();
                let tab = e.table(&x, t);
                // 19 states: two whole tiles of 8 and a partial one; 300 frames: two whole
                // blocks and a partial one that ends inside a lane group
                for f in 0..t {
                    for j in 0..19 {
                        let want = m.states[j].log_pdf(&x[f * d..(f + 1) * d]);
                        let got = tab[f * 19 + j];
                        assert!(
                            (want - got).abs() <= 1e-9 * (1.0 + want.abs()),
                            "d={d} mixture={mixture}: {want} vs {got}"
                        );
                        // every block kernel sums as the one-frame formula does
                        if !mixture {
                            let one = e.log_pdf(j, &x[f * d..(f + 1) * d]);
                            assert_eq!(one.to_bits(), got.to_bits(), "d={d} frame {f}");
                        }
                    }
                }
            }
        }
    }

    /// The random models of these tests are computed in the expanded form for d >= 3 (so
    /// the tests above check its kernels), within 1e-9 of the state densities.
    #[test]
    fn random_models_take_the_expanded_form() {
        let mut rng = SplitMix64::new(8);
        for d in 1..=12 {
            let m = random_model(d, 9, d % 2 == 0, &mut rng);
            let e = Emissions::new(&m);
            assert_eq!(e.quad.is_some(), d >= quad::QUAD_MIN_D, "d={d}");
        }
    }

    /// A state far from the others relative to its spread (a tight Gaussian 10^4 standard
    /// deviations from the centre): the model keeps the triangular form, whose values near
    /// that state stay exact to rounding, where the expanded form would cancel terms of
    /// about 10^8 (forced, it is 2.3e-9 nats off here, and this test fails).
    #[test]
    fn models_too_spread_for_the_expanded_form_keep_the_triangular_form() {
        let mut rng = SplitMix64::new(21);
        for d in [3, 6] {
            let mut m = random_model(d, 5, false, &mut rng);
            let far: Vec<f64> = (0..d).map(|k| 100.0 + k as f64).collect();
            let tight = Gaussian::new(far.clone(), DMatrix::identity(d, d) * 1e-4, 0.0).unwrap();
            m.states[2] = State::new(tight, 0);
            let e = Emissions::new(&m);
            assert!(e.quad.is_none(), "d={d}");
            let x: Vec<f64> = far.iter().map(|v| v + 0.003).collect();
            let want = m.states[2].log_pdf(&x);
            let got = e.table(&x, 1)[2];
            assert!(
                (want - got).abs() <= 1e-12 * want.abs().max(1.0),
                "{want} vs {got}"
            );
        }
    }

    /// Frames with a coordinate beyond `Y_MAX` from the centre, whose features would
    /// overflow (inf - inf = NaN in the expanded sums), are computed in the triangular form:
    /// -inf or finite, never NaN, the same bits one frame at a time, and the frames beside
    /// them in the same pass keep the expanded form's values.
    #[test]
    fn frames_far_from_the_centre_are_never_nan() {
        let mut rng = SplitMix64::new(2);
        for d in [3, 6, 9] {
            let m = random_model(d, 10, false, &mut rng);
            let e = Emissions::new(&m);
            assert!(e.quad.is_some());
            let t = 7;
            let mut x: Vec<f64> = (0..t * d).map(|_| 2.0 * rng.normal()).collect();
            x[2 * d] = 1e200;
            x[5 * d + d - 1] = -1e80;
            let tab = e.table(&x, t);
            for f in 0..t {
                let xf = &x[f * d..(f + 1) * d];
                for j in 0..10 {
                    let v = tab[f * 10 + j];
                    assert!(!v.is_nan(), "d={d} f={f} j={j}");
                    assert_eq!(v.to_bits(), e.log_pdf(j, xf).to_bits(), "d={d} f={f} j={j}");
                    let want = m.states[j].log_pdf(xf);
                    if f == 2 || f == 5 {
                        assert!(
                            v == want || (v - want).abs() <= 1e-9 * want.abs(),
                            "{v} {want}"
                        );
                    } else {
                        assert!((v - want).abs() <= 1e-9 * (1.0 + want.abs()), "{v} {want}");
                    }
                }
            }
        }
    }

    /// The expanded form against the triangular one (an independent formula: no shared
    /// sums), tables and one frame at a time, single Gaussians and mixtures.
    #[test]
    fn the_expanded_form_agrees_with_the_triangular_form() {
        let mut rng = SplitMix64::new(30);
        for d in 3..=12 {
            for mixture in [false, true] {
                let m = random_model(d, 17, mixture, &mut rng);
                let (q, tri) = (Emissions::new(&m), Emissions::new(&m).triangular());
                assert!(q.expanded() && !tri.expanded());
                let t = 41;
                let x: Vec<f64> = (0..t * d).map(|_| 3.0 * rng.normal()).collect();
                let (a, b) = (q.table(&x, t), tri.table(&x, t));
                for (k, (u, v)) in a.iter().zip(&b).enumerate() {
                    assert!(
                        (u - v).abs() <= 1e-10 * (1.0 + v.abs()),
                        "d={d} {k}: {u} vs {v}"
                    );
                    let (f, j) = (k / 17, k % 17);
                    let one = tri.log_pdf(j, &x[f * d..(f + 1) * d]);
                    assert_eq!(one.to_bits(), v.to_bits(), "d={d} triangular {k}");
                }
            }
        }
    }

    /// A prepared frame gives every state the bits of the one-frame density, one at a time
    /// and in batches: both forms, mixtures, frames beyond the expanded form's range, one
    /// `Frame` reused.
    #[test]
    fn prepared_frames_give_the_one_frame_bits() {
        let mut rng = SplitMix64::new(40);
        let mut frame = Frame::default();
        for d in [2, 3, 6, 9] {
            let mut m = random_model(d, 8, false, &mut rng);
            m.states[5] = random_model(d, 1, true, &mut rng).states[0].clone();
            for e in [Emissions::new(&m), Emissions::new(&m).triangular()] {
                for f in 0..6 {
                    let mut x: Vec<f64> = (0..d).map(|_| 3.0 * rng.normal()).collect();
                    if f == 4 {
                        x[d - 1] = 1e90;
                    }
                    e.prepare(&x, &mut frame);
                    for j in 0..8 {
                        let mut a = [0.0];
                        e.log_pdf_batch(&[j], &x, &frame, &mut a);
                        let b = e.log_pdf(j, &x);
                        assert_eq!(a[0].to_bits(), b.to_bits(), "d={d} f={f} j={j}");
                    }
                    // in a batch: groups of four around the mixture, a tail of one
                    let states = [7, 0, 3, 1, 5, 2, 6, 4, 0];
                    let mut out = [0.0; 9];
                    e.log_pdf_batch(&states, &x, &frame, &mut out);
                    for (&j, v) in states.iter().zip(out) {
                        let b = e.log_pdf(j, &x);
                        assert_eq!(v.to_bits(), b.to_bits(), "d={d} f={f} batch j={j}");
                    }
                }
            }
        }
    }
}
