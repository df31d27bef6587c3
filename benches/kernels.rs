//! Criterion benches of the primcore kernels, each at sizes growing 10x so the cost growth
//! is visible (`cargo bench`). Expected: covering O(T), Viterbi O(T (N + E)), suffix
//! automaton O(n log s), DP LCS O(n m), merging O(k M) per chain.
#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use primcore::covering::{cover, CoverConfig, Covering};
use primcore::decode::{Beam, PathDecoder};
use primcore::emission::Emissions;
use primcore::fit::{decode, fit, FitConfig};
use primcore::hmm::MergeRule;
use primcore::lcs::longest_common;
use primcore::rng::SplitMix64;
use primcore::seq::Seq;
use std::hint::black_box;

/// A smooth 3-D random walk of `t` frames with marker noise.
fn trajectory(t: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed);
    let mut x = [0.0; 3];
    let mut v = [1.0, 0.0, 0.0];
    let mut out = Vec::with_capacity(t * 3);
    for _ in 0..t {
        for k in 0..3 {
            v[k] = 0.98 * v[k] + 0.05 * rng.normal();
            x[k] += v[k];
            out.push(x[k] + 0.05 * rng.normal());
        }
    }
    out
}

fn config(alpha: f64) -> CoverConfig {
    CoverConfig {
        covering: Covering::ArcLength { alpha },
        noise: vec![alpha / 4.0; 3],
        min_covar: 1e-6,
        n_augment: 0,
        seed: 0,
        smooth_window: 5,
        arc_step: alpha / 2.0,
        max_frames: 0,
    }
}

fn bench_cover(c: &mut Criterion) {
    let mut g = c.benchmark_group("cover");
    for t in [1_000usize, 10_000, 100_000] {
        let x = trajectory(t, 1);
        g.throughput(Throughput::Elements(t as u64));
        g.bench_with_input(BenchmarkId::from_parameter(t), &x, |b, x| {
            b.iter(|| cover(black_box(Seq::new(x, t, 3).unwrap()), &config(4.0), 0).unwrap())
        });
    }
    g.finish();
}

/// Near-repetitions of a few prototype paths, to fit a realistic merged model.
fn repetitions(n: usize, t: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| {
            let proto = trajectory(t, (i % 8) as u64);
            let mut rng = SplitMix64::new(1000 + i as u64);
            proto.iter().map(|v| v + 0.2 * rng.normal()).collect()
        })
        .collect()
}

fn fit_config() -> FitConfig {
    FitConfig {
        cover: config(4.0),
        theta: None,
        rule: MergeRule::Fusion,
        online: false,
    }
}

fn bench_fit(c: &mut Criterion) {
    let mut g = c.benchmark_group("fit");
    g.sample_size(10);
    for n in [40usize, 400] {
        let data = repetitions(n, 300);
        let seqs: Vec<Seq<'_>> = data.iter().map(|x| Seq::new(x, 300, 3).unwrap()).collect();
        g.throughput(Throughput::Elements((n * 300) as u64));
        g.bench_with_input(BenchmarkId::new("sequences_x300", n), &seqs, |b, s| {
            b.iter(|| fit(black_box(s), &fit_config()).unwrap())
        });
    }
    g.finish();
}

fn bench_viterbi(c: &mut Criterion) {
    let data = repetitions(80, 300);
    let seqs: Vec<Seq<'_>> = data.iter().map(|x| Seq::new(x, 300, 3).unwrap()).collect();
    let model = fit(&seqs, &fit_config()).unwrap().model;
    let mut g = c.benchmark_group("viterbi");
    for t in [1_000usize, 10_000, 100_000] {
        let x: Vec<f64> = data.iter().flatten().copied().cycle().take(t * 3).collect();
        g.throughput(Throughput::Elements(t as u64));
        g.bench_with_input(
            BenchmarkId::new(format!("states_{}", model.n_states()), t),
            &x,
            |b, x| b.iter(|| decode(&model, black_box(Seq::new(x, t, 3).unwrap())).unwrap()),
        );
    }
    g.finish();
}

