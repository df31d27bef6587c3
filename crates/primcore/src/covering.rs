//! Covering a trajectory with Gaussians (thesis Alg. 5.1.1 and Sec. 4.2.1.1).
//!
//! A sequence is cut into consecutive segments, either of arc length about `alpha`
//! (`Covering::ArcLength`, Ch. 5) or of about `frames` frames (`Covering::Equal`, Ch. 4).
//! Each segment becomes one Gaussian state: the ML mean and covariance of its raw points,
//! widened by the expected per-dimension noise variance sigma_l^2 (the closed form of the
//! thesis's sampling of noisy copies) and floored by `min_covar`.
//!
//! Arc length is measured on a lightly smoothed copy, counting only displacements larger
//! than `arc_step` from the last counted point: marker noise otherwise inflates the arc length
//! and makes boundaries drift between repetitions, so states that should merge do not.
//! Boundaries sit at multiples of `alpha` from the start, so a short repetition of a motion is
//! covered by the same first states as a long one (the nesting of Fig. 4.12).
//!
//! Under arc-length covering each point is weighted by the arc length around it, so a state
//! describes the piece of path it covers whatever the speed: an object that slows down and
//! rests at the end of a short push gives the same last state as a longer push passing
//! through at full speed (frame-weighted moments would pull that mean towards the rest).

use crate::error::{PrimError, Result};
use crate::gaussian::Gaussian;
use crate::profile::SegStats;
use crate::rng::SplitMix64;
use crate::seq::Seq;
use nalgebra::DMatrix;

/// How a sequence is split into segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Covering {
    /// Segments of arc length about `alpha` (same units as the data).
    ArcLength { alpha: f64 },
    /// Segments of about `frames` frames.
    Equal { frames: usize },
}

/// Everything the covering needs; validated by [`CoverConfig::validate`].
#[derive(Debug, Clone, PartialEq)]
pub struct CoverConfig {
    pub covering: Covering,
    /// Expected per-dimension noise standard deviation sigma_l (data units), length d.
    pub noise: Vec<f64>,
    /// Added to every covariance diagonal.
    pub min_covar: f64,
    /// Number of sampled noisy copies (0: closed-form widening only).
    pub n_augment: usize,
    /// Seed of the sampled augmentation.
    pub seed: u64,
    /// Odd moving-average window (frames) of the copy on which arc length is measured.
    pub smooth_window: usize,
    /// Displacements below this (data units) do not add arc length.
    pub arc_step: f64,
    /// Arc-length covering only: a segment longer than this many frames is split into equal
    /// parts, so that dwelling (a slow or resting stretch) still gets states of its own
    /// (0: no limit, the thesis's pure arc-length covering).
    pub max_frames: usize,
}

impl CoverConfig {
    pub fn validate(&self, d: usize) -> Result<()> {
        match self.covering {
            Covering::ArcLength { alpha } if !(alpha.is_finite() && alpha > 0.0) => {
                return Err(PrimError::param(
                    "alpha",
                    format!("must be a positive finite arc length, got {alpha}"),
                ))
            }
            Covering::Equal { frames: 0 } => {
                return Err(PrimError::param("segment_frames", "must be at least 1"))
            }
            _ => {}
        }
        if self.noise.len() != d {
            return Err(PrimError::param(
                "noise",
                format!(
                    "needs one value per dimension ({d}), got {}",
                    self.noise.len()
                ),
            ));
        }
        if self.noise.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(PrimError::param("noise", "values must be finite and >= 0"));
        }
        if !(self.min_covar.is_finite() && self.min_covar >= 0.0) {
            return Err(PrimError::param("min_covar", "must be finite and >= 0"));
        }
        if !(self.arc_step.is_finite() && self.arc_step >= 0.0) {
            return Err(PrimError::param("arc_step", "must be finite and >= 0"));
        }
        Ok(())
    }
}

/// The left-right chain of one sequence: one Gaussian per segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    pub states: Vec<Gaussian>,
    /// Frame count of each segment.
    pub frames: Vec<usize>,
    /// First frame of each segment (the segment ends where the next begins).
    pub starts: Vec<usize>,
}

