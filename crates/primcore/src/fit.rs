//! The learning pipeline of thesis Ch. 4 in one call: cover every sequence, derive theta,
//! merge the chains one by one (in a canonical order), consolidate the states the greedy pass
//! left closer than theta ([`crate::consolidate`]), decode every training sequence on the
//! final model, and drop
//! the states no training sequence visits (they cannot change any training path, and every
//! remaining state then belongs to a primitive).
//!
//! With `online` the state paths are those assigned while the model was built (Sec. 5.2,
//! Fig. 5.7: the online primitive detection) instead of the Viterbi paths on the final model
//! (Sec. 4.2.4, batch). [`partial_fit`] merges further sequences into a fitted model without
//! the earlier data.

use crate::covering::{cover, Chain, CoverConfig};
use crate::decode::{collapse, Decoded};
use crate::error::{PrimError, Result};
use crate::hmm::{MergeRule, Model};
use crate::interrupt::{check, Interrupt, Never};
use crate::merge::{default_theta, MergeOutcome};
use crate::seq::Seq;
use std::collections::BTreeSet;

/// Parameters of [`fit`].
#[derive(Debug, Clone)]
pub struct FitConfig {
    pub cover: CoverConfig,
    /// Merge threshold on the symmetric KL; `None`: the rule of Sec. 5.6.5.
    pub theta: Option<f64>,
    pub rule: MergeRule,
    /// Use the paths assigned during merging (online primitives) instead of Viterbi paths.
    pub online: bool,
}

/// A fitted model and what the fit learned about its training sequences.
#[derive(Debug, Clone)]
pub struct Fitted {
    pub model: Model,
    pub theta: f64,
    /// Collapsed Viterbi state path of every training sequence.
    pub paths: Vec<Vec<usize>>,
    /// ln P(x, best path) of every training sequence.
    pub logprob: Vec<f64>,
    /// Merge outcome of every sequence (model ids before pruning).
    pub outcomes: Vec<MergeOutcome>,
    /// The covering chain of every sequence: what [`refit_with`] needs instead of the data.
    pub chains: Vec<Chain>,
}

/// Viterbi decoding of one sequence on a model. O(t (N + E) + t N d^2).
pub fn decode(model: &Model, seq: Seq<'_>) -> Result<Decoded> {
    decode_with(model, seq, &Never)
}

/// [`decode`] with Ctrl-C checks: the exact, checkpointed decoder
/// ([`crate::decode::decode_model`]), which never allocates T x N tables.
pub fn decode_with(model: &Model, seq: Seq<'_>, stop: &dyn Interrupt) -> Result<Decoded> {
    decode_beam_with(model, seq, crate::decode::Beam::EXACT, stop)
}

/// [`decode_with`] within a beam ([`crate::decode::decode_model`]).
pub fn decode_beam_with(
    model: &Model,
    seq: Seq<'_>,
    beam: crate::decode::Beam,
    stop: &dyn Interrupt,
) -> Result<Decoded> {
    let decoded = crate::decode::decode_model(model, seq, beam, stop)?;
    decoded.ok_or_else(|| PrimError::NoPath(NO_PATH.into()))
}

const NO_PATH: &str =
    "the sequence has zero probability under the model (no state path reaches its end)";

