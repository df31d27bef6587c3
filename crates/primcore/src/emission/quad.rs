//! The emission of a Gaussian as one dot product, for d >= [`QUAD_MIN_D`]: with y = x - c
//! for a centre c shared by all states, and m = mu - c,
//!
//! ln N(x) = bias - (y - m)^T P (y - m) / 2
//!         = (bias - |W m|^2 / 2) + (P m) . y - sum_{i <= j} P'_ij y_i y_j
//!
//! (P = W^T W the precision, P'_ii = P_ii / 2, P'_ij = P_ij for i < j), so each state's
//! value is a sum of d(d+3)/2 weighted features of the frame, the features y_i y_j and y_i
//! computed once per frame for all states. The table is then a matrix product (frames x
//! features times features x states): [`fill`] keeps 6 frames x 8 states of sums in
//! registers, each feature two loads of 4 weights and 6 broadcasts for 12 multiply-adds, so
//! it runs near the multiply-add pipes' rate instead of waiting on the dependent chains of
//! the triangular form. Measured alternating in one process on a 2-core AMD EPYC (Zen 3),
//! 256 frames of 100 random states, ns per state and frame, expanded against triangular:
//! d = 3 0.63 / 0.81, 4 0.88 / 1.05, 5 1.19 / 1.62, 6 1.48 / 1.92 (116 states), 9 2.76 /
//! 3.75, 12 4.42 / 5.63, 16 7.2 / 12.3, 24 15.5 / 24.6, 48 58 / 94, 94 235 / 383 (60 states).
//! The bound of d = 6 is 27 multiply-adds, 6.75 4-lane FMAs: about 0.95 ns at two per cycle.
//!
//! Exactness: near a state's mean the expansion cancels terms as large as the squared
//! Mahalanobis distance of the centre from it, |W m|^2, and larger where the covariance is
//! strongly correlated, so its rounding error there is a few eps times those terms' sum
//! (the triangular form's is eps times the value). Models where that sum exceeds
//! [`SPREAD_MAX`] for some component keep the triangular form (error below about 1e-9 nats),
//! as do frames with a coordinate beyond [`Y_MAX`] from the centre (where the features
//! would overflow to inf - inf). Every value, in the table and one frame at a time, is the
//! same chain of multiply-adds in the same order (the constant, then the features in
//! [`features`]' order), so the bits do not depend on the kernel or the CPU.

/// Smallest dimension computed in the expanded form: at d = 2 the triangular form by state
/// is faster (0.39 against 0.58 ns per state and frame, 716 states: with 5 multiply-adds
/// per state the tile's loads and stores dominate); with the tile's loop unrolled at
/// compile time the kernel was 0.34 against 0.41, but the 2-D chess stream did not move
/// (medians 950 against 862 and 950 against 961 k frames/s in one process).
pub(super) const QUAD_MIN_D: usize = 3;
/// Largest spread of a component for which the expanded form is used: the sum of its
/// terms' magnitudes at its mean (|W m|^2 / 2 plus each weight times its feature of m),
/// which the sum cancels down to ln N there; its rounding error is a few eps times that
/// (below 1e-9 nats at this bound; the real-data models of `benches/real_data.py` are at
/// 0-600, the tabletop object stream's 3-D models at 2.5e4).
pub(super) const SPREAD_MAX: f64 = 1e6;
/// Frames with a coordinate farther than this from the centre are computed in the
/// triangular form: the features (up to Y_MAX^2) times weights stay far from overflow.
pub(super) const Y_MAX: f64 = 1e60;
/// States per tile of [`fill`] (two 4-lane vectors).
const QT: usize = 8;
/// Frames per pass of [`fill`].
const QF: usize = 6;

/// The expanded form's parameters of a model's components.
#[derive(Debug, Clone)]
pub(super) struct Quad {
    center: Vec<f64>,
    /// Features per frame: d(d+1)/2 products, then d coordinates.
    nf: usize,
    /// Per component, nf + 1 values: the constant, then the weight of each feature.
    coef: Vec<f64>,
}

/// Features of `y` (= x - centre) in their order: y_i y_j for i <= j by rows, then y_i.
#[inline(always)]
fn features(y: &[f64], mut put: impl FnMut(usize, f64)) {
    let d = y.len();
    let mut k = 0;
    for i in 0..d {
        for j in i..d {
            put(k, y[i] * y[j]);
            k += 1;
        }
    }
    for (i, &v) in y.iter().enumerate() {
        put(k + i, v);
    }
}

