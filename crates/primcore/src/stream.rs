//! Online recognition of long and live streams: Viterbi over the looped trie of valid
//! primitive paths (the stream grammar `S -> ACTION S | ACTION` (thesis Sec. 5.5), in HMM
//! form), deciding frames as soon as every surviving hypothesis agrees on them.
//!
//! Decoding graph ([`crate::decode`]): the nodes of the [`crate::decode::PathDecoder`] trie;
//! besides staying and moving to a child, a root may be entered from a silent node that
//! scores the best accepting node of the previous frame (an action ended there and the next
//! one starts), with weight ln prior(path ended) + ln p_continue + ln P(start at the root).
//! Each frame is one step of the decoders' relaxation kernel: dense when exact, over the
//! live nodes with a beam.
//!
//! Decisions (path coalescence, as in Šrámek et al., "On-line Viterbi algorithm"): every
//! node carries the node its best path occupied at a *mark* frame. When all surviving nodes
//! agree on it, every frame up to the mark is decided: the frames are traced back through
//! the stored decisions (one bit per node and frame, plus the restart source per frame), so
//! they are exactly the frames the offline Viterbi over the whole stream would give. The mark
//! then moves to the current frame. When the survivors have not agreed for `max_lag` frames
//! the recogniser decides anyway along the best current node and drops the hypotheses that
//! disagree (the documented bound on latency and memory; only then can the result differ from
//! the offline one). Memory: O(max_lag x (nodes / 8 + d)) bytes plus O(nodes); work per frame
//! O(nodes + U d^2) for U HMM states with a live node (all, when exact).
//!
//! Frames with a NaN are missing observations (an occluded marker): every state explains
//! them with density 1, so the path moves on by the transition model alone.
//!
//! Events: a primitive event per decided run of one primitive ([`crate::tokens`], the rule of
//! the offline segmentation, and a new token where an action restarts), an action event per decided action with the index of its valid path.
//! Each event's log-probability is ln P(its frames, its states): emissions and transitions
//! inside it, the start probability of an action's first frame, never p_continue or priors.

use crate::decode::graph::Graph;
use crate::decode::kernel::{best_of, pull_best, Frontier, Sink};
use crate::decode::PathDecoder;
use crate::error::{PrimError, Result};
use std::collections::VecDeque;
use std::sync::Arc;

/// What an [`Event`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// `id`: the primitive index (`u32::MAX` when a state belongs to no primitive).
    Primitive,
    /// `id`: the index of the valid path the action followed.
    Action,
}

/// A decision of the recogniser over frames `start..stop` (stream coordinates).
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub kind: EventKind,
    pub id: u32,
    pub start: u64,
    pub stop: u64,
    pub logprob: f64,
    /// Frames of the event with an observation (the others were missing, NaN).
    pub observed: u64,
}

/// Everything fixed for a fitted model: the decoder and how to name what it decodes.
#[derive(Debug, Clone)]
pub struct StreamSpec {
    pub decoder: PathDecoder,
    /// Per HMM state: (primitive index, position in it), `(u32::MAX, 0)` for none.
    pub state_prim: Vec<(u32, u32)>,
    /// ln of the probability that another action follows an ended one.
    pub log_continue: f64,
    /// Nodes whose best predecessor is more than `beam` nats below the frame's best are
    /// dropped before their density is evaluated (`f64::INFINITY`: exact).
    pub beam: f64,
    /// Largest number of undecided frames before a forced decision.
    pub max_lag: usize,
    /// The looped trie: the decoder's trie with a restart node (see the module doc).
    looped: Graph,
}

impl StreamSpec {
    pub fn new(
        decoder: PathDecoder,
        state_prim: Vec<(u32, u32)>,
        p_continue: f64,
        beam: f64,
        max_lag: usize,
    ) -> Result<Self> {
        if !(p_continue > 0.0 && p_continue < 1.0) {
            return Err(PrimError::param(
                "p_continue",
                format!("must lie in (0, 1), got {p_continue}"),
            ));
        }
        let beam = crate::decode::Beam::new(beam)?.nats();
        if max_lag == 0 {
            return Err(PrimError::param("max_lag", "must be at least 1 frame"));
        }
        if state_prim.len() < decoder.emissions.n_states() {
            return Err(PrimError::InvalidInput(
                "state_prim needs one entry per model state".into(),
            ));
        }
        let looped = decoder.graph_of(Some(p_continue.ln()))?;
        Ok(Self {
            decoder,
            state_prim,
            log_continue: p_continue.ln(),
            beam,
            max_lag,
            looped,
        })
    }

    fn n(&self) -> usize {
        self.looped.n()
    }

