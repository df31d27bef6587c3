//! The approximate recognition method of thesis Sec. 5.5.1.
//!
//! Cover the new sequence with Gaussians; walk through them, matching each to a model state
//! by symmetric KL, preferring the states the path can reach next (the start states at the
//! beginning of an action, else the current state and the states one or two transitions
//! ahead) and otherwise any model state (a variant seen in another training sequence).
//! When a Gaussian is different from every known state, the current action has ended: the rest of the
//! sequence is shifted so that it starts where the training sequences start (the origin, for
//! object-space models) and covered again. A long sequence with several manipulations
//! splits into one piece per action. Cost: O(T d^2) covering (a window ahead of the current
//! piece, doubled when too short, so the total stays near-linear in T) plus O(K r) KL
//! evaluations for K Gaussians and r reachable states, and O(K N) when a Gaussian falls back
//! to the nearest of all N states.

use crate::covering::{cover, CoverConfig};
use crate::error::{PrimError, Result};
use crate::hmm::Model;
use crate::seq::Seq;
use std::collections::BTreeSet;

/// Parameters of [`approximate`].
#[derive(Debug, Clone)]
pub struct ApproxConfig {
    pub cover: CoverConfig,
    /// A Gaussian matches a model state when their symmetric KL is below this (nats).
    pub theta: f64,
    /// Instead of the KL rule (pooled models): a segment matches state j when the per-frame
    /// log-likelihood of its frames under the state is at least `floors[j]` (the level the
    /// training segments of the state reach, see [`crate::pool::Pooled::floors`]).
    pub floors: Option<Vec<f64>>,
    /// Columns that are translated when a new action starts (all when empty).
    pub shift_cols: Vec<usize>,
    /// Where the shifted columns start (the mean start of the training sequences, each the
    /// mean of its first [`START_FRAMES`] frames).
    pub origin: Vec<f64>,
}

/// Frames averaged for where a piece starts (the learners measure where training sequences
/// start the same way).
pub const START_FRAMES: usize = 5;

/// One recognised piece: frames `start..stop` of the input and the matched model states
/// (empty: no Gaussian of the piece matched the model).
#[derive(Debug, Clone, PartialEq)]
pub struct ApproxPiece {
    pub start: usize,
    pub stop: usize,
    pub states: Vec<usize>,
}