impl Quad {
    /// The expanded form of the components (`mean`: d per component, `w`: the packed
    /// lower-triangular W = L^-1, `bias`), or `None` when d < [`QUAD_MIN_D`] or some
    /// component's spread exceeds [`SPREAD_MAX`]. O(C d^3).
    pub(super) fn build(d: usize, mean: &[f64], w: &[f64], bias: &[f64]) -> Option<Quad> {
        if d < QUAD_MIN_D || bias.is_empty() {
            return None;
        }
        let tri = d * (d + 1) / 2;
        let comps = bias.len();
        let mut center = vec![0.0f64; d];
        for c in 0..comps {
            for (k, v) in center.iter_mut().enumerate() {
                *v += mean[c * d + k];
            }
        }
        for v in &mut center {
            *v /= comps as f64;
        }
        let nf = tri + d;
        let mut coef = Vec::with_capacity(comps * (nf + 1));
        let (mut full, mut prec) = (vec![0.0f64; d * d], vec![0.0f64; d * d]);
        let (mut m, mut wm) = (vec![0.0f64; d], vec![0.0f64; d]);
        for c in 0..comps {
            // W unpacked (row i: W_i0 .. W_ii)
            let mut off = 0;
            for i in 0..d {
                full[i * d..i * d + i + 1]
                    .copy_from_slice(&w[c * tri + off..c * tri + off + i + 1]);
                off += i + 1;
            }
            for (k, v) in m.iter_mut().enumerate() {
                *v = mean[c * d + k] - center[k];
            }
            for (i, v) in wm.iter_mut().enumerate() {
                *v = (0..=i).map(|k| full[i * d + k] * m[k]).sum();
            }
            let kappa: f64 = wm.iter().map(|v| v * v).sum();
            // P = W^T W, upper triangle: P_ij = sum over k >= j of W_ki W_kj (i <= j)
            prec.fill(0.0);
            for k in 0..d {
                let row = &full[k * d..k * d + k + 1];
                for i in 0..=k {
                    for j in i..=k {
                        prec[i * d + j] += row[i] * row[j];
                    }
                }
            }
            let start = coef.len();
            coef.push(bias[c] - 0.5 * kappa);
            for i in 0..d {
                coef.push(-0.5 * prec[i * d + i]);
                coef.extend((i + 1..d).map(|j| -prec[i * d + j]));
            }
            // P m = W^T (W m)
            coef.extend((0..d).map(|i| (i..d).map(|k| full[k * d + i] * wm[k]).sum::<f64>()));
            // the terms' magnitude at the mean, where they cancel the most
            let mut spread = 0.5 * kappa;
            features(&m, |k, v| spread += (coef[start + 1 + k] * v).abs());
            if spread.is_nan() || spread > SPREAD_MAX {
                return None;
            }
        }
        Some(Quad { center, nf, coef })
    }

    /// y = x - centre into `y`; false when a coordinate is beyond [`Y_MAX`].
    #[inline(always)]
    fn centred(&self, x: &[f64], y: &mut [f64]) -> bool {
        let mut ok = true;
        for ((v, &a), &c) in y.iter_mut().zip(x).zip(&self.center) {
            *v = a - c;
            ok &= v.abs() <= Y_MAX;
        }
        ok
    }

    /// The features of frame `x` into `phi` (resized to nf), for [`Quad::dot`]; false (and
    /// `phi` unspecified) when `x` is beyond [`Y_MAX`].
    pub(super) fn prepare(&self, x: &[f64], phi: &mut Vec<f64>) -> bool {
        let d = self.center.len();
        phi.resize(self.nf + d, 0.0);
        // the centred frame in the spare tail, then its features in front
        let (front, y) = phi.split_at_mut(self.nf);
        if !self.centred(x, y) {
            return false;
        }
        features(y, |k, v| front[k] = v);
        phi.truncate(self.nf);
        true
    }

    /// ln N of component `c` from a frame's features ([`Quad::prepare`]): the chain of
    /// [`Quad::value`], so the same bits.
    #[inline(always)]
    pub(super) fn dot(&self, c: usize, phi: &[f64]) -> f64 {
        let w = &self.coef[c * (self.nf + 1)..(c + 1) * (self.nf + 1)];
        let mut acc = w[0];
        for (&wk, &p) in w[1..].iter().zip(phi) {
            acc = wk.mul_add(p, acc);
        }
        acc
    }

    /// [`Quad::dot`] of four components at once, their chains interleaved: the same bits.
    #[inline(always)]
    pub(super) fn dot4(&self, c: [usize; 4], phi: &[f64]) -> [f64; 4] {
        let k = self.nf + 1;
        let w = c.map(|c| &self.coef[c * k..(c + 1) * k]);
        let mut acc = [w[0][0], w[1][0], w[2][0], w[3][0]];
        for (f, &p) in phi.iter().enumerate().take(self.nf) {
            for (a, wl) in acc.iter_mut().zip(&w) {
                *a = wl[1 + f].mul_add(p, *a);
            }
        }
        acc
    }

