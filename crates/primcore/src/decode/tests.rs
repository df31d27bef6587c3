use super::oracle::{branching_demos, brute_force, fit_2d, viterbi, Lattice, BRANCH_ENDS};
use super::*;
use crate::hmm::{MergeRule, State};
use crate::interrupt::Never;
use crate::seq::Seq;
use proptest::prelude::*;

proptest! {
    /// The table Viterbi that the decoders are checked against finds the best path.
    #[test]
    fn the_oracle_equals_brute_force(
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

/// The table Viterbi of `model` over the `t` frames `x`: the reference of HMM decoding.
fn model_oracle(model: &Model, x: &[f64], t: usize) -> Option<Decoded> {
    let (preds, start) = (model.log_predecessors(), model.log_start());
    let log_b = model.log_emissions(x, t);
    let lat = Lattice {
        log_start: &start,
        preds: &preds,
        log_b: &log_b,
        n_base: model.n_states(),
        map: None,
        accept: None,
    };
    viterbi(&lat, t)
}

/// A model fitted to four 2-D curves that fan out, and a noisy test sequence of `t` frames.
fn fan_model(seed: u64, t: usize) -> (Model, Vec<Vec<f64>>, Vec<f64>) {
    let mut rng = crate::rng::SplitMix64::new(seed);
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
    let model = fit_2d(&data, 0.7, 0.2).model;
    let x: Vec<f64> = (0..t)
        .flat_map(|i| {
            let u = (i % 80) as f64 / 80.0;
            [5.0 * u + 0.3 * rng.normal(), u + 0.3 * rng.normal()]
        })
        .collect();
    (model, data, x)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    /// Exact decoding of the HMM equals the table Viterbi bit for bit, in one pass or
    /// checkpointed.
    #[test]
    fn exact_decoding_equals_the_table_viterbi(seed in 0u64..500, t in 1usize..700) {
        let (model, _, x) = fan_model(seed, t);
        let want = model_oracle(&model, &x, t);
        let g = model_graph(&model).unwrap();
        let em = crate::emission::Emissions::new(&model);
        let used: Vec<usize> = (0..model.n_states()).collect();
        for budget in [usize::MAX, 64, 1] {
            let got = exact::decode(&g, Columns { em: &em, used: &used }, Seq::new(&x, t, 2).unwrap(), &Never, budget).unwrap();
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

/// Long sequences compute the emissions of the next chunk on another core while the
/// current one is relaxed: the same path and score as the table Viterbi, on one thread
/// (no pipeline) and on two, in one pass and checkpointed, at lengths around the chunks.
#[test]
fn pipelined_exact_decoding_equals_the_table_viterbi() {
    for (seed, t) in [
        (1u64, exact::PIPELINE_MIN),
        (2, exact::PIPELINE_MIN + 1),
        (3, 4099),
        (4, 6000),
    ] {
        let (model, _, x) = fan_model(seed, t);
        let want = model_oracle(&model, &x, t).unwrap();
        let g = model_graph(&model).unwrap();
        let em = crate::emission::Emissions::new(&model);
        let used: Vec<usize> = (0..model.n_states()).collect();
        let decode = |budget: usize| {
            let cols = Columns {
                em: &em,
                used: &used,
            };
            exact::decode(&g, cols, Seq::new(&x, t, 2).unwrap(), &Never, budget)
                .unwrap()
                .unwrap()
        };
        let check = |got: Decoded, case: &str| {
            assert_eq!(
                want.logprob.to_bits(),
                got.logprob.to_bits(),
                "t={t} {case}"
            );
            assert_eq!(want.path, got.path, "t={t} {case}");
        };
        // from outside any pool (the global one, entered once)
        check(decode(usize::MAX), "global pool");
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            for budget in [usize::MAX, 4096] {
                let got = pool.install(|| decode(budget));
                check(got, &format!("threads={threads} budget={budget}"));
            }
        }
        // the other core computing all, most, half or none of each chunk's emissions
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        for fraction in [1.0, 0.7, 0.5, 0.0] {
            let cols = Columns {
                em: &em,
                used: &used,
            };
            let seq = Seq::new(&x, t, 2).unwrap();
            let got = two
                .install(|| exact::decode_fixed_share(&g, cols, seq, usize::MAX, fraction))
                .unwrap()
                .unwrap();
            check(got, &format!("share {fraction}"));
        }
    }
}

#[test]
fn beam_decoding_with_a_wide_beam_equals_the_exact_one() {
    let (model, data, _) = fan_model(9, 1);
    for x in &data {
        let exact = decode_model(&model, Seq::new(x, 60, 2).unwrap(), Beam::EXACT, &Never).unwrap();
        let wide = decode_model(
            &model,
            Seq::new(x, 60, 2).unwrap(),
            Beam::new(1e6).unwrap(),
            &Never,
        )
        .unwrap();
        let (a, b) = (exact.unwrap(), wide.unwrap());
        assert_eq!(a.path, b.path);
        assert!((a.logprob - b.logprob).abs() < 1e-9);
    }
}

/// The reference of the path decoder, apart from the trie: every valid path decoded alone
/// as a left-right chain by the table Viterbi; the best by ln P(x, path) + prior, the
/// first path on ties. Returns (path index, decoded).
fn best_valid_path(
    model: &Model,
    paths: &[Vec<usize>],
    prior: Option<&[f64]>,
    x: &[f64],
    t: usize,
) -> Option<(usize, Decoded)> {
    let rows = model.transition_rows();
    let lp = |i: usize, j: usize| {
        rows[i]
            .iter()
            .find(|e| e.0 == j)
            .map_or(f64::NEG_INFINITY, |e| e.1.ln())
    };
    let log_b = model.log_emissions(x, t);
    let start = model.log_start();
    let mut best: Option<(usize, Decoded, f64)> = None;
    for (pi, p) in paths.iter().enumerate() {
        if p.is_empty() {
            continue;
        }
        let k = p.len();
        let chain_start: Vec<f64> = (0..k)
            .map(|i| {
                if i == 0 {
                    start[p[0]]
                } else {
                    f64::NEG_INFINITY
                }
            })
            .collect();
        let preds: Vec<Vec<(usize, f64)>> = (0..k)
            .map(|i| {
                let mut v = vec![(i, lp(p[i], p[i]))];
                if i > 0 {
                    v.push((i - 1, lp(p[i - 1], p[i])));
                }
                v
            })
            .collect();
        let accept: Vec<bool> = (0..k).map(|i| i == k - 1).collect();
        let lat = Lattice {
            log_start: &chain_start,
            preds: &preds,
            log_b: &log_b,
            n_base: model.n_states(),
            map: Some(p),
            accept: Some(&accept),
        };
        if let Some(mut d) = viterbi(&lat, t) {
            let key = d.logprob + prior.map_or(0.0, |pr| pr[pi]);
            if best.as_ref().is_none_or(|b| key > b.2) {
                d.path = d.path.iter().map(|&i| p[i]).collect();
                best = Some((pi, d, key));
            }
        }
    }
    best.map(|(pi, d, _)| (pi, d))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// The compiled path decoder (the trie, exact and with an unbounded beam) equals the
    /// best valid path decoded path by path.
    #[test]
    fn the_path_decoder_returns_the_best_valid_path(seed in 0u64..1000, t in 2usize..80) {
        let mut rng = crate::rng::SplitMix64::new(seed);
        let data = branching_demos(&mut rng, 5, |k| 30 + 3 * k);
        let f = fit_2d(&data, 1.0, 0.2);
        let target = BRANCH_ENDS[(seed % 3) as usize];
        let x: Vec<f64> = (0..t).flat_map(|i| {
            let u = i as f64 / t as f64;
            [target.0 * u + 0.5 * rng.normal(), target.1 * u * u + 0.5 * rng.normal()]
        }).collect();
        let prior: Vec<f64> = (0..f.paths.len()).map(|i| -0.3 * (i % 3) as f64).collect();
        for prior in [None, Some(prior)] {
            let dec = match &prior {
                None => PathDecoder::new(&f.model, &f.paths).unwrap(),
                Some(p) => PathDecoder::with_prior(&f.model, &f.paths, p.clone()).unwrap(),
            };
            let want = best_valid_path(&f.model, &f.paths, prior.as_deref(), &x, t);
            let sq = Seq::new(&x, t, 2).unwrap();
            for beam in [f64::INFINITY, 1e300] {
                let got = dec.decode(sq, Beam::new(beam).unwrap()).unwrap();
                match (&want, got) {
                    (None, None) => {}
                    (Some((wa, da)), Some((wb, db))) => {
                        prop_assert!((da.logprob - db.logprob).abs() <= 1e-9 * (1.0 + da.logprob.abs()));
                        prop_assert_eq!(&da.path, &db.path);
                        // equal state paths of two valid paths (one a repeat of the other)
                        // give the first index
                        prop_assert_eq!(f.paths[*wa].clone(), f.paths[wb].clone());
                    }
                    (a, b) => prop_assert!(false, "{:?} vs {:?}", a, b),
                }
            }
        }
    }
}

/// A hand-built 1-D model: states with the given means (unit variance), transition counts
/// and start counts.
fn hand_model(means: &[f64], trans: &[(usize, usize, f64)], start: &[(usize, f64)]) -> Model {
    let mut m = Model::empty(1, MergeRule::Fusion, 1e-6);
    for &mu in means {
        let g = crate::gaussian::Gaussian::new(vec![mu], nalgebra::DMatrix::identity(1, 1), 1e-6)
            .unwrap();
        m.push_state(State::new(g, 0));
    }
    for &(i, j, c) in trans {
        m.trans[i].insert(j, c);
    }
    for &(i, c) in start {
        m.start.insert(i, c);
    }
    m.n_types = 1;
    m
}

#[test]
fn the_path_decoder_only_returns_valid_paths() {
    // 0 -> 1 -> 2 and 0 -> 3; valid paths [0, 1] and [0, 3]; the data follow 0, 1, 2
    let model = hand_model(
        &[0.0, 10.0, 20.0, -10.0],
        &[
            (0, 0, 2.0),
            (0, 1, 1.0),
            (0, 3, 1.0),
            (1, 1, 1.0),
            (1, 2, 1.0),
            (2, 2, 1.0),
            (3, 3, 1.0),
        ],
        &[(0, 1.0)],
    );
    let x = [0.0, 10.0, 20.0];
    let dec = PathDecoder::new(&model, &[vec![0, 1], vec![0, 3]]).unwrap();
    for beam in [Beam::EXACT, Beam::new(50.0).unwrap()] {
        let (which, d) = dec
            .decode(Seq::new(&x, 3, 1).unwrap(), beam)
            .unwrap()
            .unwrap();
        assert_eq!(which, 0);
        assert_eq!(d.path, vec![0, 1, 1]);
    }
    // without the constraint the HMM goes on to state 2
    let free = decode_model(&model, Seq::new(&x, 3, 1).unwrap(), Beam::EXACT, &Never)
        .unwrap()
        .unwrap();
    assert_eq!(free.path, vec![0, 1, 2]);
}

#[test]
fn the_prior_decides_between_equally_likely_paths() {
    // 0 -> 1 and 0 -> 2 with equal probabilities; states 1 and 2 emit identically
    let model = hand_model(
        &[0.0, 5.0, 5.0],
        &[
            (0, 0, 2.0),
            (0, 1, 1.0),
            (0, 2, 1.0),
            (1, 1, 1.0),
            (2, 2, 1.0),
        ],
        &[(0, 1.0)],
    );
    let x = [0.0, 0.0, 5.0, 5.0];
    let paths = [vec![0, 1], vec![0, 2]];
    let plain = PathDecoder::new(&model, &paths).unwrap();
    let sq = Seq::new(&x, 4, 1).unwrap();
    let (first, pd) = plain.decode(sq, Beam::EXACT).unwrap().unwrap();
    assert_eq!(first, 0, "ties go to the earlier node");
    for (prior, want) in [
        ([0.9f64.ln(), 0.1f64.ln()], 0),
        ([0.1f64.ln(), 0.9f64.ln()], 1),
    ] {
        let dec = PathDecoder::with_prior(&model, &paths, prior.to_vec()).unwrap();
        for beam in [Beam::EXACT, Beam::new(30.0).unwrap()] {
            let (which, d) = dec.decode(sq, beam).unwrap().unwrap();
            assert_eq!(which, want);
            // the returned score is the likelihood, without the prior
            assert!((d.logprob - pd.logprob).abs() < 1e-12);
        }
    }
}

#[test]
fn a_sequence_of_the_wrong_dimension_is_refused() {
    let model = hand_model(&[0.0], &[(0, 0, 1.0)], &[(0, 1.0)]);
    let dec = PathDecoder::new(&model, &[vec![0]]).unwrap();
    let x = [0.0, 1.0];
    let err = dec
        .decode(Seq::new(&x, 1, 2).unwrap(), Beam::EXACT)
        .unwrap_err();
    assert!(err.to_string().contains("dimension"), "{err}");
    assert!(PathDecoder::new(&model, &[vec![0, 3]]).is_err());
}

#[test]
fn collapse_removes_repeats() {
    assert_eq!(collapse(&[1, 1, 2, 2, 2, 3, 1]), vec![1, 2, 3, 1]);
}

/// Exact decoding of `model`'s HMM over the 1-D frames `x` equals the table Viterbi, bit
/// for bit.
fn assert_exact_equals_the_oracle(model: &Model, x: &[f64], t: usize) {
    let want = model_oracle(model, x, t).unwrap();
    let got = decode_model(model, Seq::new(x, t, 1).unwrap(), Beam::EXACT, &Never)
        .unwrap()
        .unwrap();
    assert_eq!(
        (got.path, got.logprob.to_bits()),
        (want.path, want.logprob.to_bits())
    );
}

/// The path decoder of `paths` over the 1-D frames `x`, exact and with an unbounded beam,
/// finds the path oracle's path; returns the decoder (for checks of its graph).
fn assert_path_decoder_equals_the_oracle(
    model: &Model,
    paths: &[Vec<usize>],
    x: &[f64],
    t: usize,
) -> PathDecoder {
    let dec = PathDecoder::new(model, paths).unwrap();
    let (wa, da) = best_valid_path(model, paths, None, x, t).unwrap();
    for beam in [Beam::EXACT, Beam::new(1e300).unwrap()] {
        let (wb, db) = dec
            .decode(Seq::new(x, t, 1).unwrap(), beam)
            .unwrap()
            .unwrap();
        assert_eq!((wa, &da.path), (wb, &db.path));
        assert!((da.logprob - db.logprob).abs() < 1e-9);
    }
    dec
}

/// Runs of the dense kernel (a chain's states, a trie path's nodes: contiguous slices, each
/// candidate order, each node its own column or not) against the table Viterbi and the
/// path oracle, and the runs the graphs are cut into.
#[test]
fn runs_equal_the_references() {
    use super::graph::Stretch;
    // 0..10 then two branches: 10..20 and 20..30 (entered from 9), and 29 -> 19
    let means: Vec<f64> = (0..30).map(|i| i as f64 * 1.5).collect();
    let mut trans = Vec::new();
    for i in 0..30 {
        trans.push((i, i, 3.0));
        if i != 19 && i != 29 {
            trans.push((i, i + 1, 1.0));
        }
    }
    trans.push((9, 20, 1.0));
    trans.push((29, 19, 1.0));
    let model = hand_model(&means, &trans, &[(0, 1.0)]);
    let mut rng = crate::rng::SplitMix64::new(11);
    let t = 120;
    let x: Vec<f64> = (0..t)
        .map(|i| 30.0 * i as f64 / t as f64 + 1.5 * rng.normal())
        .collect();
    let runs = |st: &[Stretch]| -> Vec<(u32, u32, bool)> {
        st.iter()
            .filter_map(|s| match *s {
                Stretch::Run {
                    lo, hi, stay_first, ..
                } => Some((lo, hi, stay_first)),
                Stretch::Pairs { .. } => None,
            })
            .collect()
    };
    // the HMM itself: each state's candidates in source order, j - 1 before j
    let g = model_graph(&model).unwrap();
    assert!(
        runs(&g.pairs.stretches).iter().any(|r| !r.2),
        "{:?}",
        g.pairs.stretches
    );
    assert_exact_equals_the_oracle(&model, &x, t);
    // tries: the first path's nodes are states 0..20, the second's new ones 20..30 (a run
    // from node 21 on), and with 29 -> 19 state 19 in two nodes (columns not the nodes)
    for paths in [
        vec![(0..20).collect::<Vec<_>>(), (0..10).chain(20..30).collect()],
        vec![
            (0..20).collect(),
            (0..10).chain(20..30).chain([19]).collect(),
        ],
    ] {
        let dec = assert_path_decoder_equals_the_oracle(&model, &paths, &x, t);
        let st = &dec.graph.pairs.stretches;
        let r = runs(st);
        assert!(
            r.iter().all(|r| r.2) && r.iter().any(|r| r.0 == 21),
            "{st:?}"
        );
        // none across a word of back-pointer bits
        assert!(st.iter().all(|s| match *s {
            Stretch::Run { lo, hi, .. } | Stretch::Pairs { lo, hi } => (hi - 1) / 64 == lo / 64,
        }));
    }
    // a chain of 150 states: runs cut at 64 and 128 (words of back-pointer bits), as the
    // HMM and as the trie of two of its paths
    let means: Vec<f64> = (0..150).map(|i| i as f64).collect();
    let trans: Vec<(usize, usize, f64)> = (0..150)
        .flat_map(|i| [(i, i, 4.0), (i, (i + 1).min(149), 1.0)])
        .collect();
    let chain = hand_model(&means, &trans, &[(0, 1.0)]);
    let t = 400;
    let x: Vec<f64> = (0..t)
        .map(|i| 150.0 * i as f64 / t as f64 + rng.normal())
        .collect();
    let g = model_graph(&chain).unwrap();
    assert!(runs(&g.pairs.stretches).iter().any(|r| r.0 == 64));
    assert_exact_equals_the_oracle(&chain, &x, t);
    let paths = vec![(0..150).collect::<Vec<_>>(), (0..100).collect()];
    let dec = assert_path_decoder_equals_the_oracle(&chain, &paths, &x, t);
    assert!(runs(&dec.graph.pairs.stretches)
        .iter()
        .any(|r| r.0 == 128 && r.2));
}

/// Every layout of the dense kernel (any in-degree; pairs; pairs with the node itself
/// first; each node its own column or not) against the table Viterbi and the path oracle.
#[test]
fn every_kernel_layout_equals_the_references() {
    // three ways into state 3 (in-degree 4 with its self-loop: the general kernel)
    let model = hand_model(
        &[0.0, 4.0, 8.0, 12.0, 2.0],
        &[
            (0, 0, 2.0),
            (0, 1, 1.0),
            (0, 2, 1.0),
            (0, 4, 1.0),
            (1, 1, 2.0),
            (1, 3, 1.0),
            (2, 2, 2.0),
            (2, 3, 1.0),
            (4, 4, 2.0),
            (4, 3, 1.0),
            (3, 3, 1.0),
        ],
        &[(0, 1.0)],
    );
    let mut rng = crate::rng::SplitMix64::new(3);
    let t = 40;
    let x: Vec<f64> = (0..t)
        .map(|i| 12.0 * i as f64 / t as f64 + 2.0 * rng.normal())
        .collect();
    assert!(model.log_predecessors().iter().any(|p| p.len() > 2));
    assert_eq!(model_graph(&model).unwrap().pairs.wide, vec![3]);
    assert_exact_equals_the_oracle(&model, &x, t);
    // a left-right chain: pairs whose first candidate is the previous state
    let chain = hand_model(
        &[0.0, 6.0, 12.0],
        &[
            (0, 0, 3.0),
            (0, 1, 1.0),
            (1, 1, 3.0),
            (1, 2, 1.0),
            (2, 2, 1.0),
        ],
        &[(0, 1.0)],
    );
    let g = model_graph(&chain).unwrap();
    assert!(!g.pairs.stay_first && g.pairs.wide.is_empty());
    assert_exact_equals_the_oracle(&chain, &x, t);
    // tries: each node its own state, and state 3 in three nodes
    for paths in [
        vec![vec![0, 1, 3], vec![0, 4]],
        vec![vec![0, 1, 3], vec![0, 2, 3], vec![0, 4, 3]],
    ] {
        let dec = assert_path_decoder_equals_the_oracle(&model, &paths, &x, t);
        let p = &dec.graph.pairs;
        assert!(p.stay_first);
        assert_eq!(p.own_column, paths.len() == 2);
    }
}

/// The dense kernel's sweep (each word as one run, then the nodes outside runs patched)
/// gives the stretch loop's scores, bits and ranks bit for bit, on chains (candidates
/// coming first; one with a node of four predecessors) and on tries (staying first) whose
/// paths branch inside words and across them, for scores with ties and -inf.
#[test]
fn the_sweep_equals_the_stretch_loop() {
    use super::graph::Graph;
    use super::kernel::{pull, Bits, Ranks};
    let means: Vec<f64> = (0..150).map(|i| i as f64).collect();
    let trans: Vec<(usize, usize, f64)> = (0..150)
        .flat_map(|i| [(i, i, 4.0), (i, (i + 1).min(149), 1.0)])
        .collect();
    let chain = hand_model(&means, &trans, &[(0, 1.0)]);
    let mut rng = crate::rng::SplitMix64::new(5);
    let t = 200;
    let x: Vec<f64> = (0..t)
        .map(|i| 150.0 * i as f64 / t as f64 + rng.normal())
        .collect();
    let mut graphs: Vec<Graph> = vec![model_graph(&chain).unwrap()];
    // the chain with the branches' jumps (19 -> 64, 39 -> 100), for the second trie
    let jumps = [(19, 64, 1.0), (39, 100, 1.0)];
    let branching = hand_model(
        &means,
        &trans.iter().chain(&jumps).copied().collect::<Vec<_>>(),
        &[(0, 1.0)],
    );
    for (model, paths) in [
        (
            &chain,
            vec![(0..150).collect::<Vec<usize>>(), (0..100).collect()],
        ),
        // new nodes numbered in order, each its own state: branches at node 64 (the first
        // of a word) from 19 and at node 100 from 39
        (
            &branching,
            vec![
                (0..64).collect(),
                (0..20).chain(64..100).collect(),
                (0..40).chain(100..150).collect(),
            ],
        ),
    ] {
        let dec = assert_path_decoder_equals_the_oracle(model, &paths, &x, t);
        graphs.push(dec.graph.clone());
    }
    // node 64 with four predecessors (63, itself, 19, 39): a wide node, kept by ranks
    let wide_jumps = [(19, 64, 1.0), (39, 64, 1.0)];
    let wide = hand_model(
        &means,
        &trans.iter().chain(&wide_jumps).copied().collect::<Vec<_>>(),
        &[(0, 1.0)],
    );
    let wide_graph = model_graph(&wide).unwrap();
    assert_eq!(wide_graph.pairs.wide, vec![64]);
    assert_exact_equals_the_oracle(&wide, &x, t);
    graphs.push(wide_graph);
    let pick = [f64::NEG_INFINITY, 0.0, -1.5, -3.0];
    for g in graphs {
        assert!(g.pairs.sweep.is_some(), "{:?}", g.pairs.stretches);
        let mut stretches = g.clone();
        stretches.pairs.sweep = None;
        let n = g.n();
        let words = n.div_ceil(64);
        for round in 0..50 {
            // few distinct values (ties, -inf) in early rounds, then continuous ones
            let score: Vec<f64> = (0..n + 1)
                .map(|_| {
                    let u = rng.uniform();
                    if round < 25 {
                        pick[(u * 4.0) as usize % 4]
                    } else {
                        -30.0 * u
                    }
                })
                .collect();
            let row: Vec<f64> = (0..n).map(|_| -5.0 * rng.uniform()).collect();
            let (mut na, mut nb) = (vec![0.0; n], vec![0.0; n]);
            let (mut wa, mut wb) = (vec![0u64; words], vec![0u64; words]);
            if g.pairs.wide.is_empty() {
                // bits only where no node has more than two candidates
                pull(&g, &score, &row, &mut na, &mut Bits(&mut wa));
                pull(&stretches, &score, &row, &mut nb, &mut Bits(&mut wb));
                assert!(na.iter().zip(&nb).all(|(a, b)| a.to_bits() == b.to_bits()));
                assert_eq!(wa, wb);
            }
            let (mut ra, mut rb) = (vec![9u16; n], vec![9u16; n]);
            pull(&g, &score, &row, &mut na, &mut Ranks(&mut ra));
            pull(&stretches, &score, &row, &mut nb, &mut Ranks(&mut rb));
            assert!(na.iter().zip(&nb).all(|(a, b)| a.to_bits() == b.to_bits()));
            assert_eq!(ra, rb);
        }
    }
}