    #[cfg(test)]
    fn prior(&self, path: usize) -> f64 {
        self.decoder
            .prior
            .as_ref()
            .map_or(0.0, |p| p.get(path).copied().unwrap_or(f64::NEG_INFINITY))
    }
}

/// What the history keeps of the undecided frames, flat: per frame one bit per node
/// (entered from its parent, or for a root by a restart), the accepting node a restart came
/// from, and the observation (for the event scores).
#[derive(Debug, Clone, Default)]
struct History {
    words: usize,
    d: usize,
    moved: VecDeque<u64>,
    restart_from: VecDeque<u32>,
    x: VecDeque<f64>,
}

impl History {
    fn moved(&self, k: usize, e: usize) -> bool {
        self.moved[k * self.words + e / 64] >> (e % 64) & 1 == 1
    }
    fn x(&self, k: usize, out: &mut Vec<f64>) {
        out.clear();
        out.extend((0..self.d).map(|i| self.x[k * self.d + i]));
    }
    /// Forgets the newest frame (a step taken back).
    fn pop_last(&mut self) {
        self.moved.truncate(self.moved.len() - self.words);
        self.restart_from.pop_back();
        self.x.truncate(self.x.len() - self.d);
    }
    fn drain(&mut self, count: usize) {
        self.moved.drain(..count * self.words);
        self.restart_from.drain(..count);
        self.x.drain(..count * self.d);
    }
}

/// The recogniser state (see the module doc).
#[derive(Debug, Clone)]
pub struct OnlineDecoder {
    spec: Arc<StreamSpec>,
    /// Scores of the nodes, and at index n the restart node's.
    delta: Vec<f64>,
    next: Vec<f64>,
    /// The node each hypothesis occupied at the mark (index n: the restart node's).
    anc: Vec<u32>,
    anc_next: Vec<u32>,
    /// Undecided frames `decided..now`.
    hist: History,
    since_check: usize,
    decided: u64,
    mark: u64,
    now: u64,
    /// The node the decided path occupies at frame `decided - 1`.
    last_node: Option<u32>,
    /// Open primitive: (id, offset, start, logprob); open action: (start, logprob).
    open_prim: Option<(u32, u32, u64, f64)>,
    open_action: Option<(u64, f64)>,
    /// Observed (not missing) frames of the open primitive and action.
    open_prim_obs: u64,
    open_action_obs: u64,
    closed: bool,
    table: Vec<f64>,
    /// Beam mode: the nodes with a finite score, and this frame's candidates.
    alive: Vec<usize>,
    frontier: Frontier,
    /// Beam mode: this frame's density per HMM state, computed once for all its nodes.
    em_val: Vec<f64>,
    em_stamp: Vec<u64>,
    /// Beam mode: the live nodes before the last step (to take it back).
    snap: Vec<(usize, f64, u32)>,
    snap_mark: u64,
}

impl OnlineDecoder {
    pub fn new(spec: Arc<StreamSpec>) -> Self {
        let n = spec.n();
        Self {
            delta: vec![f64::NEG_INFINITY; n + 1],
            next: vec![f64::NEG_INFINITY; n + 1],
            anc: vec![0; n + 1],
            anc_next: vec![0; n + 1],
            hist: History {
                words: n.div_ceil(64),
                d: spec.decoder.emissions.dim(),
                ..Default::default()
            },
            since_check: 0,
            decided: 0,
            mark: 0,
            now: 0,
            last_node: None,
            open_prim: None,
            open_action: None,
            open_prim_obs: 0,
            open_action_obs: 0,
            closed: false,
            table: Vec::new(),
            alive: Vec::new(),
            frontier: Frontier::new(n),
            em_val: vec![0.0; spec.decoder.emissions.n_states()],
            em_stamp: vec![u64::MAX; spec.decoder.emissions.n_states()],
            snap: Vec::new(),
            snap_mark: 0,
            spec,
        }
    }

    /// Frames decided so far.
    pub fn decided(&self) -> u64 {
        self.decided
    }

    /// Frames pushed so far.
    pub fn frames(&self) -> u64 {
        self.now
    }

    /// ln emission of `node` at observation `x` (0 for a missing frame).
    fn emission(&self, node: usize, x: &[f64]) -> f64 {
        if x.iter().any(|v| v.is_nan()) {
            return 0.0;
        }
        self.spec
            .decoder
            .emissions
            .log_pdf(self.spec.decoder.trie.base[node], x)
    }

    /// The scores of the nodes (without the restart node's).
    fn scores(&self) -> &[f64] {
        &self.delta[..self.spec.n()]
    }

    /// Feeds `t` frames (`t x d`, row-major) and returns the events decided meanwhile.
    pub fn push(&mut self, data: &[f64], t: usize) -> Result<Vec<Event>> {
        let mut events = Vec::new();
        self.feed(data, t, Some(&mut events))?;
        Ok(events)
    }