    /// ln N of component `c` at `x` in the expanded form, or `None` when `x` is beyond
    /// [`Y_MAX`] (then the triangular form). The bits of [`fill`]'s tables.
    #[inline(always)]
    pub(super) fn value(&self, c: usize, x: &[f64]) -> Option<f64> {
        let d = self.center.len();
        let mut small = [0.0f64; 16];
        let mut heap = Vec::new();
        let y: &mut [f64] = if d <= 16 {
            &mut small[..d]
        } else {
            heap.resize(d, 0.0);
            &mut heap
        };
        if !self.centred(x, y) {
            return None;
        }
        let w = &self.coef[c * (self.nf + 1)..(c + 1) * (self.nf + 1)];
        let mut acc = w[0];
        features(y, |k, v| acc = w[1 + k].mul_add(v, acc));
        Some(acc)
    }
}

/// The weights of a list of columns laid out by tiles of [`QT`] states: per tile, nf + 1
/// rows of QT values (the constants, then each feature's weights), padded with zero states;
/// mixture states (computed one frame at a time) hold zeros too.
#[derive(Debug, Clone)]
pub(super) struct QuadTiles {
    pub(super) cols: Vec<usize>,
    rows: Vec<[f64; QT]>,
    /// (position in the columns, state)
    mixtures: Vec<(usize, usize)>,
}

impl QuadTiles {
    /// `single(j)`: state j's component when it has one, else `None` (a mixture).
    pub(super) fn new(q: &Quad, cols: &[usize], single: impl Fn(usize) -> Option<usize>) -> Self {
        let nf = q.nf;
        let tiles = cols.len().div_ceil(QT);
        let mut rows = vec![[0.0f64; QT]; tiles * (nf + 1)];
        let mut mixtures = Vec::new();
        for (s, &j) in cols.iter().enumerate() {
            let Some(c) = single(j) else {
                mixtures.push((s, j));
                continue;
            };
            let (tile, lane) = (s / QT, s % QT);
            for (k, &v) in q.coef[c * (nf + 1)..(c + 1) * (nf + 1)].iter().enumerate() {
                rows[tile * (nf + 1) + k][lane] = v;
            }
        }
        QuadTiles {
            cols: cols.to_vec(),
            rows,
            mixtures,
        }
    }
}

/// The sums of one tile (`w`: its nf + 1 rows) for the [`QF`] frames whose features are
/// `phi` (feature k of frame r at `phi[k][r]`): each sum the chain of [`Quad::value`].
#[inline(always)]
fn tile_sums(phi: &[[f64; QF]], w: &[[f64; QT]]) -> [[f64; QT]; QF] {
    let mut acc = [w[0]; QF];
    for (wk, pk) in w[1..].iter().zip(phi) {
        for r in 0..QF {
            for l in 0..QT {
                acc[r][l] = wk[l].mul_add(pk[r], acc[r][l]);
            }
        }
    }
    acc
}

/// [`tile_sums`] in AVX2 intrinsics, stored straight from the registers: row r of the
/// tile's QT values at `dst + r * stride` (the portable form went through the stack on the
/// way in and out, about a sixth of the kernel's time).
///
/// # Safety
/// The CPU has AVX2 and FMA; `dst + r * stride .. + QT` is writable for r < QF; `w` holds
/// at least one row.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn tile_sums_avx2(phi: &[[f64; QF]], w: &[[f64; QT]], dst: *mut f64, stride: usize) {
    use std::arch::x86_64::*;
    debug_assert!(!w.is_empty());
    // SAFETY (every load and store): `w`'s rows hold QT = 8 values, `phi`'s QF = 6, and the
    // destination rows are writable by the contract above
    unsafe {
        const V: usize = QT / 4;
        let mut c = [_mm256_setzero_pd(); V];
        for (v, cv) in c.iter_mut().enumerate() {
            *cv = _mm256_loadu_pd(w[0].as_ptr().add(4 * v));
        }
        let mut a = [c; QF];
        // one feature's multiply-adds into every sum (a macro, so that it is compiled in
        // this AVX2 function for certain)
        macro_rules! feature {
            ($wk:expr, $pk:expr) => {{
                let (wk, pk): (&[f64; QT], &[f64; QF]) = ($wk, $pk);
                for (r, ar) in a.iter_mut().enumerate() {
                    let p = _mm256_broadcast_sd(&pk[r]);
                    for (v, av) in ar.iter_mut().enumerate() {
                        *av = _mm256_fmadd_pd(_mm256_loadu_pd(wk.as_ptr().add(4 * v)), p, *av);
                    }
                }
            }};
        }
        let (w, phi) = (&w[1..], &phi[..(w.len() - 1).min(phi.len())]);
        // two features per pass (against one: 1.47 against 1.52 ns at d = 6, separate runs)
        let pairs = phi.len() / 2;
        for (w2, p2) in w.chunks_exact(2).zip(phi.chunks_exact(2)).take(pairs) {
            feature!(&w2[0], &p2[0]);
            feature!(&w2[1], &p2[1]);
        }
        for (wk, pk) in w[2 * pairs..].iter().zip(&phi[2 * pairs..]) {
            feature!(wk, pk);
        }
        for (r, ar) in a.iter().enumerate() {
            for (v, av) in ar.iter().enumerate() {
                _mm256_storeu_pd(dst.add(r * stride + 4 * v), *av);
            }
        }
    }
}