fn bench_emissions(c: &mut Criterion) {
    let data = repetitions(80, 300);
    let seqs: Vec<Seq<'_>> = data.iter().map(|x| Seq::new(x, 300, 3).unwrap()).collect();
    let model = fit(&seqs, &fit_config()).unwrap().model;
    let em = Emissions::new(&model);
    let mut g = c.benchmark_group("emissions");
    for t in [1_000usize, 10_000] {
        let x: Vec<f64> = data.iter().flatten().copied().cycle().take(t * 3).collect();
        g.throughput(Throughput::Elements((t * model.n_states()) as u64));
        g.bench_with_input(
            BenchmarkId::new(format!("batched_states_{}", model.n_states()), t),
            &x,
            |b, x| b.iter(|| em.table(black_box(x), t)),
        );
        let cols: Vec<usize> = (0..model.n_states()).collect();
        let mut out = vec![0.0; t * model.n_states()];
        g.bench_with_input(
            BenchmarkId::new(format!("into_buffer_states_{}", model.n_states()), t),
            &x,
            |b, x| b.iter(|| em.fill_columns(black_box(x), t, &cols, &mut out)),
        );
    }
    g.finish();
}

/// A model of `n` single-Gaussian states in `d` dimensions with random full covariances.
fn random_model(d: usize, n: usize, rng: &mut SplitMix64) -> primcore::hmm::Model {
    use primcore::gaussian::Gaussian;
    use primcore::hmm::{Model, State};
    let mut m = Model::empty(d, MergeRule::Mixture, 1e-6);
    for _ in 0..n {
        let a = nalgebra::DMatrix::from_fn(d, d, |_, _| rng.normal());
        let cov = &a * a.transpose() + nalgebra::DMatrix::identity(d, d) * 0.1;
        let mean = (0..d).map(|_| 3.0 * rng.normal()).collect();
        m.states
            .push(State::new(Gaussian::new(mean, cov, 0.0).unwrap(), 0));
    }
    m
}

/// One kernel per dimension (d >= 3 the expanded form, beside its triangular form; d <= 2
/// by state): 256 frames of a random model into a buffer, per state and frame.
fn bench_emissions_by_dim(c: &mut Criterion) {
    let mut rng = SplitMix64::new(3);
    let mut g = c.benchmark_group("emissions_by_dim");
    let t = 256;
    for (d, n) in [
        (1usize, 300usize),
        (2, 716),
        (3, 223),
        (4, 200),
        (6, 116),
        (9, 100),
    ] {
        let em = Emissions::new(&random_model(d, n, &mut rng));
        let x: Vec<f64> = (0..t * d).map(|_| 3.0 * rng.normal()).collect();
        let cols: Vec<usize> = (0..n).collect();
        let mut out = vec![0.0; t * n];
        g.throughput(Throughput::Elements((t * n) as u64));
        g.bench_with_input(
            BenchmarkId::new(format!("d{d}_states_{n}"), t),
            &x,
            |b, x| b.iter(|| em.fill_columns(black_box(x), t, &cols, &mut out)),
        );
        if em.expanded() {
            // the same densities in the triangular form, for comparison
            let tri = em.clone().triangular();
            g.bench_with_input(
                BenchmarkId::new(format!("d{d}_states_{n}_triangular"), t),
                &x,
                |b, x| b.iter(|| tri.fill_columns(black_box(x), t, &cols, &mut out)),
            );
        }
    }
    g.finish();
}

