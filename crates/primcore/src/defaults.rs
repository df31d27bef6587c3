//! Parameters derived from the data when the user leaves them unset. Every rule depends only
//! on measurable properties of the sequences (noise floor, step size, arc length), never on
//! constants tuned to a particular data set.
//!
//! * noise floor sigma_f (per dimension): robust std of the white measurement noise, from
//!   second differences: sigma_f = 1.4826 MAD(x\[t+1\] - 2 x\[t\] + x\[t-1\]) / sqrt(6) (a smooth
//!   motion has nearly zero second difference; white noise of std s has 6 s^2), median over
//!   sequences.
//! * smoothing window w for arc length: 5 frames, fewer for sequences shorter than 50/20.
//! * alpha: the 10th percentile of the sequences' arc lengths / 8 (the shortest motions are
//!   covered by about eight states, Fig. 4.6 uses 7 and 8), at least 4 x the jitter step
//!   3 |sigma_f| / sqrt(w) (the noise left after smoothing), and at least twice the 90th
//!   percentile of the frame-to-frame steps of the smoothed data, so that at the fastest
//!   typical speed every state still spans two frames whatever the sampling rate. Arc
//!   lengths for this rule are measured with chords of at least one jitter step.
//! * arc step (the shortest chord that counts as motion): max(jitter step, alpha / 2).
//!   Jitter at rest never adds arc length, and the noise inflation of the arc length,
//!   about sigma^2 / (2 chord) per chord, stays below a percent, so boundaries of repetitions
//!   line up over long motions; chords of alpha / 2 misjudge a bend of radius R >= alpha by
//!   under 1 % (c^2 / 24 R^2).
//! * noise sigma_l (covariance widening): sqrt(sigma_f^2 + (alpha/4)^2): states are about as
//!   wide across the path as a quarter of their length along it, so repetitions merge when
//!   they stay within about alpha/2 of each other, whatever the units of the data.
//! * segment_frames (equal covering): the median number of frames per alpha of arc length.

use crate::covering::{arc_length, smooth};
use crate::error::{PrimError, Result};
use crate::seq::Seq;

/// Derived parameters; see the module documentation for each rule.
#[derive(Debug, Clone, PartialEq)]
pub struct Defaults {
    /// Per dimension, the median over the sequences of [`sequence_floors`](Self::sequence_floors).
    pub noise_floor: Vec<f64>,
    /// Each sequence's own [`noise_floor`], in input order: what a merge of fit states needs to
    /// take the median of all sequences exactly.
    pub sequence_floors: Vec<Vec<f64>>,
    pub smooth_window: usize,
    pub arc_step: f64,
    pub alpha: f64,
    pub noise: Vec<f64>,
    pub segment_frames: usize,
    pub arc_lengths: Vec<f64>,
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    let hi = v[mid];
    if v.len() % 2 == 1 {
        return hi;
    }
    let lo = v[..mid].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    0.5 * (lo + hi)
}

/// Robust per-dimension white-noise std of one sequence (0 for fewer than 3 frames). O(t d).
pub fn noise_floor(seq: Seq<'_>) -> Vec<f64> {
    let (t, d) = (seq.t, seq.d);
    if t < 3 {
        return vec![0.0; d];
    }
    (0..d)
        .map(|k| {
            let mut dd: Vec<f64> = (1..t - 1)
                .map(|i| {
                    seq.data[(i + 1) * d + k] - 2.0 * seq.data[i * d + k]
                        + seq.data[(i - 1) * d + k]
                })
                .collect();
            let med = median(&mut dd);
            let mut dev: Vec<f64> = dd.iter().map(|v| (v - med).abs()).collect();
            1.4826 * median(&mut dev) / 6f64.sqrt()
        })
        .collect()
}