    /// Runs the frames, deciding what can be decided into `events` (none when `None`).
    fn feed(&mut self, data: &[f64], t: usize, mut events: Option<&mut Vec<Event>>) -> Result<()> {
        if self.closed {
            return Err(PrimError::InvalidInput(
                "the stream is closed; create a new recogniser to decode another stream".into(),
            ));
        }
        let d = self.spec.decoder.emissions.dim();
        if data.len() != t * d {
            return Err(PrimError::InvalidInput(format!(
                "frames must be (T, {d}); got {} values for {t} frames",
                data.len()
            )));
        }
        if data.iter().any(|v| v.is_infinite()) {
            return Err(PrimError::InvalidInput(
                "frames contain an infinite value (NaN marks a missing frame; inf is an error)"
                    .into(),
            ));
        }
        let exact = self.spec.beam == f64::INFINITY;
        let chunk = table_frames(self.spec.decoder.used.len());
        let mut f0 = 0;
        while f0 < t {
            let f1 = (f0 + chunk).min(t);
            if exact {
                let dec = &self.spec.decoder;
                let u = dec.used.len();
                self.table.resize((f1 - f0) * u, 0.0);
                dec.emissions.fill_columns(
                    &data[f0 * d..f1 * d],
                    f1 - f0,
                    &dec.used,
                    &mut self.table,
                );
                for f in f0..f1 {
                    if data[f * d..(f + 1) * d].iter().any(|v| v.is_nan()) {
                        self.table[(f - f0) * u..(f - f0 + 1) * u].fill(0.0);
                    }
                }
            }
            for f in f0..f1 {
                let x = &data[f * d..(f + 1) * d];
                if exact {
                    if !self.step(x, f - f0) {
                        // no state explains this frame at all (a glitch such as 1e200):
                        // take it back and treat it as missing, like an occluded one
                        self.undo_step();
                        let u = self.spec.decoder.used.len();
                        self.table[(f - f0) * u..(f - f0 + 1) * u].fill(0.0);
                        self.step(&vec![f64::NAN; d], f - f0);
                    }
                } else {
                    self.snapshot();
                    self.step_sparse(x);
                    if self.alive.is_empty() {
                        self.undo_sparse_step();
                        self.step_sparse(&vec![f64::NAN; d]);
                    }
                }
                if let Some(ev) = events.as_deref_mut() {
                    self.decide(ev, false)?;
                }
            }
            f0 = f1;
        }
        Ok(())
    }

    /// One frame of the looped-trie Viterbi, dense: `row` is the frame's row of the
    /// emission table, `x` its observation. Returns whether any node is still alive (some
    /// state explains the frame).
    fn step(&mut self, x: &[f64], row: usize) -> bool {
        let spec = Arc::clone(&self.spec);
        let g = &spec.looped;
        let n = g.n();
        let u = spec.decoder.used.len();
        let row = &self.table[row * u..(row + 1) * u];
        let base = self.hist.moved.len();
        self.hist
            .moved
            .extend(std::iter::repeat_n(0u64, self.hist.words));
        let first = self.now == 0;
        let mut restart_from = u32::MAX;
        let best;
        if first {
            for e in 0..n {
                if spec.decoder.trie.parent[e].is_none() {
                    self.hist.moved[base + e / 64] |= 1 << (e % 64);
                }
                self.next[e] = g.start[e] + row[g.col[e] as usize];
            }
            best = best_of(&self.next[..n]);
        } else {
            let (score, from) = g.silent_score(&self.delta[..n]);
            self.delta[n] = score;
            self.anc[n] = self.anc.get(from as usize).copied().unwrap_or(0);
            restart_from = from;
            let mut sink = Ancestry {
                moved: &mut self.hist.moved,
                base,
                anc: &self.anc,
                anc_next: &mut self.anc_next,
            };
            best = pull_best(g, &self.delta, row, &mut self.next, &mut sink);
        }
        std::mem::swap(&mut self.delta, &mut self.next);
        std::mem::swap(&mut self.anc, &mut self.anc_next);
        if first {
            // the first mark: every node is its own ancestor at frame 0
            for (e, a) in self.anc.iter_mut().enumerate() {
                *a = e as u32;
            }
            self.mark = 0;
        }
        self.hist.restart_from.push_back(restart_from);
        self.hist.x.extend(x.iter().copied());
        self.now += 1;
        best > f64::NEG_INFINITY
    }

    /// Takes back the last dense [`Self::step`] (its scores are still in the swap buffers).
    fn undo_step(&mut self) {
        std::mem::swap(&mut self.delta, &mut self.next);
        std::mem::swap(&mut self.anc, &mut self.anc_next);
        self.hist.pop_last();
        self.now -= 1;
    }

