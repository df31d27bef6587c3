//! Exact Viterbi over a [`Graph`] of any length without T x N score tables: emissions are
//! computed in blocks of frames ([`Emissions::fill_columns`]; on long sequences, those of
//! the next chunk on a second core while this one relaxes the current chunk, the same
//! values either way) and back-pointers are ranks
//! in the predecessor lists (one bit per node when no node has more than two, else u16).
//! When the back-pointers of the whole sequence would exceed the budget, the forward pass
//! keeps only a checkpoint of the scores every K ~ sqrt(T) frames; the backtrace then
//! recomputes one segment at a time (twice the forward work, memory O(sqrt(T) N) plus the
//! path). The result is the same either way. Cost O(T (U d^2 + N + E)) for U columns.

use super::graph::Graph;
use super::kernel::{pull, Bits, NoBack, Ranks};
use super::{Columns, Decoded};
use crate::error::{PrimError, Result};
use crate::interrupt::Interrupt;
use crate::seq::Seq;

/// Memory budget (bytes) of the back-pointers of one pass; longer sequences are decoded in
/// checkpointed segments.
pub(crate) const BACK_BUDGET: usize = 64 << 20;

/// Frames per block of emissions.
const BLOCK: usize = 128;
/// Frames per chunk of emissions computed ahead on another core (pipelined sweeps): each
/// chunk is one hand-over between the cores (a `rayon::join`), so longer chunks pay it less
/// often. Measured on a 2-core AMD EPYC (Zen 3), one 10^5-frame sequence, best of 5 per
/// round, the chunk sizes alternated in one process over 8 rounds: 116 states (6-D) 256
/// frames 20.3 ms median -> 512 frames 19.0 ms (faster in 8 of 8 rounds; 768: 19.0);
/// 215 states 32.6 -> 31.8 ms (8 of 8).
const CHUNK: usize = 4 * BLOCK;
/// Sequences at least this long pipeline their emissions when rayon has a second thread:
/// shorter ones are not worth the hand-over (and batches of them are parallel already).
pub(crate) const PIPELINE_MIN: usize = 4 * CHUNK;

/// Back-pointers of consecutive frames.
enum Back {
    Bits { words: usize, v: Vec<u64> },
    Ranks(Vec<u16>),
}

impl Back {
    fn new(g: &Graph) -> Self {
        // at most two predecessors per node: which one is a bit
        if g.pairs.wide.is_empty() {
            Back::Bits {
                words: g.n().div_ceil(64),
                v: Vec::new(),
            }
        } else {
            Back::Ranks(Vec::new())
        }
    }

    fn bytes_per_frame(&self, n: usize) -> usize {
        match self {
            Back::Bits { words, .. } => words * 8,
            Back::Ranks(_) => n * 2,
        }
    }

    fn resize(&mut self, frames: usize, n: usize) {
        match self {
            Back::Bits { words, v } => v.resize(frames * *words, 0),
            Back::Ranks(v) => v.resize(frames * n, 0),
        }
    }

    fn rank(&self, k: usize, j: usize, n: usize) -> u16 {
        match self {
            Back::Bits { words, v } => (v[k * words + j / 64] >> (j % 64) & 1) as u16,
            Back::Ranks(v) => v[k * n + j],
        }
    }
}

/// The best path of `seq` through `g`: node per frame and ln score (without the end
/// weight), or `None` when every path has probability zero. Back-pointers beyond `budget`
/// bytes (callers: [`BACK_BUDGET`]) are checkpointed.
pub(crate) fn decode(
    g: &Graph,
    cols: Columns<'_>,
    seq: Seq<'_>,
    stop: &dyn Interrupt,
    budget: usize,
) -> Result<Option<Decoded>> {
    decode_sharing(g, cols, seq, stop, budget, Share::default())
}

