//! Ghost-marker spikes: a marker that jumps away for a few frames and back, as optical
//! motion capture produces when a reflection is taken for the marker.
//!
//! A frame is a spike when it lies further from the componentwise median of the
//! `2 window + 1` frames around it than both ten times the marker noise floor
//! ([`crate::defaults::noise_floor`], the norm over the dimensions) and five times the upper
//! quartile of such residuals in the sequence. Smooth motion, even fast, stays next to its
//! running median (the median of a monotone stretch is its middle frame), and a run of
//! outlying frames only counts when the marker jumps into it and out of it by more than the
//! same limit and three times the typical step of the motion around it (the tip of a fast
//! out-and-back motion leaves the median step by step), so only
//! isolated excursions of up to `window` frames are touched. Spikes are replaced by linear
//! interpolation between the nearest good frames (the nearest good frame at the ends).
//! Cost O(t d w) (a sliding median per dimension).

use crate::seq::Seq;

/// Replaces the spikes of a row-major `t x d` sequence in place; returns how many frames
/// were replaced. Sequences shorter than `2 window + 1` frames are left alone.
pub fn repair_spikes(data: &mut [f64], t: usize, d: usize, window: usize) -> usize {
    if t < 2 * window + 1 || d == 0 || data.len() != t * d {
        return 0;
    }
    let floor = match Seq::new(data, t, d) {
        Ok(s) => crate::defaults::noise_floor(s)
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt(),
        Err(_) => return 0,
    };
    // distance of every frame from the running median of its window (edges repeat)
    let mut resid = vec![0.0; t];
    for k in 0..d {
        let x = |g: usize| data[g.min(t - 1) * d + k];
        for (f, (r, m)) in resid
            .iter_mut()
            .zip(running_median(t, window, x))
            .enumerate()
        {
            let dv = data[f * d + k] - m;
            *r += dv * dv;
        }
    }
    for r in &mut resid {
        *r = r.sqrt();
    }
    let mut sorted = resid.clone();
    let q = (0.75 * (t - 1) as f64).round() as usize;
    sorted.select_nth_unstable_by(q, |a, b| a.total_cmp(b));
    let limit = (10.0 * floor).max(5.0 * sorted[q]);
    if !(limit > 0.0 && limit.is_finite()) {
        return 0;
    }
    let mut bad: Vec<bool> = resid.iter().map(|&r| r > limit).collect();
    // a spike jumps away and back: a run of outlying frames is one only when the step into
    // it and the step out of it (where they exist) are both larger than the limit. A fast
    // reversal of real motion leaves its running median too, but step by step.
    let step = |a: usize, b: usize| -> f64 {
        (0..d)
            .map(|k| (data[a * d + k] - data[b * d + k]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let mut f = 0;
    while f < t {
        if !bad[f] {
            f += 1;
            continue;
        }
        let start = f;
        while f < t && bad[f] {
            f += 1;
        }
        for b in &mut bad[start..f] {
            *b = false;
        }
        // the typical step of the motion around the run, its own steps excluded
        let mut around: Vec<f64> = (start.saturating_sub(2 * window + 1)..start.saturating_sub(1))
            .chain(f + 1..(f + 2 * window + 1).min(t))
            .filter(|&g| g + 1 < t)
            .map(|g| step(g, g + 1))
            .collect();
        let local = if around.is_empty() {
            0.0
        } else {
            let mid = around.len() / 2;
            around.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
            around[mid]
        };
        let need = limit.max(3.0 * local);
        // the spike proper: from the first jump into the run to the last jump out of it
        // (neighbours of a spike lie off their running median too, the spike pulls it)
        let jump = |g: usize| g > 0 && g < t && step(g - 1, g) > need;
        let first_in = (start..f).find(|&g| jump(g)).or((start == 0).then_some(0));
        if let Some(a) = first_in {
            let last_out = (a + 1..=f)
                .rev()
                .find(|&g| jump(g))
                .or((f == t).then_some(t));
            if let Some(b) = last_out {
                if b > a && !(a == 0 && b == t) {
                    for v in &mut bad[a..b] {
                        *v = true;
                    }
                }
            }
        }
    }
    let good: Vec<usize> = (0..t).filter(|&f| !bad[f]).collect();
    if good.is_empty() || good.len() == t {
        return 0;
    }
    let mut next = 0usize; // index into `good` of the first good frame after f
    for f in 0..t {
        while next < good.len() && good[next] <= f {
            next += 1;
        }
        if !bad[f] {
            continue;
        }
        let (a, b) = (
            next.checked_sub(1).map(|i| good[i]),
            good.get(next).copied(),
        );
        for k in 0..d {
            data[f * d + k] = match (a, b) {
                (Some(a), Some(b)) => {
                    let w = (f - a) as f64 / (b - a) as f64;
                    data[a * d + k] + w * (data[b * d + k] - data[a * d + k])
                }
                (Some(a), None) => data[a * d + k],
                (None, Some(b)) => data[b * d + k],
                (None, None) => data[f * d + k],
            };
        }
    }
    bad.iter().filter(|&&b| b).count()
}

/// The median of the `2 w + 1` values `x(f - w) ..= x(f + w)` for every f in `0..t` (indices
/// below 0 read `x(0)`; `x` clamps those past the end), in the order of `f64::total_cmp`. The
/// window slides: in a sorted buffer, the value that enters each step takes the place of the
/// one that leaves and moves to its own, O(w) per frame instead of a selection over the
/// whole window. The buffer holds `total_cmp`'s integer keys (its order, one compare each).
fn running_median(t: usize, w: usize, x: impl Fn(usize) -> f64) -> Vec<f64> {
    // total_cmp's key: the bits, the magnitude bits flipped for negative values (the map is
    // its own inverse)
    let key = |v: i64| v ^ (((v >> 63) as u64) >> 1) as i64;
    let at = |f: usize, o: usize| key(x((f + o).saturating_sub(w)).to_bits() as i64);
    let mut win: Vec<i64> = (0..=2 * w).map(|o| at(0, o)).collect();
    win.sort_unstable();
    let mut out = Vec::with_capacity(t);
    for f in 0..t {
        out.push(f64::from_bits(key(win[w]) as u64));
        if f + 1 < t {
            // window f + 1 is window f without at(f, 0) and with at(f + 1, 2 w)
            let (gone, new) = (at(f, 0), at(f + 1, 2 * w));
            let mut i = win.partition_point(|&v| v < gone);
            win[i] = new;
            while i > 0 && win[i - 1] > win[i] {
                win.swap(i - 1, i);
                i -= 1;
            }
            while i + 1 < win.len() && win[i + 1] < win[i] {
                win.swap(i, i + 1);
                i += 1;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn spikes_are_replaced_and_smooth_motion_is_not() {
        let mut rng = SplitMix64::new(7);
        let t = 400;
        let clean: Vec<f64> = (0..t)
            .flat_map(|i| {
                let s = i as f64 / t as f64;
                [
                    300.0 * s * s + 0.5 * rng.normal(),
                    50.0 * (6.0 * s).sin() + 0.5 * rng.normal(),
                ]
            })
            .collect();
        let mut x = clean.clone();
        assert_eq!(
            repair_spikes(&mut x, t, 2, 3),
            0,
            "smooth motion is left alone"
        );
        assert_eq!(x, clean);
        for (f, len) in [(50usize, 1usize), (200, 3), (390, 2)] {
            for g in f..(f + len).min(t) {
                x[g * 2] += 120.0;
            }
        }
        let n = repair_spikes(&mut x, t, 2, 3);
        assert_eq!(n, 6);
        for (a, b) in x.iter().zip(&clean) {
            assert!((a - b).abs() < 5.0, "{a} vs {b}");
        }
    }

    #[test]
    fn a_fast_reversal_of_real_motion_is_not_a_spike() {
        // quiet, then 0 -> 60 -> 0 over 20 frames, then quiet
        let mut rng = SplitMix64::new(8);
        let t = 200;
        let x: Vec<f64> = (0..t)
            .map(|i| {
                let u = i as f64 - 90.0;
                let bump = if (0.0..20.0).contains(&u) {
                    60.0 * (1.0 - (u - 10.0).abs() / 10.0)
                } else {
                    0.0
                };
                bump + 0.3 * rng.normal()
            })
            .collect();
        let mut y = x.clone();
        assert_eq!(repair_spikes(&mut y, t, 1, 3), 0);
        assert_eq!(x, y);
    }

    /// The sliding median equals the median selected afresh from every window (the values
    /// of `total_cmp` order, so the same bits), with the edges repeated, ties and signed
    /// zeros included.
    #[test]
    fn the_running_median_equals_a_selection_per_window() {
        let mut rng = SplitMix64::new(11);
        for (t, w) in [(1, 0), (1, 3), (5, 3), (7, 3), (40, 1), (200, 3), (60, 7)] {
            let v: Vec<f64> = (0..t)
                .map(|_| match (rng.uniform() * 4.0) as usize {
                    0 => 0.0,
                    1 => -0.0,
                    2 => (rng.uniform() * 3.0).floor(),
                    _ => rng.normal(),
                })
                .collect();
            let x = |g: usize| v[g.min(t - 1)];
            let got = running_median(t, w, x);
            for (f, m) in got.iter().enumerate() {
                let mut win: Vec<f64> = (0..=2 * w).map(|o| x((f + o).saturating_sub(w))).collect();
                win.select_nth_unstable_by(w, |a, b| a.total_cmp(b));
                assert_eq!(m.to_bits(), win[w].to_bits(), "t {t} w {w} frame {f}");
            }
        }
    }

    #[test]
    fn short_or_constant_sequences_are_left_alone() {
        let mut x = vec![1.0; 10];
        assert_eq!(repair_spikes(&mut x, 5, 2, 3), 0);
        let mut y = vec![2.0; 40];
        assert_eq!(repair_spikes(&mut y, 20, 2, 3), 0);
    }
}