/// The `q` quantile of the frame-to-frame step lengths of the smoothed sequences. O(n d).
pub fn step_quantile(seqs: &[Seq<'_>], smooth_window: usize, q: f64) -> f64 {
    let mut steps: Vec<f64> = Vec::new();
    for s in seqs {
        let sm = smooth(*s, smooth_window);
        for i in 1..s.t {
            let a = &sm[(i - 1) * s.d..i * s.d];
            let b = &sm[i * s.d..(i + 1) * s.d];
            steps.push(
                a.iter()
                    .zip(b)
                    .map(|(x, y)| (x - y) * (x - y))
                    .sum::<f64>()
                    .sqrt(),
            );
        }
    }
    if steps.is_empty() {
        return 0.0;
    }
    let k = ((steps.len() - 1) as f64 * q).round() as usize;
    steps.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    steps[k]
}

/// Smoothing window (odd, frames) for a data set whose median length is `t_med`.
pub fn smooth_window(t_med: usize) -> usize {
    if t_med >= 50 {
        5
    } else if t_med >= 20 {
        3
    } else {
        1
    }
}

/// Derives every unset parameter. `alpha` and `noise` override the derived values when
/// given (and then feed the rules that depend on them).
pub fn derive(seqs: &[Seq<'_>], alpha: Option<f64>, noise: Option<&[f64]>) -> Result<Defaults> {
    let d = seqs
        .first()
        .map(|s| s.d)
        .ok_or_else(|| PrimError::InvalidInput("no sequences given".into()))?;
    let floors: Vec<Vec<f64>> = seqs.iter().map(|s| noise_floor(*s)).collect();
    let noise_floor: Vec<f64> = (0..d)
        .map(|k| {
            let mut v: Vec<f64> = floors.iter().map(|f| f[k]).collect();
            median(&mut v)
        })
        .collect();
    let mut lens: Vec<usize> = seqs.iter().map(|s| s.t).collect();
    lens.sort_unstable();
    let smooth_window = smooth_window(lens[lens.len() / 2]);
    let floor_norm = noise_floor.iter().map(|s| s * s).sum::<f64>().sqrt();
    let jitter = 3.0 * floor_norm / (smooth_window as f64).sqrt();
    let arc_lengths: Vec<f64> = seqs
        .iter()
        .map(|s| arc_length(*s, smooth_window, jitter))
        .collect();
    let alpha = match alpha {
        Some(a) => a,
        None => {
            let mut sorted = arc_lengths.clone();
            sorted.sort_by(|a, b| a.total_cmp(b));
            let q10 = sorted[(sorted.len() - 1) / 10];
            let a = (q10 / 8.0)
                .max(4.0 * jitter)
                .max(2.0 * step_quantile(seqs, smooth_window, 0.9));
            if !(a > 0.0 && a.is_finite()) {
                return Err(PrimError::InvalidInput(
                    "every sequence has zero arc length (the data never moves), so no covering scale can be derived; pass alpha= explicitly or give sequences that move".into(),
                ));
            }
            a
        }
    };
    if !(alpha.is_finite() && alpha > 0.0) {
        return Err(PrimError::param(
            "alpha",
            format!("must be a positive finite arc length, got {alpha}"),
        ));
    }
    let arc_step = jitter.max(0.5 * alpha);
    let noise = match noise {
        Some(n) => n.to_vec(),
        None => noise_floor
            .iter()
            .map(|f| (f * f + (alpha / 4.0).powi(2)).sqrt())
            .collect(),
    };
    let mut fpa: Vec<f64> = seqs
        .iter()
        .zip(&arc_lengths)
        .filter(|(_, l)| **l > 0.0)
        .map(|(s, l)| s.t as f64 * alpha / l)
        .collect();
    let segment_frames = if fpa.is_empty() {
        lens[lens.len() / 2].max(2) / 2
    } else {
        median(&mut fpa).round().max(2.0) as usize
    };
    Ok(Defaults {
        noise_floor,
        sequence_floors: floors,
        smooth_window,
        arc_step,
        alpha,
        noise,
        segment_frames,
        arc_lengths,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn noise_floor_recovers_white_noise() {
        let mut rng = SplitMix64::new(5);
        let t = 5000;
        let x: Vec<f64> = (0..t)
            .flat_map(|i| {
                let s = i as f64 / t as f64;
                [
                    10.0 * s + 0.3 * rng.normal(),
                    (3.0 * s).sin() + 0.1 * rng.normal(),
                ]
            })
            .collect();
        let f = noise_floor(Seq::new(&x, t, 2).unwrap());
        assert!((f[0] - 0.3).abs() < 0.02, "{f:?}");
        assert!((f[1] - 0.1).abs() < 0.01, "{f:?}");
    }

    #[test]
    fn alpha_scales_with_the_data() {
        let mk =
            |scale: f64| -> Vec<f64> { (0..100).flat_map(|i| [scale * i as f64, 0.0]).collect() };
        let a = mk(1.0);
        let b = mk(1000.0);
        let da = derive(&[Seq::new(&a, 100, 2).unwrap()], None, None).unwrap();
        let db = derive(&[Seq::new(&b, 100, 2).unwrap()], None, None).unwrap();
        assert!((db.alpha / da.alpha - 1000.0).abs() < 1e-6);
        assert!((db.noise[1] / da.noise[1] - 1000.0).abs() < 1e-6);
    }

    #[test]
    fn the_noise_floor_is_the_median_of_the_sequences_floors() {
        let mut rng = SplitMix64::new(9);
        let data: Vec<Vec<f64>> = [0.1, 0.4, 0.2, 0.3]
            .iter()
            .map(|s| {
                (0..200)
                    .flat_map(|i| [i as f64 * 0.05 + s * rng.normal(), s * rng.normal()])
                    .collect()
            })
            .collect();
        let seqs: Vec<Seq<'_>> = data.iter().map(|x| Seq::new(x, 200, 2).unwrap()).collect();
        let d = derive(&seqs, None, None).unwrap();
        assert_eq!(d.sequence_floors.len(), 4);
        for (f, s) in d.sequence_floors.iter().zip(&seqs) {
            assert_eq!(f, &noise_floor(*s), "in input order");
        }
        for k in 0..2 {
            let mut v: Vec<f64> = d.sequence_floors.iter().map(|f| f[k]).collect();
            v.sort_by(f64::total_cmp);
            assert_eq!(
                d.noise_floor[k],
                0.5 * (v[1] + v[2]),
                "even count: the mean of the middle two"
            );
        }
    }

    #[test]
    fn constant_data_needs_an_explicit_alpha() {
        let x = vec![1.0; 20];
        let s = Seq::new(&x, 10, 2).unwrap();
        assert!(derive(&[s], None, None).is_err());
        assert!(derive(&[s], Some(1.0), None).is_ok());
    }
}