/// How far segment `i` of the covering (Gaussian `g`, frame statistics `seg`) is from
/// matching state `j`: below 0 it matches; the smallest value is the best match. KL rule:
/// KL / theta - 1; floor rule: floor_j - the per-frame log-likelihood of the segment's
/// frames under the state (the statistic the floors were set on).
fn excess(
    model: &Model,
    j: usize,
    g: Option<&crate::gaussian::Gaussian>,
    seg: &crate::profile::SegStats,
    cfg: &ApproxConfig,
) -> f64 {
    let v = match (&cfg.floors, g) {
        (Some(f), _) => f[j] - seg.log_lik(&model.states[j].components[0].1) / seg.n,
        (None, Some(g)) => model.states[j].distance(g) / cfg.theta - 1.0,
        (None, None) => f64::INFINITY,
    };
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

fn reachable(model: &Model, rows: &[Vec<(usize, f64)>], cur: Option<usize>) -> BTreeSet<usize> {
    match cur {
        None => model.start.keys().copied().collect(),
        Some(c) => {
            let mut out = BTreeSet::from([c]);
            for &(j, _) in &rows[c] {
                out.insert(j);
                for &(k, _) in &rows[j] {
                    out.insert(k);
                }
            }
            out
        }
    }
}

/// Splits `seq` into recognised pieces (see the module doc).
pub fn approximate(model: &Model, seq: Seq<'_>, cfg: &ApproxConfig) -> Result<Vec<ApproxPiece>> {
    approximate_with(model, seq, cfg, &crate::interrupt::Never)
}

/// [`approximate`], asking `stop` before each covering window whether to give up.
pub fn approximate_with(
    model: &Model,
    seq: Seq<'_>,
    cfg: &ApproxConfig,
    stop: &dyn crate::interrupt::Interrupt,
) -> Result<Vec<ApproxPiece>> {
    let d = seq.d;
    if d != model.d {
        return Err(PrimError::InvalidInput(format!(
            "sequence has dimension {d} but the model was fitted on dimension {}",
            model.d
        )));
    }
    let cols: Vec<usize> = if cfg.shift_cols.is_empty() {
        (0..d).collect()
    } else {
        cfg.shift_cols.clone()
    };
    if cols.iter().any(|&c| c >= d) || cfg.origin.len() != cols.len() {
        return Err(PrimError::InvalidInput(
            "shift columns and origin do not match the data".into(),
        ));
    }
    match &cfg.floors {
        Some(f) if f.len() != model.n_states() => {
            return Err(PrimError::InvalidInput(format!(
                "{} state floors for a model of {} states",
                f.len(),
                model.n_states()
            )))
        }
        Some(_) => {}
        None if !(cfg.theta.is_finite() && cfg.theta > 0.0) => {
            return Err(PrimError::param("theta", "must be positive and finite"));
        }
        None => {}
    }
    let rows = model.transition_rows();
    let mut pieces: Vec<ApproxPiece> = Vec::new();
    let mut pos = 0usize;
    let mut buf: Vec<f64> = Vec::new();
    let mut window = 256usize;
    while pos < seq.t {
        crate::interrupt::check(stop)?;
        // Cover a window ahead rather than the whole rest (which would make long sequences
        // quadratic); the last two Gaussians of a window that ends before the sequence are
        // provisional (the covering of a truncated piece differs at its end), so a walk that
        // reaches them grows the window and starts again.
        let stop_at = (pos + window).min(seq.t);
        // where this piece starts: the mean of its first START_FRAMES frames (one frame would
        // carry its marker noise into every shifted frame)
        let k = START_FRAMES.min(stop_at - pos).max(1);
        let first: Vec<f64> = cols
            .iter()
            .map(|&c| (pos..pos + k).map(|f| seq.data[f * d + c]).sum::<f64>() / k as f64)
            .collect();
        buf.clear();
        buf.extend_from_slice(&seq.data[pos * d..stop_at * d]);
        for row in buf.chunks_exact_mut(d) {
            for (k, &c) in cols.iter().enumerate() {
                row[c] += cfg.origin[k] - first[k];
            }
        }
        let rest = Seq::new(&buf, stop_at - pos, d)?;
        // the floor rule needs the segments' frame statistics only; the KL rule their
        // (widened) Gaussians
        let (starts, gaussians): (Vec<usize>, Vec<Option<crate::gaussian::Gaussian>>) =
            if cfg.floors.is_some() {
                let b = crate::covering::segment_bounds(rest, &cfg.cover, 0)?;
                (b.iter().map(|s| s.0).collect(), vec![None; b.len()])
            } else {
                let chain = cover(rest, &cfg.cover, 0)?;
                (chain.starts, chain.states.into_iter().map(Some).collect())
            };
        let n_seg = starts.len();
        let segs: Vec<crate::profile::SegStats> = (0..n_seg)
            .map(|i| {
                let stop = starts.get(i + 1).copied().unwrap_or(rest.t);
                crate::profile::SegStats::from_rows(rest.rows(starts[i], stop), d)
            })
            .collect();
        let mut cur: Option<usize> = None;
        let mut states = Vec::new();
        let mut end = n_seg;
        for (i, g) in gaussians.iter().enumerate() {
            let seg = &segs[i];
            let nearest = |it: &mut dyn Iterator<Item = usize>| {
                it.map(|j| (excess(model, j, g.as_ref(), seg, cfg), j))
                    .min_by(|a, b| a.0.total_cmp(&b.0))
            };
            let mut best = nearest(&mut reachable(model, &rows, cur).into_iter());
            if cur.is_some() && best.is_none_or(|(e, _)| e >= 0.0) {
                best = nearest(&mut (0..model.n_states()));
            }
            match best {
                Some((e, j)) if e < 0.0 => {
                    if cur != Some(j) {
                        states.push(j);
                    }
                    cur = Some(j);
                }
                _ => {
                    end = i;
                    break;
                }
            }
        }
        let truncated = stop_at < seq.t;
        if truncated && end + 2 >= n_seg {
            window *= 2;
            continue;
        }
        // frames of this piece; an unmatched first Gaussian becomes an unknown piece of its own
        let (stop, states) = if end == 0 {
            (starts.get(1).map_or(stop_at, |s| pos + s), Vec::new())
        } else {
            (starts.get(end).map_or(stop_at, |s| pos + s), states)
        };
        match pieces.last_mut() {
            Some(last) if last.states.is_empty() && states.is_empty() => last.stop = stop,
            _ => pieces.push(ApproxPiece {
                start: pos,
                stop,
                states,
            }),
        }
        pos = stop;
        window = 256;
    }
    Ok(pieces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::{fit, FitConfig};
    use crate::hmm::MergeRule;

    fn line(dx: f64, dy: f64, t: usize) -> Vec<f64> {
        (0..t)
            .flat_map(|i| {
                let a = i as f64 / (t - 1) as f64;
                [a * dx, a * dy]
            })
            .collect()
    }

    fn cfg() -> CoverConfig {
        crate::covering::test_config(1.0, 0.25)
    }

    #[test]
    fn splits_two_actions_and_shifts_the_second() {
        let right = line(8.0, 0.0, 81);
        let down = line(0.0, -8.0, 81);
        let seqs = [
            Seq::new(&right, 81, 2).unwrap(),
            Seq::new(&down, 81, 2).unwrap(),
        ];
        let f = fit(
            &seqs,
            &FitConfig {
                cover: cfg(),
                theta: None,
                rule: MergeRule::Fusion,
                online: false,
            },
        )
        .unwrap();
        // right then down, continuing from where the first push ended
        let mut both = line(8.0, 0.0, 81);
        for v in line(0.0, -8.0, 81).chunks_exact(2).skip(1) {
            both.push(8.0 + v[0]);
            both.push(v[1]);
        }
        let t = both.len() / 2;
        let ac = ApproxConfig {
            cover: cfg(),
            theta: f.theta,
            floors: None,
            shift_cols: vec![],
            origin: vec![0.0, 0.0],
        };
        let pieces = approximate(&f.model, Seq::new(&both, t, 2).unwrap(), &ac).unwrap();
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        let split = pieces[0].stop as i64;
        assert!((split - 81).abs() <= 12, "split at {split}");
        assert_eq!(pieces[0].states, f.paths[0]);
        assert_eq!(pieces[1].states, f.paths[1]);
    }

    #[test]
    fn long_streams_are_windowed_and_split_per_action() {
        let right = line(8.0, 0.0, 81);
        let down = line(0.0, -8.0, 81);
        let seqs = [
            Seq::new(&right, 81, 2).unwrap(),
            Seq::new(&down, 81, 2).unwrap(),
        ];
        let cfg_fit = FitConfig {
            cover: cfg(),
            theta: None,
            rule: MergeRule::Fusion,
            online: false,
        };
        let f = fit(&seqs, &cfg_fit).unwrap();
        // 12 actions alternating right and down: 960 frames, several covering windows
        let mut x: Vec<f64> = vec![0.0, 0.0];
        let (mut ox, mut oy) = (0.0, 0.0);
        for k in 0..12 {
            let leg = if k % 2 == 0 { &right } else { &down };
            for v in leg.chunks_exact(2).skip(1) {
                x.push(ox + v[0]);
                x.push(oy + v[1]);
            }
            ox = x[x.len() - 2];
            oy = x[x.len() - 1];
        }
        let t = x.len() / 2;
        let ac = ApproxConfig {
            cover: cfg(),
            theta: 4.0 * f.theta,
            floors: None,
            shift_cols: vec![],
            origin: vec![0.0, 0.0],
        };
        let pieces = approximate(&f.model, Seq::new(&x, t, 2).unwrap(), &ac).unwrap();
        let actions: Vec<&ApproxPiece> = pieces.iter().filter(|p| !p.states.is_empty()).collect();
        assert_eq!(actions.len(), 12, "{pieces:?}");
        assert_eq!(pieces.last().unwrap().stop, t);
    }
}
