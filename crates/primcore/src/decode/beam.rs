//! Viterbi with beam pruning over a [`Graph`]: per frame only the nodes within `beam` nats
//! of the best are kept, and densities are evaluated only for the successors of those,
//! once per emission column and frame. Back-pointers are (node, predecessor) pairs of the
//! kept nodes: memory O(T x kept), refused beyond [`BEAM_BACK_MAX`] entries (exact
//! decoding checkpoints instead). Equals the exact decoder whenever the best path never
//! falls out of the beam (an infinite beam: always).

use super::graph::Graph;
use super::kernel::{prune, Frontier};
use super::{Columns, Decoded};
use crate::error::{PrimError, Result};
use crate::interrupt::Interrupt;
use crate::seq::Seq;

/// Most back-pointer entries (8 bytes each) kept before the decoder gives up.
const BEAM_BACK_MAX: usize = 1 << 27;

/// The best path of `seq` through `g` within `beam` nats (node per frame, ln score
/// without the end weight), or `None` when no kept path reaches the end.
pub(crate) fn decode(
    g: &Graph,
    cols: Columns<'_>,
    seq: Seq<'_>,
    beam: f64,
    stop: &dyn Interrupt,
) -> Result<Option<Decoded>> {
    let (em, used, data, t) = (cols.em, cols.used, seq.data, seq.t);
    let n = g.n();
    let d = em.dim();
    // this frame's density per column, computed once for all its nodes: the columns the
    // frame's nodes need, then their densities in one batch (the frame prepared once)
    let mut em_val = vec![0.0f64; used.len()];
    let mut em_stamp = vec![usize::MAX; used.len()];
    let (mut frame, mut states, mut cols, mut vals) = (
        crate::emission::Frame::default(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    let mut emissions = |f: usize, nodes: &[usize], em_val: &mut [f64]| {
        let x = &data[f * d..(f + 1) * d];
        cols.clear();
        states.clear();
        for &j in nodes {
            let c = g.col[j] as usize;
            if em_stamp[c] != f {
                em_stamp[c] = f;
                cols.push(c);
                states.push(used[c]);
            }
        }
        em.prepare(x, &mut frame);
        vals.resize(states.len(), 0.0);
        em.log_pdf_batch(&states, x, &frame, &mut vals);
        for (&c, &v) in cols.iter().zip(&vals) {
            em_val[c] = v;
        }
    };
    let mut delta = vec![f64::NEG_INFINITY; n];
    let mut frontier = Frontier::new(n);
    let mut alive: Vec<usize> = Vec::new();
    let mut back: Vec<(u32, u32)> = Vec::new();
    let mut back_start: Vec<usize> = Vec::with_capacity(t + 1);
    let starts: Vec<usize> = (0..n).filter(|&j| g.start[j] > f64::NEG_INFINITY).collect();
    emissions(0, &starts, &mut em_val);
    for &j in &starts {
        delta[j] = g.start[j] + em_val[g.col[j] as usize];
        alive.push(j);
    }
    prune(&mut alive, &mut delta, beam);
    back_start.push(0);
    back.extend(alive.iter().map(|&j| (j as u32, u32::MAX)));
    for f in 1..t {
        if f % 4096 == 0 {
            crate::interrupt::check(stop)?;
        }
        for &i in &alive {
            frontier.expand(g, i, delta[i]);
        }
        for &i in &alive {
            delta[i] = f64::NEG_INFINITY;
        }
        alive.clear();
        emissions(f, &frontier.touched, &mut em_val);
        for &j in &frontier.touched {
            delta[j] = frontier.next[j] + em_val[g.col[j] as usize];
            if delta[j] > f64::NEG_INFINITY {
                alive.push(j);
            }
        }
        alive.sort_unstable();
        prune(&mut alive, &mut delta, beam);
        back_start.push(back.len());
        back.extend(alive.iter().map(|&j| (j as u32, frontier.src[j])));
        frontier.clear();
        if back.len() > BEAM_BACK_MAX {
            return Err(PrimError::ResourceLimit(format!(
                "the beam keeps too many states over {t} frames for its back-pointers; \
                 decode exactly (beam=None), which checkpoints, or narrow the beam"
            )));
        }
        if alive.is_empty() {
            return Ok(None);
        }
    }
    back_start.push(back.len());
    let Some((mut s, best)) = g.best_end(alive.iter().map(|&j| (j, delta[j]))) else {
        return Ok(None);
    };
    let mut path = vec![0usize; t];
    for f in (0..t).rev() {
        path[f] = s;
        if f == 0 {
            break;
        }
        let row = &back[back_start[f]..back_start[f + 1]];
        match row.binary_search_by_key(&(s as u32), |e| e.0) {
            Ok(k) => s = row[k].1 as usize,
            Err(_) => return Ok(None),
        }
    }
    Ok(Some(Decoded {
        logprob: best,
        path,
    }))
}