    /// Remembers the live nodes before a sparse step, for [`Self::undo_sparse_step`].
    fn snapshot(&mut self) {
        self.snap.clear();
        for &a in &self.alive {
            self.snap.push((a, self.delta[a], self.anc[a]));
        }
        self.snap_mark = self.mark;
    }

    /// Takes back the last [`Self::step_sparse`] (which left no node alive).
    fn undo_sparse_step(&mut self) {
        for &a in &self.alive {
            self.delta[a] = f64::NEG_INFINITY;
        }
        self.alive.clear();
        for &(a, v, an) in &self.snap {
            self.delta[a] = v;
            self.anc[a] = an;
            self.alive.push(a);
        }
        self.mark = self.snap_mark;
        self.hist.pop_last();
        self.now -= 1;
        // the densities cached for the taken-back frame are not those of its redo
        let now = self.now;
        for st in self.em_stamp.iter_mut().filter(|st| **st == now) {
            *st = u64::MAX;
        }
    }

    /// [`Self::step`] with a finite beam, touching only the live nodes, their children and
    /// (after an action end) the roots: candidates more than `beam` nats below the best are
    /// dropped before their density is evaluated.
    fn step_sparse(&mut self, x: &[f64]) {
        let spec = Arc::clone(&self.spec);
        let g = &spec.looped;
        let n = g.n();
        let first = self.now == 0;
        let mut restart_from = u32::MAX;
        let fr = &mut self.frontier;
        if first {
            for (e, &v) in g.start.iter().enumerate() {
                // rank 1: entered (at the start), as a restart enters a root
                fr.relax(e, v, 1, e as u32);
            }
        } else {
            for &a in &self.alive {
                fr.expand(g, a, self.delta[a]);
            }
            let (score, from) = g.silent_score(&self.delta[..n]);
            if score > f64::NEG_INFINITY {
                self.delta[n] = score;
                self.anc[n] = self.anc[from as usize];
                restart_from = from;
                fr.expand(g, n, score);
            }
        }
        let cut = fr.best() - spec.beam;
        for &a in &self.alive {
            self.delta[a] = f64::NEG_INFINITY;
        }
        // the sources' ancestors, before the loop below overwrites them
        for &c in &fr.touched {
            self.anc_next[c] = self.anc[fr.src[c] as usize];
        }
        let base = self.hist.moved.len();
        self.hist
            .moved
            .extend(std::iter::repeat_n(0u64, self.hist.words));
        self.alive.clear();
        for i in 0..self.frontier.touched.len() {
            let c = self.frontier.touched[i];
            let v = self.frontier.next[c];
            if v < cut {
                continue;
            }
            if self.frontier.rank[c] != 0 {
                self.hist.moved[base + c / 64] |= 1 << (c % 64);
            }
            let b = spec.decoder.trie.base[c];
            if self.em_stamp[b] != self.now {
                self.em_stamp[b] = self.now;
                self.em_val[b] = self.emission(c, x);
            }
            self.delta[c] = v + self.em_val[b];
            if self.delta[c] == f64::NEG_INFINITY {
                continue; // the density is zero: not alive
            }
            self.anc[c] = self.anc_next[c];
            self.alive.push(c);
        }
        self.frontier.clear();
        self.alive.sort_unstable();
        if first {
            for &a in &self.alive {
                self.anc[a] = a as u32;
            }
            self.mark = 0;
        }
        self.hist.restart_from.push_back(restart_from);
        self.hist.x.extend(x.iter().copied());
        self.now += 1;
    }