/// The grammar-constrained decoder on the valid paths of the training sequences.
fn bench_path_decoder(c: &mut Criterion) {
    let data = repetitions(80, 300);
    let seqs: Vec<Seq<'_>> = data.iter().map(|x| Seq::new(x, 300, 3).unwrap()).collect();
    let f = fit(&seqs, &fit_config()).unwrap();
    let dec = PathDecoder::new(&f.model, &f.paths).unwrap();
    let mut g = c.benchmark_group("path_decoder");
    for t in [100usize, 300, 3_000] {
        let x: Vec<f64> = data[3][..t.min(300) * 3]
            .iter()
            .copied()
            .cycle()
            .take(t * 3)
            .collect();
        g.throughput(Throughput::Elements(t as u64));
        for (name, beam) in [("exact", f64::INFINITY), ("beam500", 500.0)] {
            let beam = Beam::new(beam).unwrap();
            g.bench_with_input(
                BenchmarkId::new(format!("{name}_nodes_{}", dec.n_nodes()), t),
                &x,
                |b, x| b.iter(|| dec.decode(Seq::new(black_box(x), t, 3).unwrap(), beam)),
            );
        }
    }
    g.finish();
}

/// The online recogniser over the looped path trie, exact and with a beam.
fn bench_stream(c: &mut Criterion) {
    use primcore::stream::{OnlineDecoder, StreamSpec};
    use std::sync::Arc;
    let data = repetitions(80, 300);
    let seqs: Vec<Seq<'_>> = data.iter().map(|x| Seq::new(x, 300, 3).unwrap()).collect();
    let f = fit(&seqs, &fit_config()).unwrap();
    let mut paths = f.paths.clone();
    paths.sort();
    paths.dedup();
    let mut g = c.benchmark_group("stream");
    g.sample_size(10);
    for beam in [f64::INFINITY, 200.0] {
        let dec = PathDecoder::new(&f.model, &paths).unwrap();
        let state_prim = (0..f.model.n_states()).map(|s| (s as u32, 0)).collect();
        let spec = Arc::new(StreamSpec::new(dec, state_prim, 0.5, beam, 100_000).unwrap());
        for t in [10_000usize, 100_000] {
            let x: Vec<f64> = data.iter().flatten().copied().cycle().take(t * 3).collect();
            g.throughput(Throughput::Elements(t as u64));
            g.bench_with_input(BenchmarkId::new(format!("beam_{beam}"), t), &x, |b, x| {
                b.iter(|| {
                    let mut on = OnlineDecoder::new(Arc::clone(&spec));
                    let mut n = 0;
                    for chunk in x.chunks(3000) {
                        n += on.push(chunk, chunk.len() / 3).unwrap().len();
                    }
                    n + on.close().unwrap().len()
                })
            });
        }
    }
    g.finish();
}

fn dp_lcs(a: &[u32], b: &[u32]) -> usize {
    let mut prev = vec![0usize; b.len() + 1];
    let mut cur = vec![0usize; b.len() + 1];
    let mut best = 0;
    for &x in a {
        for (j, &y) in b.iter().enumerate() {
            cur[j + 1] = if x == y { prev[j] + 1 } else { 0 };
            best = best.max(cur[j + 1]);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    best
}

fn bench_lcs(c: &mut Criterion) {
    let mut g = c.benchmark_group("longest_common");
    for n in [1_000usize, 10_000, 100_000] {
        let mut rng = SplitMix64::new(5);
        let a: Vec<u32> = (0..n).map(|_| (rng.next_u64() % 50) as u32).collect();
        let mut b: Vec<u32> = (0..n).map(|_| (rng.next_u64() % 50) as u32).collect();
        b[n / 3..n / 3 + 20].copy_from_slice(&a[n / 2..n / 2 + 20]);
        g.throughput(Throughput::Elements(2 * n as u64));
        g.bench_with_input(
            BenchmarkId::new("suffix_automaton", n),
            &(a.clone(), b.clone()),
            |bn, (a, b)| bn.iter(|| longest_common(&[a.as_slice(), b.as_slice()], &[0, 1])),
        );
        if n <= 10_000 {
            g.bench_with_input(BenchmarkId::new("dp", n), &(a, b), |bn, (a, b)| {
                bn.iter(|| dp_lcs(black_box(a), black_box(b)))
            });
        }
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_cover,
    bench_fit,
    bench_viterbi,
    bench_emissions,
    bench_emissions_by_dim,
    bench_path_decoder,
    bench_stream,
    bench_lcs
);
criterion_main!(benches);