/// The first `m` rows of a tile's sums `v` into `rows` (row r at `r * n + lo`), as many
/// states as are left of the n (the last tile's padding dropped).
#[inline(always)]
fn put_partial(v: &[[f64; QT]; QF], rows: &mut [f64], n: usize, lo: usize, m: usize) {
    let width = QT.min(n - lo);
    for (r, vr) in v.iter().enumerate().take(m) {
        rows[r * n + lo..r * n + lo + width].copy_from_slice(&vr[..width]);
    }
}

/// Fills `out` (row-major `t x cols.len()`) with the expanded form of the columns of
/// `tiles`, [`QF`] frames per pass; mixture states and frames beyond [`Y_MAX`] come from
/// `one(j, x)` (the one-frame density, whose bits these are). O(t N d^2). Inlined into the
/// callers compiled for the CPU's features (else each multiply-add is a library call).
/// `AVX2`: the callers are compiled for AVX2 and FMA (whole tiles then in
/// [`tile_sums_avx2`]).
#[inline(always)]
pub(super) fn fill<const AVX2: bool>(
    q: &Quad,
    tiles: &QuadTiles,
    data: &[f64],
    t: usize,
    out: &mut [f64],
    one: impl Fn(usize, &[f64]) -> f64,
) {
    let (d, nf, n) = (q.center.len(), q.nf, tiles.cols.len());
    let mut phi = vec![[0.0f64; QF]; nf];
    // the pass's frames centred, one array of QF lanes per dimension
    let mut y = vec![[0.0f64; QF]; d];
    let mut f = 0;
    while f < t {
        let m = (t - f).min(QF);
        let mut far = [false; QF];
        for (r, fr) in far.iter_mut().enumerate() {
            let x = if r < m {
                &data[(f + r) * d..(f + r + 1) * d]
            } else {
                &[]
            };
            for (k, yk) in y.iter_mut().enumerate() {
                yk[r] = x.get(k).map_or(0.0, |&v| v - q.center[k]);
                *fr |= yk[r].abs() > Y_MAX;
            }
            if *fr {
                // computed apart, in the triangular form
                for yk in y.iter_mut() {
                    yk[r] = 0.0;
                }
            }
        }
        // the features of every lane at once, in the order of `features`
        let mut k = 0;
        for i in 0..d {
            for j in i..d {
                for r in 0..QF {
                    phi[k][r] = y[i][r] * y[j][r];
                }
                k += 1;
            }
        }
        phi[k..].copy_from_slice(&y);
        let rows = &mut out[f * n..(f + m) * n];
        for (k, w) in tiles.rows.chunks_exact(nf + 1).enumerate() {
            let lo = k * QT;
            let whole = lo + QT <= n && m == QF;
            #[cfg(target_arch = "x86_64")]
            if AVX2 {
                if whole {
                    // SAFETY: AVX2 is set only by callers compiled for AVX2 and FMA, on a
                    // CPU that has them; `rows` holds QF rows of n values, lo + QT <= n
                    unsafe { tile_sums_avx2(&phi, w, rows.as_mut_ptr().add(lo), n) };
                } else {
                    let mut v = [[0.0f64; QT]; QF];
                    // SAFETY: as above; `v` holds QF rows of QT values
                    unsafe { tile_sums_avx2(&phi, w, v.as_mut_ptr().cast::<f64>(), QT) };
                    put_partial(&v, rows, n, lo, m);
                }
                continue;
            }
            let v = tile_sums(&phi, w);
            if whole {
                for (r, vr) in v.iter().enumerate() {
                    if let Some(dst) = rows[r * n + lo..].first_chunk_mut::<QT>() {
                        *dst = *vr;
                    }
                }
            } else {
                put_partial(&v, rows, n, lo, m);
            }
        }
        for r in 0..m {
            let x = &data[(f + r) * d..(f + r + 1) * d];
            let row = &mut rows[r * n..(r + 1) * n];
            if far[r] {
                for (v, &j) in row.iter_mut().zip(&tiles.cols) {
                    *v = one(j, x);
                }
            } else {
                for &(s, j) in &tiles.mixtures {
                    row[s] = one(j, x);
                }
            }
        }
        f += m;
    }
}