    /// Decides what can be decided (or must be, past `max_lag`); `force_all` at close.
    fn decide(&mut self, events: &mut Vec<Event>, force_all: bool) -> Result<()> {
        if force_all {
            let scores = self.scores();
            let end = self
                .spec
                .looped
                .best_end(scores.iter().copied().enumerate());
            let end = end.map(|(e, _)| e).or_else(|| {
                scores
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| **v > f64::NEG_INFINITY)
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map(|(e, _)| e)
            });
            let Some(end) = end else {
                return Err(PrimError::NoPath(
                    "no state path explains the stream (every hypothesis has probability 0)".into(),
                ));
            };
            if self.now > self.decided {
                self.emit_until(self.now - 1, end as u32, events)?;
            }
            return Ok(());
        }
        let lagging = (self.now - self.decided) as usize > self.spec.max_lag;
        // agreement persists once reached (survivors descend from survivors), so checking
        // every few frames only delays a decision, never changes it
        self.since_check += 1;
        if self.since_check < 16 && !lagging {
            return Ok(());
        }
        self.since_check = 0;
        // survivors' ancestors at the mark
        let mut common: Option<u32> = None;
        let mut agree = true;
        let mut alive = false;
        for (e, &v) in self.scores().iter().enumerate() {
            if v == f64::NEG_INFINITY {
                continue;
            }
            alive = true;
            match common {
                None => common = Some(self.anc[e]),
                Some(c) if c != self.anc[e] => {
                    agree = false;
                    break;
                }
                _ => {}
            }
        }
        if !alive {
            return Err(PrimError::NoPath(
                "no state path explains the stream (every hypothesis has probability 0)".into(),
            ));
        }
        if agree || lagging {
            let node_at_mark = if agree {
                common.unwrap_or(0)
            } else {
                // forced: follow the best current node, drop the hypotheses that disagree
                let (b, _) = self
                    .scores()
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map(|(e, v)| (e, *v))
                    .unwrap_or((0, 0.0));
                let a = self.anc[b];
                for e in 0..self.spec.n() {
                    if self.anc[e] != a {
                        self.delta[e] = f64::NEG_INFINITY;
                    }
                }
                let delta = &self.delta;
                self.alive.retain(|&e| delta[e] > f64::NEG_INFINITY);
                a
            };
            if self.mark >= self.decided {
                self.emit_until(self.mark, node_at_mark, events)?;
            }
            // the next mark is the current frame
            self.mark = self.now - 1;
            for (e, a) in self.anc.iter_mut().enumerate() {
                *a = e as u32;
            }
        }
        Ok(())
    }

    /// Decides frames `decided..=upto`, where the path occupies `node` at frame `upto`.
    fn emit_until(&mut self, upto: u64, node: u32, events: &mut Vec<Event>) -> Result<()> {
        let spec = Arc::clone(&self.spec);
        let trie = &spec.decoder.trie;
        let w = &spec.decoder.weights;
        let count = (upto + 1 - self.decided) as usize;
        // trace back through the history: nodes of frames decided..=upto
        let mut nodes = vec![0u32; count];
        let mut s = node as usize;
        let mut entered_by_restart = vec![false; count];
        for k in (0..count).rev() {
            nodes[k] = s as u32;
            let moved = self.hist.moved(k, s);
            if k == 0 {
                entered_by_restart[k] = moved && trie.parent[s].is_none() && self.decided > 0;
                break;
            }
            if moved {
                match trie.parent[s] {
                    Some(p) => s = p,
                    None => {
                        entered_by_restart[k] = true;
                        s = self.hist.restart_from[k] as usize;
                        if s >= trie.base.len() {
                            return Err(PrimError::Internal("broken restart pointer".into()));
                        }
                    }
                }
            }
        }
        // the first decided frame continues the path decided before it
        if let (Some(prev), Some(&first)) = (self.last_node, nodes.first()) {
            let first = first as usize;
            let moved = self.hist.moved(0, first);
            let expected = if !moved {
                first
            } else {
                match trie.parent[first] {
                    Some(p) => p,
                    None => self.hist.restart_from[0] as usize,
                }
            };
            if expected != prev as usize {
                return Err(PrimError::Internal("decided paths do not join".into()));
            }
        }
        let mut x = Vec::with_capacity(self.hist.d);
        for k in 0..count {
            let e = nodes[k] as usize;
            let f = self.decided + k as u64;
            self.hist.x(k, &mut x);
            let b = self.emission(e, &x);
            let is_start = f == 0 || entered_by_restart[k];
            if is_start {
                // an action ends before this frame, and a new one starts here
                self.close_action(f, events);
            }
            let prev = if is_start { None } else { self.last_node };
            let trans = match prev {
                None => w.log_in[e],
                Some(p) if p as usize == e => w.log_self[e],
                Some(_) => w.log_in[e],
            };
            let inc = trans + b;
            let seen = u64::from(!x.iter().any(|v| v.is_nan()));
            let (pid, off) = spec.state_prim[trie.base[e]];
            let new_token = match self.open_prim {
                Some((id, o, _, _)) => is_start || !crate::tokens::continues((id, o), (pid, off)),
                None => true,
            };
            if new_token {
                if let Some((id, _, a, lp)) = self.open_prim.take() {
                    events.push(Event {
                        kind: EventKind::Primitive,
                        id,
                        start: a,
                        stop: f,
                        logprob: lp,
                        observed: self.open_prim_obs,
                    });
                }
                self.open_prim = Some((pid, off, f, inc));
                self.open_prim_obs = seen;
            } else if let Some(op) = self.open_prim.as_mut() {
                op.1 = off;
                op.3 += inc;
                self.open_prim_obs += seen;
            }
            match self.open_action.as_mut() {
                Some(a) => {
                    a.1 += inc;
                    self.open_action_obs += seen;
                }
                None => {
                    self.open_action = Some((f, inc));
                    self.open_action_obs = seen;
                }
            }
            self.last_node = Some(e as u32);
        }
        self.hist.drain(count);
        self.decided = upto + 1;
        Ok(())
    }

    /// Emits the open action (which ended at the last decided frame) and its last primitive.
    fn close_action(&mut self, stop: u64, events: &mut Vec<Event>) {
        let Some((a, lp)) = self.open_action.take() else {
            return;
        };
        if let Some((id, _, s, plp)) = self.open_prim.take() {
            events.push(Event {
                kind: EventKind::Primitive,
                id,
                start: s,
                stop,
                logprob: plp,
                observed: self.open_prim_obs,
            });
        }
        let path = self
            .last_node
            .and_then(|e| self.spec.decoder.trie.ends[e as usize])
            .map_or(u32::MAX, |p| p as u32);
        events.push(Event {
            kind: EventKind::Action,
            id: path,
            start: a,
            stop,
            logprob: lp,
            observed: self.open_action_obs,
        });
    }

    /// Decides every remaining frame (the best complete path) and ends the stream.
    pub fn close(&mut self) -> Result<Vec<Event>> {
        if self.closed {
            return Err(PrimError::InvalidInput(
                "the stream is already closed".into(),
            ));
        }
        self.closed = true;
        let mut events = Vec::new();
        if self.now == 0 {
            return Ok(events);
        }
        self.decide(&mut events, true)?;
        let stop = self.now;
        self.close_action(stop, &mut events);
        Ok(events)
    }
}