/// [`decode_beam_with`] of every sequence of a batch, in parallel and in input order, with
/// the model compiled once for all of them. Each sequence is checked (at least one frame,
/// finite, the model's dimension) and its errors name it.
pub fn decode_many_with(
    model: &Model,
    seqs: &[Seq<'_>],
    beam: crate::decode::Beam,
    stop: &dyn Interrupt,
) -> Result<Vec<Decoded>> {
    decode_many_compiled(&crate::decode::ModelDecoder::new(model)?, seqs, beam, stop)
}

/// [`decode_many_with`] with the model already compiled (callers that decode with one model
/// again and again keep its [`crate::decode::ModelDecoder`]: compiling costs O(N d^3 + E),
/// about 0.1 ms for 215 6-D states, as much as decoding 300 frames).
pub fn decode_many_compiled(
    decoder: &crate::decode::ModelDecoder,
    seqs: &[Seq<'_>],
    beam: crate::decode::Beam,
    stop: &dyn Interrupt,
) -> Result<Vec<Decoded>> {
    crate::batch::par_map(
        seqs.len(),
        |i| {
            let seq = seqs[i];
            crate::seq::validate(std::slice::from_ref(&seq), 1)
                .and_then(|_| decoder.decode(seq, beam, stop))
                .map_err(|e| e.for_sequence(i))?
                .ok_or_else(|| {
                    // a batch names the sequence; one sequence reads as it always did
                    PrimError::NoPath(if seqs.len() > 1 {
                        format!("sequence {i}: {NO_PATH}")
                    } else {
                        NO_PATH.into()
                    })
                })
        },
        stop,
    )
}

/// Fits the merged model to `seqs` (see the module doc).
pub fn fit(seqs: &[Seq<'_>], cfg: &FitConfig) -> Result<Fitted> {
    fit_with(seqs, cfg, &Never)
}

/// [`fit`], asking `stop` between sequences whether to give up.
pub fn fit_with(seqs: &[Seq<'_>], cfg: &FitConfig, stop: &dyn Interrupt) -> Result<Fitted> {
    let d = crate::seq::validate(seqs, 2)?;
    cfg.cover.validate(d)?;
    if let Some(th) = cfg.theta {
        if !(th.is_finite() && th > 0.0) {
            return Err(PrimError::param(
                "theta",
                format!("must be a positive finite KL distance, got {th}"),
            ));
        }
    }
    let chains: Vec<Chain> = seqs
        .iter()
        .enumerate()
        .map(|(i, s)| check(stop).and_then(|_| cover(*s, &cfg.cover, i)))
        .collect::<Result<_>>()?;
    let (mut model, theta, outcomes) = merge_chains(&chains, d, cfg, stop)?;
    let mut decoded: Vec<Decoded> = seqs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            check(stop)?;
            decode(&model, *s).map_err(|e| PrimError::seq(i, e.to_string()))
        })
        .collect::<Result<_>>()?;
    if cfg.online {
        let paths: Vec<Vec<usize>> = outcomes.iter().map(|o| collapse(&o.ids)).collect();
        let (model, paths) = canonical(model, paths);
        return Ok(Fitted {
            theta,
            paths,
            logprob: decoded.iter().map(|d| d.logprob).collect(),
            model,
            outcomes,
            chains,
        });
    }
    let used: BTreeSet<usize> = decoded
        .iter()
        .flat_map(|d| d.path.iter().copied())
        .collect();
    let old = model.retain(&used);
    let new_of = inverse(&old);
    for dd in &mut decoded {
        for s in &mut dd.path {
            *s = new_of[*s];
        }
    }
    Ok(Fitted {
        theta,
        paths: decoded.iter().map(|d| collapse(&d.path)).collect(),
        logprob: decoded.iter().map(|d| d.logprob).collect(),
        model,
        outcomes,
        chains,
    })
}

/// Merges `chains` (of dimension `d`) into one model in the canonical order and consolidates
/// it: the model, theta, and the merge outcome of every chain (input order, final ids).
pub(crate) fn merge_chains(
    chains: &[Chain],
    d: usize,
    cfg: &FitConfig,
    stop: &dyn Interrupt,
) -> Result<(Model, f64, Vec<MergeOutcome>)> {
    let theta = cfg.theta.unwrap_or_else(|| default_theta(chains));
    let mut model = Model::empty(d, cfg.rule, cfg.cover.min_covar);
    let mut outcomes: Vec<Option<MergeOutcome>> = vec![None; chains.len()];
    for i in canonical_order(chains) {
        check(stop)?;
        let o = model
            .merge_chain(&chains[i], theta)
            .map_err(|e| PrimError::seq(i, format!("could not be merged: {e}")))?;
        outcomes[i] = Some(o);
    }
    let mut outcomes: Vec<MergeOutcome> = outcomes.into_iter().flatten().collect();
    let map = crate::consolidate::consolidate_with(&mut model, theta, stop)?;
    for o in &mut outcomes {
        for s in &mut o.ids {
            *s = map[*s];
        }
    }
    Ok((model, theta, outcomes))
}

/// Exact incremental fit: the model `fit` with `online` paths would give on all the earlier
/// sequences and `seqs` together, built from the earlier sequences' covering chains (`old`,
/// as [`Fitted::chains`] returned them) and the new data; the earlier frames are not needed.
/// Because the chains are merged in the canonical order, the result does not depend on how
/// the data was chunked or ordered. `cfg.theta = None` derives theta from all the chains.
/// Cost: that of merging all the chains again, O(total chain states x model states).
/// The returned paths (assigned, collapsed) and chains cover `old` then `seqs`; `logprob`
/// covers `seqs` only.
pub fn refit_with(
    old: &[Chain],
    seqs: &[Seq<'_>],
    cfg: &FitConfig,
    stop: &dyn Interrupt,
) -> Result<Fitted> {
    // no new sequences: the stored chains alone (merging fit states)
    let d = if seqs.is_empty() {
        old.iter()
            .find_map(|c| c.states.first())
            .map(|g| g.dim())
            .ok_or_else(|| {
                PrimError::InvalidInput(
                    "no sequences given and no stored chains: nothing to fit".into(),
                )
            })?
    } else {
        crate::seq::validate(seqs, 2)?
    };
    cfg.cover.validate(d)?;
    if let Some(g) = old.iter().find_map(|c| c.states.first()) {
        if g.dim() != d {
            return Err(PrimError::InvalidInput(format!(
                "sequences have dimension {d} but the model was fitted on dimension {}",
                g.dim()
            )));
        }
    }
    let mut chains: Vec<Chain> = old.to_vec();
    for (i, s) in seqs.iter().enumerate() {
        check(stop)?;
        chains.push(cover(*s, &cfg.cover, i)?);
    }
    let (model, theta, outcomes) = merge_chains(&chains, d, cfg, stop).map_err(|e| match e {
        PrimError::InvalidSequence { index, problem } if index >= old.len() => {
            PrimError::InvalidSequence {
                index: index - old.len(),
                problem,
            }
        }
        PrimError::InvalidSequence { index, problem } => {
            PrimError::InvalidInput(format!("earlier sequence {index}: {problem}"))
        }
        e => e,
    })?;
    let paths: Vec<Vec<usize>> = outcomes.iter().map(|o| collapse(&o.ids)).collect();
    let (model, paths) = canonical(model, paths);
    let logprob = seqs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            check(stop)?;
            decode(&model, *s)
                .map(|dd| dd.logprob)
                .map_err(|e| PrimError::seq(i, e.to_string()))
        })
        .collect::<Result<_>>()?;
    Ok(Fitted {
        model,
        theta,
        paths,
        logprob,
        outcomes,
        chains,
    })
}

/// The order in which [`fit`] merges the chains, a function of the data alone so that the
/// fitted model does not depend on the order of the input: the chains with the fewest states
/// first (a short motion lays down the states of the common prefix, and longer ones extend
/// it, as pushes over one, two, three squares nest in Fig. 4.12), ties broken by the frame
/// count and the bits of the chain (a function of the data, and available without it).
fn canonical_order(chains: &[Chain]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..chains.len()).collect();
    let key = |i: usize| {
        let c = &chains[i];
        let mut bits: Vec<u64> = Vec::new();
        for g in &c.states {
            bits.extend(g.mean().iter().map(|v| v.to_bits()));
            bits.extend(g.cov().iter().map(|v| v.to_bits()));
        }
        (c.states.len(), c.frames.iter().sum::<usize>(), bits)
    };
    order.sort_by_cached_key(|&i| key(i));
    order
}