/// Centered moving average with an odd `window`, shrinking symmetrically at the ends so the
/// first and last frames stay where they are. O(t d).
pub fn smooth(seq: Seq<'_>, window: usize) -> Vec<f64> {
    let (t, d) = (seq.t, seq.d);
    let h = window / 2;
    if h == 0 || t < 3 {
        return seq.data.to_vec();
    }
    // prefix sums per dimension
    let mut pre = vec![0.0; (t + 1) * d];
    for i in 0..t {
        for k in 0..d {
            pre[(i + 1) * d + k] = pre[i * d + k] + seq.data[i * d + k];
        }
    }
    let mut out = vec![0.0; t * d];
    for i in 0..t {
        let r = h.min(i).min(t - 1 - i);
        let (a, b) = (i - r, i + r + 1);
        for k in 0..d {
            out[i * d + k] = (pre[b * d + k] - pre[a * d + k]) / (b - a) as f64;
        }
    }
    out
}

/// Cumulative arc length at every frame of a (smoothed) row-major `t x d` path.
///
/// The path is measured by chords between *anchors*: a frame becomes the next anchor once it
/// is more than `min_step` from the current one, so jitter at rest adds nothing and the
/// noise inflation of the arc length (about sigma^2 / (2 chord) per chord) stays small. A
/// frame between two anchors gets the arc length of the previous anchor plus its distance
/// from it (kept monotone and below the next anchor), so boundaries are not quantised to
/// anchors. The last frame always closes the path. O(t d).
pub fn arc_length_profile(path: &[f64], t: usize, d: usize, min_step: f64) -> Vec<f64> {
    let mut s = vec![0.0; t];
    if t == 0 {
        return s;
    }
    let frame = |i: usize| &path[i * d..(i + 1) * d];
    // anchors and their cumulative arc length
    let mut anchors: Vec<(usize, f64)> = vec![(0, 0.0)];
    for i in 1..t {
        let (a, sa) = anchors[anchors.len() - 1];
        let dd = dist(frame(a), frame(i));
        if dd > min_step || (i + 1 == t && dd > 0.0) {
            anchors.push((i, sa + dd));
        }
    }
    let mut k = 0;
    let mut run = 0.0f64;
    for (i, si) in s.iter_mut().enumerate() {
        while k + 1 < anchors.len() && anchors[k + 1].0 <= i {
            k += 1;
        }
        let (a, sa) = anchors[k];
        let cap = anchors.get(k + 1).map_or(sa, |n| n.1);
        let v = if i == a {
            sa
        } else {
            (sa + dist(frame(a), frame(i))).min(cap)
        };
        run = run.max(v);
        *si = run;
    }
    s
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Total arc length of a sequence as the covering measures it.
pub fn arc_length(seq: Seq<'_>, smooth_window: usize, min_step: f64) -> f64 {
    let sm = smooth(seq, smooth_window);
    arc_length_profile(&sm, seq.t, seq.d, min_step)
        .last()
        .copied()
        .unwrap_or(0.0)
}

/// Number of arc-length segments of a path of arc length `total`: one per full `alpha`, a
/// remainder shorter than `alpha / 2` joining the last full segment.
fn n_arc_segments(total: f64, alpha: f64) -> usize {
    // saturating: a tiny alpha gives at most one segment per frame anyway (empty segments
    // join their neighbours)
    let full = (total / alpha).floor().min(1e15) as usize;
    let rem = total - full as f64 * alpha;
    if full == 0 {
        1
    } else if rem < 0.5 * alpha {
        full
    } else {
        full.saturating_add(1)
    }
}

/// One segment of a covering: frames `start..stop`, arc range `lo..hi`.
struct Piece {
    start: usize,
    stop: usize,
    lo: f64,
    hi: f64,
}

/// Arc-length segments of a sequence. A segment that no frame falls into (the path jumped
/// over it between two frames) joins the next one, so every state emits at least one frame.
fn arc_pieces(s: &[f64], alpha: f64) -> Vec<Piece> {
    let t = s.len();
    let total = s.last().copied().unwrap_or(0.0);
    let n = n_arc_segments(total, alpha);
    let label = |v: f64| ((v / alpha).floor() as usize).min(n - 1);
    let mut pieces: Vec<Piece> = Vec::new();
    let mut start = 0usize;
    let mut lo = f64::NEG_INFINITY;
    for i in 1..=t {
        if i == t || label(s[i]) != label(s[start]) {
            let k = label(s[start]);
            let hi = if i == t {
                f64::INFINITY
            } else {
                (k + 1) as f64 * alpha
            };
            pieces.push(Piece {
                start,
                stop: i,
                lo,
                hi,
            });
            // segments skipped before the next label belong to the next piece
            lo = hi;
            start = i;
        }
    }
    pieces
}

/// Splits every piece of more than `max_frames` frames (0: none) into equal parts of at most
/// `max_frames` frames, each with its share of the arc range: dwelling, a rest before, inside
/// or after the motion, gets states of its own.
fn split_long(pieces: Vec<Piece>, s: &[f64], max_frames: usize) -> Vec<Piece> {
    if max_frames == 0 {
        return pieces;
    }
    let mut out = Vec::with_capacity(pieces.len());
    for p in pieces {
        let n = p.stop - p.start;
        let k = n.div_ceil(max_frames);
        if k <= 1 {
            out.push(p);
            continue;
        }
        for q in 0..k {
            let (a, b) = (p.start + n * q / k, p.start + n * (q + 1) / k);
            // the arc range of a sub-piece runs between the arc lengths at its first frame and
            // at the next piece's first frame; the outer ends stay those of the whole piece
            let lo = if q == 0 { p.lo } else { s[a] };
            let hi = if q + 1 == k { p.hi } else { s[b] };
            out.push(Piece {
                start: a,
                stop: b,
                lo,
                hi,
            });
        }
    }
    out
}

/// Mean and second-moment accumulator of points spread uniformly along a polyline.
/// Sums are kept relative to the first point added, so that data far from the origin
/// (large offsets) keeps its precision.
struct Moments {
    d: usize,
    w: f64,
    origin: Option<Vec<f64>>,
    sum: Vec<f64>,
    sq: Vec<f64>,
}

impl Moments {
    fn new(d: usize) -> Self {
        Self {
            d,
            w: 0.0,
            origin: None,
            sum: vec![0.0; d],
            sq: vec![0.0; d * d],
        }
    }

    /// Adds the straight piece from `a` to `b` with mass `w`: mean (a+b)/2 and second moment
    /// (a a' + b b')/3 + (a b' + b a')/6 of the uniform distribution on it.
    fn add_line(&mut self, a: &[f64], b: &[f64], w: f64) {
        let d = self.d;
        let o = self.origin.get_or_insert_with(|| a.to_vec()).clone();
        self.w += w;
        for i in 0..d {
            let (ai, bi) = (a[i] - o[i], b[i] - o[i]);
            self.sum[i] += w * 0.5 * (ai + bi);
            for j in 0..d {
                let (aj, bj) = (a[j] - o[j], b[j] - o[j]);
                self.sq[i * d + j] += w * ((ai * aj + bi * bj) / 3.0 + (ai * bj + bi * aj) / 6.0);
            }
        }
    }

    fn add_point(&mut self, a: &[f64]) {
        self.add_line(a, a, 1.0);
    }

    /// (mean, covariance) of the accumulated mass.
    fn finish(&self) -> (Vec<f64>, DMatrix<f64>) {
        let d = self.d;
        let rel: Vec<f64> = self.sum.iter().map(|v| v / self.w).collect();
        let mut cov = DMatrix::<f64>::zeros(d, d);
        for i in 0..d {
            for j in 0..d {
                cov[(i, j)] = self.sq[i * d + j] / self.w - rel[i] * rel[j];
            }
            // E[x^2] - E[x]^2 can come out a rounding error below zero (a dimension that
            // barely moves); a variance cannot
            cov[(i, i)] = cov[(i, i)].max(0.0);
        }
        let o = self.origin.clone().unwrap_or_else(|| vec![0.0; d]);
        (rel.iter().zip(&o).map(|(r, o)| r + o).collect(), cov)
    }
}

/// Moments of the part of the raw polyline whose arc length lies in `lo..hi` (the arc length
/// of every frame is `s`, measured on the smoothed copy). Falls back to the frames of the
/// piece, equally weighted, when the piece has no arc length (a sequence at rest).
fn piece_moments(seq: Seq<'_>, s: &[f64], p: &Piece) -> (Vec<f64>, DMatrix<f64>) {
    let d = seq.d;
    let mut m = Moments::new(d);
    let first = p.start.saturating_sub(1);
    let last = (p.stop + 1).min(seq.t);
    let mut a = vec![0.0; d];
    let mut b = vec![0.0; d];
    for t in first..last.saturating_sub(1) {
        let (s0, s1) = (s[t], s[t + 1]);
        let (u, v) = (s0.max(p.lo), s1.min(p.hi));
        if s1 <= s0 || v <= u {
            continue;
        }
        let (x0, x1) = (seq.frame(t), seq.frame(t + 1));
        let (f0, f1) = ((u - s0) / (s1 - s0), (v - s0) / (s1 - s0));
        for k in 0..d {
            a[k] = x0[k] + f0 * (x1[k] - x0[k]);
            b[k] = x0[k] + f1 * (x1[k] - x0[k]);
        }
        m.add_line(&a, &b, v - u);
    }
    if m.w.is_nan() || m.w <= 0.0 {
        m = Moments::new(d);
        for t in p.start..p.stop {
            m.add_point(seq.frame(t));
        }
    }
    m.finish()
}

/// Empirical covariance of `n` draws of N(0, diag(noise^2)): the sampled form of the noise
/// widening (Sec. 4.2.1.1), equal to diag(noise^2) in expectation.
fn sampled_noise_cov(noise: &[f64], n: usize, rng: &mut SplitMix64) -> DMatrix<f64> {
    let d = noise.len();
    let mut cov = DMatrix::<f64>::zeros(d, d);
    let mut z = vec![0.0; d];
    for _ in 0..n.max(1) {
        for (zk, s) in z.iter_mut().zip(noise) {
            *zk = s * rng.normal();
        }
        for i in 0..d {
            for j in 0..d {
                cov[(i, j)] += z[i] * z[j];
            }
        }
    }
    cov / n.max(1) as f64
}

/// FNV-1a over the bits of the values.
fn data_hash(data: &[f64]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325, |h, v| {
        (h ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The segments of the covering: (first frame, stop frame, mean, covariance), the moments
/// unwidened (see [`cover`]).
type Moment = (usize, usize, Vec<f64>, DMatrix<f64>);

/// Arc length covered by frames `a..b` of a cumulative arc-length profile `s` (the path from
/// the first frame of the segment to the first frame of the next).
fn piece_arc(s: &[f64], a: usize, b: usize) -> f64 {
    let end = b.min(s.len() - 1);
    (s[end] - s[a]).max(0.0)
}

fn segment_moments(seq: Seq<'_>, cfg: &CoverConfig, index: usize) -> Result<Vec<Moment>> {
    cfg.validate(seq.d)?;
    if seq.t == 0 {
        return Err(PrimError::seq(index, "is empty"));
    }
    let d = seq.d;
    Ok(match cfg.covering {
        Covering::ArcLength { alpha } => {
            let sm = smooth(seq, cfg.smooth_window);
            let s = arc_length_profile(&sm, seq.t, d, cfg.arc_step);
            let total = s.last().copied().unwrap_or(0.0);
            if total / alpha > 1e12 {
                return Err(PrimError::seq(
                    index,
                    format!("alpha = {alpha:e} is too small for its arc length {total:e}: it would need more than 1e12 states; use alpha >= {:e}", total * 1e-9),
                ));
            }
            split_long(arc_pieces(&s, alpha), &s, cfg.max_frames)
                .iter()
                .map(|p| {
                    let (m, c) = piece_moments(seq, &s, p);
                    (p.start, p.stop, m, c)
                })
                .collect()
        }
        Covering::Equal { frames } => {
            let t = seq.t;
            let full = t / frames;
            let rem = t - full * frames;
            let n = if full == 0 {
                1
            } else if 2 * rem < frames {
                full
            } else {
                full + 1
            };
            (0..n)
                .map(|k| {
                    let (a, b) = (k * frames, if k + 1 == n { t } else { (k + 1) * frames });
                    let mut m = Moments::new(d);
                    for f in a..b {
                        m.add_point(seq.frame(f));
                    }
                    let (mu, c) = m.finish();
                    (a, b, mu, c)
                })
                .collect()
        }
    })
}

/// Covers one sequence with Gaussians. `index` names the sequence in errors. Cost O(t d^2).
///
/// Arc-length covering: each state is the mean and covariance of the piece of path it
/// covers, points spread uniformly along the raw polyline between frames, so neither the
/// speed nor the sampling rate changes the states (a rest adds no mass; a coarse sampling
/// still covers the whole piece). Equal covering: the ML moments of the frames.
pub fn cover(seq: Seq<'_>, cfg: &CoverConfig, index: usize) -> Result<Chain> {
    let d = seq.d;
    let moments = segment_moments(seq, cfg, index)?;
    // Seeded by the data, not the position, so the sampled augmentation of a sequence is
    // the same wherever it appears in the input (order independence of `fit`).
    let mut rng = SplitMix64::new(cfg.seed ^ data_hash(seq.data));
    let mut chain = Chain {
        states: Vec::new(),
        frames: Vec::new(),
        starts: Vec::new(),
    };
    for (start, stop, mean, mut cov) in moments {
        if cfg.n_augment == 0 {
            for k in 0..d {
                cov[(k, k)] += cfg.noise[k] * cfg.noise[k];
            }
        } else {
            cov += sampled_noise_cov(&cfg.noise, cfg.n_augment * (stop - start), &mut rng);
        }
        let g = Gaussian::new(mean, cov, cfg.min_covar)
            .map_err(|e| PrimError::seq(index, format!("frames {start}..{stop}: {e}")))?;
        chain.states.push(g);
        chain.frames.push(stop - start);
        chain.starts.push(start);
    }
    Ok(chain)
}

/// [`cover_segments`] of every sequence (at least two frames each), asking `stop` between
/// sequences whether to give up.
#[allow(clippy::type_complexity)]
pub fn cover_all_segments(
    seqs: &[Seq<'_>],
    cfg: &CoverConfig,
    stop: &dyn crate::interrupt::Interrupt,
) -> Result<Vec<(Vec<SegStats>, Vec<SegStats>, Vec<f64>)>> {
    crate::seq::validate(seqs, 2)?;
    seqs.iter()
        .enumerate()
        .map(|(i, s)| {
            crate::interrupt::check(stop)?;
            cover_segments(*s, cfg, i)
        })
        .collect()
}

/// The segments of the covering of `seq` as (first frame, frame count), without building
/// their Gaussians (which an exact rest would not give without a floor). O(t d^2).
pub fn segment_bounds(
    seq: Seq<'_>,
    cfg: &CoverConfig,
    index: usize,
) -> Result<Vec<(usize, usize)>> {
    Ok(segment_moments(seq, cfg, index)?
        .into_iter()
        .map(|(a, b, _, _)| (a, b - a))
        .collect())
}

/// Three views of every segment of the covering of `seq`, what the type profiles
/// ([`crate::profile`]) learn from: the frame statistics (count, mean, scatter: the density
/// of the frames, for the states' emissions), the shape statistics (the same frame count,
/// with the segment's arc-length-weighted mean and covariance under arc-length covering:
/// where the path goes whatever its speed, for deciding which states of different types are
/// the same part of a motion; under equal covering the two coincide), and the arc length the
/// segment covers (measured as the arc-length covering measures it, for telling rests from
/// motion). O(t d^2).
pub fn cover_segments(
    seq: Seq<'_>,
    cfg: &CoverConfig,
    index: usize,
) -> Result<(Vec<SegStats>, Vec<SegStats>, Vec<f64>)> {
    let d = seq.d;
    let moments = segment_moments(seq, cfg, index)?;
    let sm = smooth(seq, cfg.smooth_window);
    let profile = arc_length_profile(&sm, seq.t, d, cfg.arc_step);
    let mut frames = Vec::with_capacity(moments.len());
    let mut shapes = Vec::with_capacity(moments.len());
    let mut arcs = Vec::with_capacity(moments.len());
    for (a, b, mean, cov) in moments {
        arcs.push(piece_arc(&profile, a, b));
        let f = SegStats::from_rows(seq.rows(a, b), d);
        let n = f.n;
        let mut scatter = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                // symmetric by construction (cov is), scaled to the frame count
                scatter[i * d + j] = n * 0.5 * (cov[(i, j)] + cov[(j, i)]);
            }
        }
        frames.push(f);
        shapes.push(SegStats { n, mean, scatter });
    }
    Ok((frames, shapes, arcs))
}

/// Arc-length covering of 2-D test data: no smoothing, no arc step, isotropic noise.
#[cfg(test)]
pub(crate) fn test_config(alpha: f64, noise: f64) -> CoverConfig {
    CoverConfig {
        covering: Covering::ArcLength { alpha },
        noise: vec![noise, noise],
        min_covar: 1e-6,
        n_augment: 0,
        seed: 0,
        smooth_window: 1,
        arc_step: 0.0,
        max_frames: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        // a dimension that barely moves: E[x^2] - E[x]^2 must not come out below zero (it
        // did, -1.4e-17, on an accelerometer recording with its velocity, and the pooled
        // fit then refused the segment as damaged)
        #[test]
        fn moment_variances_are_never_negative(
            pts in proptest::collection::vec((0.95f64..1.0, -0.004f64..0.004), 2..12),
            w in 0.001f64..1.0,
        ) {
            let mut m = Moments::new(2);
            for p in pts.windows(2) {
                m.add_line(&[p[0].0, p[0].1], &[p[1].0, p[1].1], w);
            }
            let (_, c) = m.finish();
            prop_assert!(c[(0, 0)] >= 0.0 && c[(1, 1)] >= 0.0);
        }
    }

    fn line(t: usize, len: f64) -> Vec<f64> {
        (0..t)
            .flat_map(|i| [len * i as f64 / (t - 1) as f64, 0.0])
            .collect()
    }

    fn cfg(alpha: f64) -> CoverConfig {
        test_config(alpha, 0.1)
    }

    #[test]
    fn arclength_cuts_at_multiples_of_alpha() {
        let x = line(101, 10.0);
        let seq = Seq::new(&x, 101, 2).unwrap();
        let ch = cover(seq, &cfg(1.0), 0).unwrap();
        assert_eq!(ch.states.len(), 10);
        assert_eq!(ch.frames.iter().sum::<usize>(), 101);
        // means advance by alpha
        for w in ch.states.windows(2) {
            let step = w[1].mean()[0] - w[0].mean()[0];
            assert!((step - 1.0).abs() < 0.15, "step {step}");
        }
    }

    #[test]
    fn short_repetition_shares_the_first_boundaries() {
        let long = line(201, 20.0);
        let short = line(101, 10.0);
        let a = cover(Seq::new(&long, 201, 2).unwrap(), &cfg(1.0), 0).unwrap();
        let b = cover(Seq::new(&short, 101, 2).unwrap(), &cfg(1.0), 1).unwrap();
        for k in 0..9 {
            assert!((a.states[k].mean()[0] - b.states[k].mean()[0]).abs() < 1e-9);
        }
    }

    #[test]
    fn dwell_does_not_add_states() {
        // a line followed by 200 frames of noisy rest
        let mut x = line(101, 10.0);
        let mut rng = SplitMix64::new(1);
        for _ in 0..200 {
            x.push(10.0 + 0.01 * rng.normal());
            x.push(0.01 * rng.normal());
        }
        let mut c = cfg(1.0);
        c.smooth_window = 5;
        c.arc_step = 0.05;
        let ch = cover(Seq::new(&x, 301, 2).unwrap(), &c, 0).unwrap();
        assert_eq!(ch.states.len(), 10);
    }

    #[test]
    fn resting_at_the_end_does_not_move_the_last_mean() {
        // one 10-unit line at constant speed vs the same line ending in a long rest
        let moving = line(101, 10.0);
        let mut resting = line(101, 10.0);
        for _ in 0..300 {
            resting.push(10.0);
            resting.push(0.0);
        }
        let a = cover(Seq::new(&moving, 101, 2).unwrap(), &cfg(1.0), 0).unwrap();
        let b = cover(Seq::new(&resting, 401, 2).unwrap(), &cfg(1.0), 0).unwrap();
        let (ma, mb) = (
            a.states.last().unwrap().mean()[0],
            b.states.last().unwrap().mean()[0],
        );
        assert!((ma - mb).abs() < 0.05, "{ma} vs {mb}");
    }

    #[test]
    fn far_from_the_origin_keeps_precision() {
        let x = line(101, 10.0);
        let far: Vec<f64> = x.iter().map(|v| v + 1e9).collect();
        let a = cover(Seq::new(&x, 101, 2).unwrap(), &cfg(1.0), 0).unwrap();
        let b = cover(Seq::new(&far, 101, 2).unwrap(), &cfg(1.0), 0).unwrap();
        assert_eq!(a.states.len(), b.states.len());
        for (p, q) in a.states.iter().zip(&b.states) {
            assert!(
                (p.cov() - q.cov()).abs().max() < 1e-4,
                "{} vs {}",
                p.cov(),
                q.cov()
            );
        }
    }

    #[test]
    fn tiny_alpha_is_an_error_not_an_overflow() {
        let x = line(80, 10.0);
        let err = cover(Seq::new(&x, 80, 2).unwrap(), &cfg(1e-300), 3).unwrap_err();
        assert!(err.to_string().contains("sequence 3: alpha"), "{err}");
        let ch = cover(Seq::new(&x, 80, 2).unwrap(), &cfg(1e-6), 0).unwrap();
        assert_eq!(ch.states.len(), 80, "one state per frame at most");
    }

    #[test]
    fn equal_covering_counts_frames() {
        let x = line(100, 1.0);
        let mut c = cfg(1.0);
        c.covering = Covering::Equal { frames: 10 };
        let ch = cover(Seq::new(&x, 100, 2).unwrap(), &c, 0).unwrap();
        assert_eq!(ch.frames, vec![10; 10]);
    }

    #[test]
    fn constant_sequence_is_one_state() {
        let x = vec![1.0; 20];
        let ch = cover(Seq::new(&x, 10, 2).unwrap(), &cfg(1.0), 0).unwrap();
        assert_eq!(ch.states.len(), 1);
    }

    #[test]
    fn sampled_augmentation_widens_like_the_closed_form() {
        let x = line(201, 1.0);
        let seq = Seq::new(&x, 201, 2).unwrap();
        let mut c = cfg(10.0);
        let closed = cover(seq, &c, 0).unwrap();
        c.n_augment = 200;
        let sampled = cover(seq, &c, 0).unwrap();
        let (a, b) = (closed.states[0].cov(), sampled.states[0].cov());
        // sampled = (1 original + n copies) pooled; the noise part is n/(n+1) sigma^2
        assert!(
            (a[(1, 1)] - b[(1, 1)]).abs() < 0.1 * a[(1, 1)],
            "{a} vs {b}"
        );
    }

    #[test]
    fn smoothing_keeps_endpoints() {
        let x = vec![0.0, 0.0, 1.0, 0.0, 2.0, 0.0, 3.0, 0.0, 10.0, 0.0];
        let sm = smooth(Seq::new(&x, 5, 2).unwrap(), 5);
        assert_eq!(sm[0], 0.0);
        assert_eq!(sm[8], 10.0);
    }
}