/// The whole stream decoded at once: the same looped-trie Viterbi with every back-pointer
/// kept until the end and traced back once (no decision before the last frame, so no
/// forced one). The online decoder gives the same events whenever it never has to force a
/// decision.
pub fn decode_offline(spec: Arc<StreamSpec>, data: &[f64], t: usize) -> Result<Vec<Event>> {
    let unbounded = StreamSpec {
        max_lag: usize::MAX,
        ..(*spec).clone()
    };
    let mut dec = OnlineDecoder::new(Arc::new(unbounded));
    dec.feed(data, t, None)?;
    dec.close()
}

/// Bytes of the exact stream's emission table, filled a chunk of frames at a time and read
/// back a row per step: small enough to stay in a core's L2 cache next to the step's own
/// arrays (a 256-frame table of the 716-state chess model is 1.4 MB).
const TABLE_BYTES: usize = 256 << 10;

/// Frames per chunk of the exact stream's emission table for `u` emission columns: a
/// multiple of 4 (the emission kernel's frames per pass at small d), 4 to 256.
fn table_frames(u: usize) -> usize {
    (TABLE_BYTES / (8 * u.max(1)) / 4 * 4).clamp(4, 256)
}

/// Receives the choices of the dense step: the history bit of every node (entered rather
/// than stayed) and the ancestor at the mark that its hypothesis inherits.
struct Ancestry<'a> {
    moved: &'a mut VecDeque<u64>,
    base: usize,
    anc: &'a [u32],
    anc_next: &'a mut [u32],
}

/// `a1` when `later`, else `a0`: both ancestors read, one kept by a mask, no branch on the
/// data (which candidate wins is data dependent).
#[inline(always)]
fn pick(later: bool, a0: u32, a1: u32) -> u32 {
    let keep1 = u32::from(later).wrapping_neg();
    (a1 & keep1) | (a0 & !keep1)
}