/// [`decode`] with the pipelined sweeps' emissions shared by `share` (tests fix it).
fn decode_sharing(
    g: &Graph,
    cols: Columns<'_>,
    seq: Seq<'_>,
    stop: &dyn Interrupt,
    budget: usize,
    mut share: Share,
) -> Result<Option<Decoded>> {
    let (em, used, data, t) = (cols.em, cols.used, seq.data, seq.t);
    let pipelined = t >= PIPELINE_MIN && rayon::current_num_threads() > 1;
    if pipelined && rayon::current_thread_index().is_none() {
        // called from outside rayon's pool (one sequence from Python, say): enter it once,
        // as each join from outside would hand its work to the pool and wait for it
        return rayon::scope(|_| decode_sharing(g, cols, seq, stop, budget, share));
    }
    let n = g.n();
    let d = em.dim();
    let u = used.len();
    let mut back = Back::new(g);
    let per_frame = back.bytes_per_frame(n).max(1);
    let seg = if t.saturating_mul(per_frame) <= budget {
        t
    } else {
        ((t as f64).sqrt().ceil() as usize).clamp(1, (budget / per_frame).max(1))
    };
    let ch = if pipelined { CHUNK } else { BLOCK };
    let mut table = vec![0.0f64; ch * u];
    let mut ahead = if pipelined {
        vec![0.0f64; ch * u]
    } else {
        Vec::new()
    };
    let mut next = vec![f64::NEG_INFINITY; n];
    let fill = |f0: usize, f1: usize, table: &mut [f64]| {
        em.fill_columns(&data[f0 * d..f1 * d], f1 - f0, used, table)
    };
    // one forward sweep over frames a..b from `delta` (the scores at frame a - 1; ignored
    // for a == 0), writing back-pointers for frames a..b when `back` is given. Pipelined:
    // the emissions of the next chunk are computed on another core while this one relaxes
    // the current chunk (the same values either way, so the same path)
    // `share`: the part of the next chunk's emissions the other core computes (see Share)
    let mut sweep = |a: usize, b: usize, delta: &mut Vec<f64>, back: Option<&mut Back>| {
        let mut back = back;
        let mut f0 = a;
        if pipelined {
            fill(a, (a + ch).min(b), &mut table);
        }
        while f0 < b {
            crate::interrupt::check(stop)?;
            let f1 = (f0 + ch).min(b);
            if pipelined {
                let (g0, g1) = (f1, (f1 + ch).min(b));
                let mid = g0 + share.frames(g1 - g0);
                {
                    let (helper, own) = ahead[..(g1 - g0) * u].split_at_mut((mid - g0) * u);
                    let (table, next) = (&table, &mut next);
                    let back = back.as_deref_mut();
                    let (t_help, (t_relax, t_own)) = rayon::join(
                        || {
                            let t = std::time::Instant::now();
                            fill(g0, mid, helper);
                            t.elapsed()
                        },
                        || {
                            let t = std::time::Instant::now();
                            relax(g, table, u, f0, f1, a, delta, next, back);
                            let relaxed = t.elapsed();
                            fill(mid, g1, own);
                            (relaxed, t.elapsed() - relaxed)
                        },
                    );
                    share.update(mid - g0, g1 - mid, f1 - f0, t_help, t_own, t_relax);
                }
                std::mem::swap(&mut table, &mut ahead);
            } else {
                fill(f0, f1, &mut table);
                relax(
                    g,
                    &table,
                    u,
                    f0,
                    f1,
                    a,
                    delta,
                    &mut next,
                    back.as_deref_mut(),
                );
            }
            f0 = f1;
        }
        Ok::<(), PrimError>(())
    };
    let n_seg = t.div_ceil(seg);
    let mut delta = vec![f64::NEG_INFINITY; n];
    let mut checkpoints: Vec<Vec<f64>> = Vec::with_capacity(n_seg);
    if n_seg == 1 {
        back.resize(t, n);
        sweep(0, t, &mut delta, Some(&mut back))?;
    } else {
        for s in 0..n_seg {
            checkpoints.push(delta.clone());
            sweep(s * seg, ((s + 1) * seg).min(t), &mut delta, None)?;
        }
    }
    let Some((mut state, best)) = g.best_end(delta.iter().copied().enumerate()) else {
        return Ok(None);
    };
    let mut path = vec![0usize; t];
    for s in (0..n_seg).rev() {
        let (a, b) = (s * seg, ((s + 1) * seg).min(t));
        if n_seg > 1 {
            let mut dl = checkpoints[s].clone();
            back.resize(b - a, n);
            sweep(a, b, &mut dl, Some(&mut back))?;
        }
        for f in (a..b).rev() {
            path[f] = state;
            if f > 0 {
                match g.pred(state, back.rank(f - a, state, n)) {
                    Some(i) => state = i,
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

/// How a pipelined sweep shares the next chunk's emissions between the two cores: the
/// other core computes all of them when they take less than relaxing the current chunk,
/// else the part that makes both cores finish together (the relaxing core computes the
/// rest), from the emission and relaxation costs per frame measured on the chunks so far.
/// The values are the same whoever computes them, so the share changes no result.
#[derive(Debug, Clone, Copy, Default)]
struct Share {
    emit: f64,
    relax: f64,
    /// A fixed fraction instead (tests).
    fixed: Option<f64>,
}

impl Share {
    /// Frames of a chunk of `m` the other core computes (at least half of them).
    fn frames(&self, m: usize) -> usize {
        let p = match self.fixed {
            Some(p) => p,
            None if self.emit <= 0.0 => 1.0,
            // the other core's e p m equals this one's r m + e (1 - p) m
            None => ((self.relax + self.emit) / (2.0 * self.emit)).clamp(0.5, 1.0),
        };
        ((p * m as f64).round() as usize).min(m)
    }

    fn update(
        &mut self,
        helped: usize,
        own: usize,
        relaxed: usize,
        t_help: std::time::Duration,
        t_own: std::time::Duration,
        t_relax: std::time::Duration,
    ) {
        let frames = helped + own;
        if frames == 0 || relaxed == 0 {
            return;
        }
        let emit = (t_help + t_own).as_secs_f64() / frames as f64;
        let relax = t_relax.as_secs_f64() / relaxed as f64;
        let w = if self.emit <= 0.0 { 1.0 } else { 0.25 };
        self.emit += w * (emit - self.emit);
        self.relax += w * (relax - self.relax);
    }
}

/// [`decode`] with the other core computing a fixed fraction of every chunk's emissions.
#[cfg(test)]
pub(crate) fn decode_fixed_share(
    g: &Graph,
    cols: Columns<'_>,
    seq: Seq<'_>,
    budget: usize,
    fraction: f64,
) -> Result<Option<Decoded>> {
    let share = Share {
        fixed: Some(fraction),
        ..Share::default()
    };
    decode_sharing(g, cols, seq, &crate::interrupt::Never, budget, share)
}

/// Relaxes frames `f0..f1` of a sweep that began at frame `a`, whose emissions are the rows
/// of `table` (row `f - f0`, `u` columns): `delta` holds the scores of frame `f0 - 1` on
/// entry and of frame `f1 - 1` on return; back-pointers go to row `f - a` of `back`.
#[allow(clippy::too_many_arguments)]
fn relax(
    g: &Graph,
    table: &[f64],
    u: usize,
    f0: usize,
    f1: usize,
    a: usize,
    delta: &mut Vec<f64>,
    next: &mut Vec<f64>,
    mut back: Option<&mut Back>,
) {
    let n = g.n();
    for f in f0..f1 {
        let row = &table[(f - f0) * u..(f - f0 + 1) * u];
        if f == 0 {
            for (j, v) in delta.iter_mut().enumerate() {
                *v = g.start[j] + row[g.col[j] as usize];
            }
            continue;
        }
        let k = f - a;
        match back.as_deref_mut() {
            None => pull(g, delta, row, next, &mut NoBack),
            Some(Back::Bits { words, v }) => {
                let w = *words;
                pull(g, delta, row, next, &mut Bits(&mut v[k * w..(k + 1) * w]))
            }
            Some(Back::Ranks(v)) => {
                pull(g, delta, row, next, &mut Ranks(&mut v[k * n..(k + 1) * n]))
            }
        };
        std::mem::swap(delta, next);
    }
}