fn inverse(old: &[usize]) -> Vec<usize> {
    let mut new_of = vec![usize::MAX; old.iter().copied().max().map_or(0, |m| m + 1)];
    for (n, &o) in old.iter().enumerate() {
        new_of[o] = n;
    }
    new_of
}

/// Keeps the states on `paths`, renumbered in rank (topological) order, and maps the paths.
fn canonical(mut model: Model, paths: Vec<Vec<usize>>) -> (Model, Vec<Vec<usize>>) {
    let used: BTreeSet<usize> = paths.iter().flatten().copied().collect();
    let new_of = inverse(&model.retain(&used));
    let paths = paths
        .into_iter()
        .map(|p| p.into_iter().map(|s| new_of[s]).collect())
        .collect();
    (model, paths)
}

/// The result of [`partial_fit`].
#[derive(Debug, Clone)]
pub struct Update {
    pub model: Model,
    /// New id of every state of the previous model.
    pub renumber: Vec<usize>,
    /// Collapsed assigned state path of every new sequence (new ids).
    pub paths: Vec<Vec<usize>>,
    pub outcomes: Vec<MergeOutcome>,
}

/// Merges `seqs` into a copy of `model` with the covering and threshold of the original fit
/// (the model is left unchanged on error). Only the model is needed, never earlier data.
/// States are renumbered in rank order afterwards; `renumber` maps the old ids.
pub fn partial_fit(
    model: &Model,
    seqs: &[Seq<'_>],
    cover_cfg: &CoverConfig,
    theta: f64,
) -> Result<Update> {
    partial_fit_with(model, seqs, cover_cfg, theta, &Never)
}

/// [`partial_fit`], asking `stop` between sequences whether to give up.
pub fn partial_fit_with(
    model: &Model,
    seqs: &[Seq<'_>],
    cover_cfg: &CoverConfig,
    theta: f64,
    stop: &dyn Interrupt,
) -> Result<Update> {
    let d = crate::seq::validate(seqs, 2)?;
    if model.n_states() > 0 && d != model.d {
        return Err(PrimError::InvalidInput(format!(
            "sequences have dimension {d} but the model was fitted on dimension {}",
            model.d
        )));
    }
    cover_cfg.validate(d)?;
    let mut m = model.clone();
    let n_old = m.n_states();
    let mut outcomes = Vec::with_capacity(seqs.len());
    for (i, s) in seqs.iter().enumerate() {
        check(stop)?;
        let ch = cover(*s, cover_cfg, i)?;
        outcomes.push(
            m.merge_chain(&ch, theta)
                .map_err(|e| PrimError::seq(i, format!("could not be merged: {e}")))?,
        );
    }
    let new_of = crate::consolidate::consolidate_with(&mut m, theta, stop)?;
    Ok(Update {
        renumber: new_of[..n_old].to_vec(),
        paths: outcomes
            .iter()
            .map(|o| collapse(&o.ids).into_iter().map(|s| new_of[s]).collect())
            .collect(),
        model: m,
        outcomes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::covering::Covering;
    use crate::primitives::extract;
    use crate::rng::SplitMix64;

    fn polyline(points: &[(f64, f64)], per: usize, noise: f64, rng: &mut SplitMix64) -> Vec<f64> {
        let mut x = Vec::new();
        for w in points.windows(2) {
            for s in 0..per {
                let a = s as f64 / per as f64;
                x.push(w[0].0 + a * (w[1].0 - w[0].0) + noise * rng.normal());
                x.push(w[0].1 + a * (w[1].1 - w[0].1) + noise * rng.normal());
            }
        }
        x
    }

    #[test]
    fn two_curves_end_to_end() {
        let mut rng = SplitMix64::new(1);
        let a = polyline(&[(0.0, 0.0), (5.0, 0.0), (10.0, 3.0)], 60, 0.01, &mut rng);
        let b = polyline(&[(0.0, 0.0), (5.0, 0.0), (8.0, -4.0)], 60, 0.01, &mut rng);
        let seqs = [
            Seq::new(&a, a.len() / 2, 2).unwrap(),
            Seq::new(&b, b.len() / 2, 2).unwrap(),
        ];
        let dfl = crate::defaults::derive(&seqs, None, None).unwrap();
        let cfg = FitConfig {
            cover: CoverConfig {
                covering: Covering::ArcLength { alpha: dfl.alpha },
                noise: dfl.noise.clone(),
                min_covar: 1e-6,
                n_augment: 0,
                seed: 0,
                smooth_window: dfl.smooth_window,
                arc_step: dfl.arc_step,
                max_frames: 0,
            },
            theta: None,
            rule: MergeRule::Fusion,
            online: false,
        };
        let f = fit(&seqs, &cfg).unwrap();
        let e = extract(&f.paths);
        assert_eq!(e.primitives.len(), 3, "{:?} {:?}", f.paths, e);
        assert_eq!(e.paths[0][0], e.paths[1][0]);
        // rows sum to one after pruning
        for row in f.model.transition_rows() {
            let s: f64 = row.iter().map(|x| x.1).sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn partial_fit_gives_the_structure_of_fit() {
        let mut rng = SplitMix64::new(3);
        let a = polyline(&[(0.0, 0.0), (5.0, 0.0), (10.0, 3.0)], 60, 0.01, &mut rng);
        let b = polyline(&[(0.0, 0.0), (5.0, 0.0), (8.0, -4.0)], 60, 0.01, &mut rng);
        let seqs = [
            Seq::new(&a, a.len() / 2, 2).unwrap(),
            Seq::new(&b, b.len() / 2, 2).unwrap(),
        ];
        let cover = crate::covering::test_config(1.0, 0.25);
        let cfg = FitConfig {
            cover: cover.clone(),
            theta: Some(1.5),
            rule: MergeRule::Fusion,
            online: true,
        };
        let whole = fit(&seqs, &cfg).unwrap();
        let first = fit(&seqs[..1], &cfg).unwrap();
        let up = partial_fit(&first.model, &seqs[1..], &cover, 1.5).unwrap();
        assert_eq!(up.model.n_states(), whole.model.n_states());
        let old: Vec<usize> = first.paths[0].iter().map(|&s| up.renumber[s]).collect();
        // same primitives up to the numbering of the states (fit merges in canonical order)
        let shape = |e: crate::primitives::Extraction| {
            let mut v: Vec<(bool, usize)> = e
                .primitives
                .iter()
                .zip(&e.shared)
                .map(|(p, s)| (*s, p.len()))
                .collect();
            v.sort();
            v
        };
        assert_eq!(
            shape(extract(&[old, up.paths[0].clone()])),
            shape(extract(&whole.paths))
        );
        // the model passed in is untouched
        assert_eq!(first.model.n_states(), first.paths[0].len());
    }

    fn three_paths(rng: &mut SplitMix64) -> Vec<Vec<f64>> {
        let ends = [(10.0, 3.0), (8.0, -4.0), (5.0, 6.0)];
        (0..7)
            .map(|k| {
                let e = ends[k % 3];
                let per = 40 + 7 * k;
                polyline(&[(0.0, 0.0), (5.0, 0.0), e], per, 0.02, rng)
            })
            .collect()
    }

    #[test]
    fn refit_in_chunks_equals_one_fit_in_any_order() {
        let mut rng = SplitMix64::new(11);
        let data = three_paths(&mut rng);
        let seqs: Vec<Seq> = data
            .iter()
            .map(|x| Seq::new(x, x.len() / 2, 2).unwrap())
            .collect();
        let cfg = FitConfig {
            cover: crate::covering::test_config(1.0, 0.1),
            theta: None,
            rule: MergeRule::Fusion,
            online: true,
        };
        let whole = fit(&seqs, &cfg).unwrap();
        // chunks 2 + 4 + 1, in the input order: same model, same paths
        let first = fit(&seqs[..2], &cfg).unwrap();
        let second = refit_with(&first.chains, &seqs[2..6], &cfg, &Never).unwrap();
        let third = refit_with(&second.chains, &seqs[6..], &cfg, &Never).unwrap();
        assert_eq!(third.model.to_parts(), whole.model.to_parts());
        assert_eq!(third.paths, whole.paths);
        assert_eq!(third.theta.to_bits(), whole.theta.to_bits());
        assert_eq!(third.logprob.len(), 1);
        // one at a time, in reverse: the same model
        let rev: Vec<Seq> = seqs.iter().rev().copied().collect();
        let mut acc = fit(&rev[..1], &cfg).unwrap();
        for s in &rev[1..] {
            acc = refit_with(&acc.chains, std::slice::from_ref(s), &cfg, &Never).unwrap();
        }
        assert_eq!(acc.model.to_parts(), whole.model.to_parts());
        let mut a = acc.paths.clone();
        let mut b = whole.paths.clone();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        // the chains alone, no new sequence (merging fit states): the same model again
        let again = refit_with(&whole.chains, &[], &cfg, &Never).unwrap();
        assert_eq!(again.model.to_parts(), whole.model.to_parts());
        assert_eq!(again.paths, whole.paths);
        assert!(refit_with(&[], &[], &cfg, &Never).is_err());
    }

    #[test]
    fn stored_chains_round_trip_bit_identically() {
        let mut rng = SplitMix64::new(12);
        let data = three_paths(&mut rng);
        let seqs: Vec<Seq> = data
            .iter()
            .map(|x| Seq::new(x, x.len() / 2, 2).unwrap())
            .collect();
        let cfg = FitConfig {
            cover: crate::covering::test_config(1.0, 0.1),
            theta: Some(1.0),
            rule: MergeRule::Fusion,
            online: true,
        };
        let f = fit(&seqs, &cfg).unwrap();
        let parts = crate::serial::ChainParts::from_chains(2, &f.chains);
        let back = parts.to_chains().unwrap();
        assert_eq!(back, f.chains);
        let mut bad = parts.clone();
        bad.covs[0] = -1.0;
        assert!(matches!(bad.to_chains(), Err(PrimError::ModelFormat(_))));
        let mut bad = parts.clone();
        bad.lens[0] += 1;
        assert!(matches!(bad.to_chains(), Err(PrimError::ModelFormat(_))));
        // a sequence of another dimension is refused with a clear error
        let x3 = vec![0.0; 30];
        let s3 = [Seq::new(&x3, 10, 3).unwrap()];
        assert!(refit_with(&f.chains, &s3, &cfg, &Never).is_err());
    }

    #[test]
    fn bad_sequences_are_named() {
        let a = vec![0.0, 0.0, 1.0, 1.0];
        let b = vec![0.0, f64::NAN, 1.0, 1.0];
        let seqs = [Seq::new(&a, 2, 2).unwrap(), Seq::new(&b, 2, 2).unwrap()];
        let cfg = FitConfig {
            cover: crate::covering::test_config(1.0, 0.1),
            theta: None,
            rule: MergeRule::Fusion,
            online: false,
        };
        let err = fit(&seqs, &cfg).unwrap_err();
        assert!(err.to_string().starts_with("sequence 1:"), "{err}");
    }
}