impl Sink for Ancestry<'_> {
    #[inline]
    fn choose(&mut self, j: usize, _rank: u16, src: u32) {
        self.anc_next[j] = self.anc[src as usize];
    }
    #[inline]
    fn choose_pair(&mut self, j: usize, later: bool, s0: u32, s1: u32) {
        self.anc_next[j] = pick(later, self.anc[s0 as usize], self.anc[s1 as usize]);
    }
    #[inline]
    fn labels(&mut self) -> Option<(&[u32], &mut [u32])> {
        // a run selects the ancestors in its own loop
        Some((self.anc, &mut *self.anc_next))
    }
    #[inline]
    fn word(&mut self, k: usize, bits: u64) {
        self.moved[self.base + k] = bits;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::decode::oracle::{branching_demos, fit_2d};
    use crate::rng::SplitMix64;
    use proptest::prelude::*;

    fn model_and_paths() -> (crate::hmm::Model, Vec<Vec<usize>>, Vec<Vec<f64>>) {
        let mut rng = SplitMix64::new(5);
        let data = branching_demos(&mut rng, 6, |k| 30 + k);
        let f = fit_2d(&data, 1.0, 0.2);
        let mut paths = f.paths.clone();
        paths.sort();
        paths.dedup();
        (f.model, paths, data)
    }

    fn spec(beam: f64, max_lag: usize) -> (Arc<StreamSpec>, Vec<Vec<f64>>) {
        let (model, paths, data) = model_and_paths();
        let dec = PathDecoder::new(&model, &paths).unwrap();
        let state_prim = (0..model.n_states()).map(|s| (s as u32, 0)).collect();
        (
            Arc::new(StreamSpec::new(dec, state_prim, 0.5, beam, max_lag).unwrap()),
            data,
        )
    }

    fn stream_of(data: &[Vec<f64>], order: &[usize]) -> Vec<f64> {
        order
            .iter()
            .flat_map(|&i| data[i].iter().copied())
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20))]
        /// Pushed in any chunks, the online events equal the offline decoding.
        #[test]
        fn online_equals_offline(
            order in prop::collection::vec(0usize..6, 1..6),
            chunk in 1usize..90,
            beam in prop::sample::select(vec![f64::INFINITY, 40.0, 8.0]),
        ) {
            let (sp, data) = spec(beam, usize::MAX);
            let x = stream_of(&data, &order);
            let t = x.len() / 2;
            let want = decode_offline(Arc::clone(&sp), &x, t).unwrap();
            let mut on = OnlineDecoder::new(sp);
            let mut got = Vec::new();
            for a in (0..t).step_by(chunk) {
                let b = (a + chunk).min(t);
                got.extend(on.push(&x[a * 2..b * 2], b - a).unwrap());
            }
            got.extend(on.close().unwrap());
            prop_assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(&want) {
                prop_assert_eq!(g.kind, w.kind);
                prop_assert_eq!(g.id, w.id);
                prop_assert_eq!((g.start, g.stop), (w.start, w.stop));
                prop_assert!((g.logprob - w.logprob).abs() <= 1e-9 * (1.0 + w.logprob.abs()));
            }
            // one action event per action in the stream, covering it
            let actions: Vec<&Event> = got.iter().filter(|e| e.kind == EventKind::Action).collect();
            prop_assert_eq!(actions.len(), order.len());
            prop_assert_eq!(actions.last().unwrap().stop, t as u64);
        }
    }

    /// An oracle written apart from the decoder: Viterbi over the looped trie with a full
    /// table of scores and back-pointers (O(T n) memory), from the rules the module doc
    /// states. A node stays (its self-loop) or is entered from its parent; a root is entered,
    /// after the first frame, by a restart from the best accepting node (its score plus its
    /// path's prior) with the probability of continuing; the stream ends in the best
    /// accepting node. Ties: staying wins, and the first of equal accepting nodes. Returns
    /// every action as (path, start, stop).
    fn table_viterbi(sp: &StreamSpec, x: &[f64], t: usize) -> Vec<(u32, u64, u64)> {
        let dec = &sp.decoder;
        let (trie, w) = (&dec.trie, &dec.weights);
        let n = trie.base.len();
        let d = dec.emissions.dim();
        let em = |e: usize, f: usize| dec.emissions.log_pdf(trie.base[e], &x[f * d..(f + 1) * d]);
        let best_end = |delta: &[f64]| -> Option<(usize, f64)> {
            let mut best: Option<(usize, f64)> = None;
            for (e, &v) in delta.iter().enumerate() {
                if let (Some(p), true) = (trie.ends[e], v > f64::NEG_INFINITY) {
                    let key = v + sp.prior(p);
                    if best.is_none_or(|b| key > b.1) {
                        best = Some((e, key));
                    }
                }
            }
            best
        };
        let mut delta: Vec<Vec<f64>> = vec![vec![f64::NEG_INFINITY; n]; t];
        // per frame and node: entered (from the parent or by a restart) rather than stayed
        let mut entered = vec![vec![false; n]; t];
        let mut restart_from: Vec<Option<usize>> = vec![None; t];
        for e in 0..n {
            if trie.parent[e].is_none() {
                delta[0][e] = w.log_in[e] + em(e, 0);
                entered[0][e] = true;
            }
        }
        for f in 1..t {
            let restart = best_end(&delta[f - 1]);
            restart_from[f] = restart.map(|(e, _)| e);
            let restart_score = restart.map_or(f64::NEG_INFINITY, |(_, k)| k + sp.log_continue);
            for e in 0..n {
                let stay = delta[f - 1][e] + w.log_self[e];
                let from = match trie.parent[e] {
                    None => restart_score + w.log_in[e],
                    Some(p) => delta[f - 1][p] + w.log_in[e],
                };
                entered[f][e] = from > stay;
                let v = stay.max(from);
                delta[f][e] = if v > f64::NEG_INFINITY {
                    v + em(e, f)
                } else {
                    v
                };
            }
        }
        // back from the best end: an action is named by the accepting node it ends in
        let (mut e, _) = best_end(&delta[t - 1]).expect("a complete decoding");
        let mut name = trie.ends[e].unwrap() as u32;
        let mut stop = t as u64;
        let mut actions = Vec::new();
        for f in (1..t).rev() {
            if !entered[f][e] {
                continue;
            }
            match trie.parent[e] {
                Some(p) => e = p,
                None => {
                    let from = restart_from[f].expect("a restart has a source");
                    actions.push((name, f as u64, stop));
                    (name, stop, e) = (trie.ends[from].unwrap() as u32, f as u64, from);
                }
            }
        }
        actions.push((name, 0, stop));
        actions.reverse();
        actions
    }

    #[test]
    fn the_stream_equals_an_independent_table_viterbi() {
        let (sp, data) = spec(f64::INFINITY, usize::MAX);
        // the dense step reads runs of the trie's paths as slices (Sink::run) besides pairs
        let stretches = &sp.looped.pairs.stretches;
        assert!(
            stretches
                .iter()
                .any(|s| matches!(s, crate::decode::graph::Stretch::Run { .. })),
            "{stretches:?}"
        );
        let mut rng = SplitMix64::new(17);
        for case in 0..12 {
            let order: Vec<usize> = (0..1 + case % 5)
                .map(|_| (rng.next_u64() % 6) as usize)
                .collect();
            let x = stream_of(&data, &order);
            let t = x.len() / 2;
            // online, in chunks, with decisions forced by coalescence along the way
            let mut on = OnlineDecoder::new(Arc::clone(&sp));
            let mut got = Vec::new();
            for a in (0..t).step_by(37) {
                let b = (a + 37).min(t);
                got.extend(on.push(&x[a * 2..b * 2], b - a).unwrap());
            }
            got.extend(on.close().unwrap());
            let actions: Vec<(u32, u64, u64)> = got
                .iter()
                .filter(|e| e.kind == EventKind::Action)
                .map(|e| (e.id, e.start, e.stop))
                .collect();
            assert_eq!(actions, table_viterbi(&sp, &x, t), "case {case}: {order:?}");
            assert_eq!(actions.len(), order.len(), "case {case}");
        }
    }

    #[test]
    fn decisions_come_with_bounded_lag_and_memory() {
        let (sp, data) = spec(f64::INFINITY, 40);
        let order: Vec<usize> = (0..60).map(|i| i % 6).collect();
        let x = stream_of(&data, &order);
        let t = x.len() / 2;
        let mut on = OnlineDecoder::new(sp);
        let mut most = 0;
        for f in 0..t {
            on.push(&x[f * 2..(f + 1) * 2], 1).unwrap();
            most = most.max(on.frames() - on.decided());
        }
        assert!(most <= 41, "undecided frames reached {most}");
        let ev = on.close().unwrap();
        assert!(!ev.is_empty());
        assert!(on.push(&x[..2], 1).is_err(), "push after close is an error");
        assert!(on.close().is_err());
    }

    #[test]
    fn a_frame_no_state_explains_is_treated_as_missing() {
        for beam in [f64::INFINITY, 30.0] {
            let (sp, data) = spec(beam, usize::MAX);
            let mut x = stream_of(&data, &[0, 1, 2]);
            let t = x.len() / 2;
            x[40 * 2] = 1e200; // every density underflows to -inf
            let mut on = OnlineDecoder::new(Arc::clone(&sp));
            let mut ev = on.push(&x, t).unwrap();
            ev.extend(on.close().unwrap());
            let mut y = x.clone();
            y[40 * 2] = f64::NAN;
            let mut on = OnlineDecoder::new(sp);
            let mut want = on.push(&y, t).unwrap();
            want.extend(on.close().unwrap());
            assert_eq!(ev, want, "beam {beam}");
            assert_eq!(ev.iter().filter(|e| e.kind == EventKind::Action).count(), 3);
        }
    }

    #[test]
    fn missing_frames_and_bad_input() {
        let (sp, data) = spec(f64::INFINITY, usize::MAX);
        let mut x = stream_of(&data, &[0, 1]);
        let t = x.len() / 2;
        for f in 10..14 {
            x[f * 2] = f64::NAN;
        }
        let mut on = OnlineDecoder::new(Arc::clone(&sp));
        let mut ev = on.push(&x, t).unwrap();
        ev.extend(on.close().unwrap());
        assert_eq!(ev.iter().filter(|e| e.kind == EventKind::Action).count(), 2);
        assert!(ev.iter().all(|e| e.logprob.is_finite()));
        let mut on = OnlineDecoder::new(sp);
        assert!(on.push(&[0.0; 3], 1).is_err(), "wrong dimension");
        assert!(on.push(&[f64::INFINITY, 0.0], 1).is_err());
    }
}
