//! Regular grammars of any shape compiled exactly to weighted automata.
//!
//! People write stream grammars as `S -> ACT S | ACT`, `ACT -> A0 | A1`, `A0 -> 'p1' A0_1`:
//! regular, but not in the strict right-linear form of [`RightLinear`]. Such a grammar is
//! compiled by running its top-down leftmost derivations with the last symbol of a rule
//! expanded as a tail call (no return frame), so right recursion does not grow the stack.
//! An automaton state is a stack of pending rule positions reached right after a terminal;
//! an arc reads one terminal and carries the rules expanded to reach it (the derivation's
//! next rules in leftmost order) and the sum of their log-probabilities.
//!
//! **Which grammars compile** (a sound criterion, checked before building): no nonterminal
//! reaches itself through a non-final position of a rule (no self-embedding, no left
//! recursion: `A =>+ x A y` with `y` non-empty), no cycle of unary rules, and no empty
//! right-hand side. Then every stack is shorter than the number of nonterminals, the
//! automaton is finite, and each derivation is exactly one path, so the best path is the
//! best parse and the sum over paths the inside probability. Left-linear recursion
//! (`A -> A 'a'`) is regular but not accepted here; such grammars keep the general parser.
//! The build is capped (`max_arcs`), since a finite automaton can still be large.

use super::automaton::logsumexp2;
use super::{Pcfg, RightLinear, Sym};
use crate::error::{PrimError, Result};
use std::collections::{BTreeMap, HashMap};

/// A pending position: rule index and the position of the next symbol to expand. The rule
/// index `n_rules` is the virtual start rule `S' -> S`.
type Item = (u32, u32);

/// An arc's key: the terminal it reads and the state it leads to (None: the end).
type ArcKey = (u32, Option<u32>);

/// A grammar compiled to an automaton: the best-parse and the total-probability weights of
/// the same arcs (parallel arcs merged by max and by log-sum), and the rules of every arc.
#[derive(Debug, Clone)]
pub struct Regular {
    best: RightLinear,
    sum: RightLinear,
    /// Per state: (terminal, next state) -> the rules expanded on the best such arc.
    rules_of: Vec<HashMap<ArcKey, Vec<u32>>>,
    n_states: usize,
}

/// The best derivation of a token string as the rules of its leftmost derivation.
#[derive(Debug, Clone, PartialEq)]
pub struct Derivation {
    pub logprob: f64,
    /// Rule indices (into [`Pcfg::rules`]) in leftmost-derivation order.
    pub rules: Vec<u32>,
}

/// Whether the criterion of the module documentation holds.
pub fn is_compilable(g: &Pcfg) -> bool {
    let n = g.nonterminals.len();
    if g.rules.iter().any(|r| r.rhs.is_empty()) {
        return false;
    }
    // edges A -> B for every nonterminal B on a right-hand side of A; "inner" when B is not
    // the last symbol, "unary" when it is the only one
    let mut all: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut inner: Vec<(usize, usize)> = Vec::new();
    let mut unary: Vec<Vec<usize>> = vec![Vec::new(); n];
    for r in &g.rules {
        let last = r.rhs.len() - 1;
        for (k, s) in r.rhs.iter().enumerate() {
            if let Sym::N(b) = *s {
                all[r.lhs as usize].push(b as usize);
                if k < last {
                    inner.push((r.lhs as usize, b as usize));
                } else if last == 0 {
                    unary[r.lhs as usize].push(b as usize);
                }
            }
        }
    }
    let comp = components(&all);
    if inner.iter().any(|&(a, b)| comp[a] == comp[b]) {
        return false;
    }
    let ucomp = components(&unary);
    !(0..n).any(|a| unary[a].iter().any(|&b| ucomp[a] == ucomp[b]))
}

/// Strongly connected components (Tarjan's algorithm, iterative): component id per node.
fn components(adj: &[Vec<usize>]) -> Vec<usize> {
    let n = adj.len();
    let mut index = vec![usize::MAX; n];
    let mut low = vec![0usize; n];
    let mut on_stack = vec![false; n];
    let mut comp = vec![usize::MAX; n];
    let mut stack: Vec<usize> = Vec::new();
    let mut next_index = 0;
    let mut n_comp = 0;
    for root in 0..n {
        if index[root] != usize::MAX {
            continue;
        }
        // (node, next edge to look at)
        let mut work: Vec<(usize, usize)> = vec![(root, 0)];
        index[root] = next_index;
        low[root] = next_index;
        next_index += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut e)) = work.last_mut() {
            if *e < adj[v].len() {
                let w = adj[v][*e];
                *e += 1;
                if index[w] == usize::MAX {
                    index[w] = next_index;
                    low[w] = next_index;
                    next_index += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    work.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
                continue;
            }
            work.pop();
            if let Some(&(u, _)) = work.last() {
                low[u] = low[u].min(low[v]);
            }
            if low[v] == index[v] {
                while let Some(w) = stack.pop() {
                    on_stack[w] = false;
                    comp[w] = n_comp;
                    if w == v {
                        break;
                    }
                }
                n_comp += 1;
            }
        }
    }
    comp
}

/// One arc being built: terminal, next stack, log-probability, rules expanded.
struct Pending {
    terminal: u32,
    next: Vec<Item>,
    logp: f64,
    rules: Vec<u32>,
}

/// The arcs leaving `stack`: the top item's symbol is expanded until a terminal is read.
/// More than `max_arcs` of them is a [`PrimError::ResourceLimit`].
fn arcs_from(
    g: &Pcfg,
    by_lhs: &[Vec<u32>],
    stack: &[Item],
    max_arcs: usize,
) -> Result<Vec<Pending>> {
    let n_rules = g.rules.len() as u32;
    let start_rhs = [Sym::N(g.start)];
    let rhs = |r: u32| -> &[Sym] {
        if r == n_rules {
            &start_rhs
        } else {
            &g.rules[r as usize].rhs
        }
    };
    let mut out = Vec::new();
    // depth-first over the expansion choices: (stack, logp, rules expanded)
    let mut todo: Vec<(Vec<Item>, f64, Vec<u32>)> = vec![(stack.to_vec(), 0.0, Vec::new())];
    while let Some((mut st, logp, rules)) = todo.pop() {
        let Some((r, k)) = st.pop() else { continue };
        let body = rhs(r);
        if (k as usize) + 1 < body.len() {
            st.push((r, k + 1)); // come back to the rest of the rule
        }
        match body[k as usize] {
            Sym::T(t) => {
                out.push(Pending {
                    terminal: t,
                    next: st,
                    logp,
                    rules,
                });
                if out.len() > max_arcs {
                    return Err(too_many(max_arcs));
                }
            }
            Sym::N(b) => {
                for &r2 in by_lhs[b as usize].iter().rev() {
                    let lp = g.rules[r2 as usize].logp;
                    if lp == f64::NEG_INFINITY {
                        continue;
                    }
                    let mut st2 = st.clone();
                    st2.push((r2, 0));
                    let mut rules2 = rules.clone();
                    rules2.push(r2);
                    todo.push((st2, logp + lp, rules2));
                }
            }
        }
    }
    Ok(out)
}

fn too_many(max_arcs: usize) -> PrimError {
    PrimError::ResourceLimit(format!(
        "the grammar's automaton needs more than {max_arcs} arcs; its general parser is used"
    ))
}

impl Regular {
    /// Compiles `g` when it meets the criterion of the module documentation (`Ok(None)`
    /// otherwise). More than `max_arcs` arcs is a [`PrimError::ResourceLimit`].
    pub fn new(g: &Pcfg, max_arcs: usize) -> Result<Option<Self>> {
        if !is_compilable(g) {
            return Ok(None);
        }
        let n_rules = g.rules.len() as u32;
        let mut by_lhs: Vec<Vec<u32>> = vec![Vec::new(); g.nonterminals.len()];
        for (i, r) in g.rules.iter().enumerate() {
            by_lhs[r.lhs as usize].push(i as u32);
        }
        let mut ids: HashMap<Vec<Item>, u32> = HashMap::new();
        let mut stacks: Vec<Vec<Item>> = vec![vec![(n_rules, 0)]];
        ids.insert(stacks[0].clone(), 0);
        // per state: (terminal, next) -> (max logp, its rules, log-sum)
        type Merged = BTreeMap<ArcKey, (f64, Vec<u32>, f64)>;
        let mut merged: Vec<Merged> = Vec::new();
        let mut n_arcs = 0usize;
        let mut s = 0;
        while s < stacks.len() {
            let mut here: Merged = BTreeMap::new();
            for p in arcs_from(g, &by_lhs, &stacks[s], max_arcs)? {
                let next = if p.next.is_empty() {
                    None
                } else {
                    let len = stacks.len() as u32;
                    let id = *ids.entry(p.next.clone()).or_insert_with(|| {
                        stacks.push(p.next.clone());
                        len
                    });
                    Some(id)
                };
                let e = here.entry((p.terminal, next)).or_insert((
                    f64::NEG_INFINITY,
                    Vec::new(),
                    f64::NEG_INFINITY,
                ));
                e.2 = logsumexp2(e.2, p.logp);
                if p.logp > e.0 {
                    // ties keep the first found: expansion order is rule order
                    e.0 = p.logp;
                    e.1 = p.rules;
                }
            }
            n_arcs += here.len();
            if n_arcs > max_arcs {
                return Err(too_many(max_arcs));
            }
            merged.push(here);
            s += 1;
        }
        let n_states = stacks.len();
        let mut best_arcs = vec![Vec::new(); n_states];
        let mut sum_arcs = vec![Vec::new(); n_states];
        let mut rules_of = vec![HashMap::new(); n_states];
        for (s, m) in merged.into_iter().enumerate() {
            for ((t, next), (lp, rules, lsum)) in m {
                best_arcs[s].push((t, next, lp));
                sum_arcs[s].push((t, next, lsum));
                rules_of[s].insert((t, next), rules);
            }
        }
        let nt = g.terminals.len();
        Ok(Some(Self {
            best: RightLinear::from_arcs(best_arcs, 0, nt),
            sum: RightLinear::from_arcs(sum_arcs, 0, nt),
            rules_of,
            n_states,
        }))
    }

    /// Number of automaton states.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// The best derivation of `tokens`, or None when they are not in the language.
    /// O(n x arcs) time, O(n x live states) memory.
    pub fn best(&self, tokens: &[u32]) -> Result<Option<Derivation>> {
        let Some(bp) = self.best.best(tokens)? else {
            return Ok(None);
        };
        let states = &bp.nonterminals;
        let mut rules = Vec::new();
        for (i, (&s, &t)) in states.iter().zip(tokens).enumerate() {
            let next = states.get(i + 1).copied();
            let chain = self.rules_of[s as usize]
                .get(&(t, next))
                .ok_or_else(|| PrimError::Internal("a best-path arc has no rules".into()))?;
            rules.extend_from_slice(chain);
        }
        Ok(Some(Derivation {
            logprob: bp.logprob,
            rules,
        }))
    }

    /// ln of the best derivation's probability (-inf when not in the language).
    pub fn best_logprob(&self, tokens: &[u32]) -> Result<f64> {
        self.best.best_logprob(tokens)
    }

    /// ln of the total (inside) probability of `tokens` over all derivations.
    pub fn inside(&self, tokens: &[u32]) -> Result<f64> {
        self.sum.inside(tokens)
    }

    /// Distribution of the next terminal after `prefix` (`None`: the string ends).
    pub fn next_symbols(&self, prefix: &[u32]) -> Result<Vec<(Option<u32>, f64)>> {
        self.sum.next_symbols(prefix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grammar::{cky::Cky, inside::Inside, NamedRule};
    use crate::interrupt::Never;
    use proptest::prelude::*;

    fn grammar(text: &str) -> Pcfg {
        let (rules, start) = crate::grammar::text::parse(text).unwrap();
        Pcfg::from_named(&rules, Some(&start)).unwrap()
    }

    fn ids(g: &Pcfg, s: &str) -> Vec<u32> {
        s.split_whitespace()
            .map(|t| g.terminals.iter().position(|x| x == t).unwrap() as u32)
            .collect()
    }

    /// The NLTK-style stream grammar the module documentation starts from.
    const STREAM: &str = "S -> ACT S [0.4] | ACT [0.6]\n\
         ACT -> A0 [0.5] | A1 [0.5]\n\
         A0 -> 'p1' A0_1 [1.0]\n\
         A0_1 -> 'p2' [0.7] | 'p3' [0.3]\n\
         A1 -> 'p1' 'p3' [0.5] | 'p4' [0.5]\n";

    #[test]
    fn the_stream_grammar_compiles_and_agrees_with_cky() {
        let g = grammar(STREAM);
        let r = Regular::new(&g, 1 << 20).unwrap().expect("regular");
        let cky = Cky::new(&g).unwrap();
        let inside = Inside::new(&g).unwrap();
        for s in [
            "p1 p2",
            "p4 p1 p3 p1 p2",
            "p1 p3",
            "p1 p3 p4 p4",
            "p2",
            "p1 p1",
        ] {
            let t = ids(&g, s);
            let want = cky.best(&t).unwrap().map(|b| b.0);
            let got = r.best(&t).unwrap();
            match (want, &got) {
                (None, None) => {}
                (Some(w), Some(d)) => {
                    assert!((w - d.logprob).abs() < 1e-12, "{s}: {w} vs {}", d.logprob);
                    // the rules are a derivation of exactly that probability
                    let lp: f64 = d.rules.iter().map(|&k| g.rules[k as usize].logp).sum();
                    assert!((lp - w).abs() < 1e-12);
                }
                other => panic!("{s}: {other:?}"),
            }
            let wi = inside.inside_logprob(&t, &Never).unwrap();
            let gi = r.inside(&t).unwrap();
            assert!(
                (wi == gi) || (wi - gi).abs() < 1e-9,
                "{s}: inside {wi} vs {gi}"
            );
        }
    }

    #[test]
    fn grammars_that_are_not_compiled() {
        // self-embedding, left recursion, a unary cycle: the general parser keeps them
        for text in [
            "S -> 'a' S 'b' [0.5] | 'a' 'b' [0.5]\n",
            "S -> S 'a' [0.5] | 'a' [0.5]\n",
            "S -> A [0.5] | 'a' [0.5]\nA -> S [0.5] | 'b' [0.5]\n",
        ] {
            assert!(
                Regular::new(&grammar(text), 1 << 20).unwrap().is_none(),
                "{text}"
            );
        }
        // right recursion through a chain of nonterminals is compiled
        assert!(is_compilable(&grammar(STREAM)));
    }

    #[test]
    fn a_long_stream_parses_in_linear_time() {
        let g = grammar(STREAM);
        let r = Regular::new(&g, 1 << 20).unwrap().unwrap();
        let one = ids(&g, "p1 p2 p4 p1 p3");
        let t: Vec<u32> = one.iter().copied().cycle().take(5 * 20_000).collect();
        let d = r.best(&t).unwrap().expect("in the language");
        assert!(d.logprob.is_finite() && d.logprob < 0.0);
        assert!((r.best_logprob(&t).unwrap() - d.logprob).abs() < 1e-6);
    }

    #[test]
    fn the_arc_cap_is_a_resource_limit() {
        let g = grammar(STREAM);
        assert!(matches!(
            Regular::new(&g, 2),
            Err(PrimError::ResourceLimit(_))
        ));
    }

    /// Random grammars that meet the criterion: a symbol at a non-final position, or the only
    /// symbol of a rule, names a later nonterminal; the final symbol of a longer rule any one.
    fn compilable_grammar() -> impl Strategy<Value = Pcfg> {
        let sym = (0u8..6, any::<bool>());
        let rule = (0usize..4, prop::collection::vec(sym, 1..4), 1u32..10);
        prop::collection::vec(rule, 1..12).prop_map(|raw| {
            let mut rules: Vec<NamedRule> = Vec::new();
            for (lhs, body, w) in raw {
                let last = body.len() - 1;
                let rhs = body
                    .iter()
                    .enumerate()
                    .map(|(k, &(v, nonterminal))| {
                        let later = lhs + 1 + (v as usize) % (4 - lhs).max(1);
                        if nonterminal && lhs < 3 && (k < last || last == 0) {
                            (format!("N{}", later.min(3)), false)
                        } else if nonterminal && k == last && last > 0 {
                            (format!("N{}", v % 4), false)
                        } else {
                            (["a", "b", "c"][(v % 3) as usize].to_string(), true)
                        }
                    })
                    .collect();
                rules.push((format!("N{lhs}"), rhs, w as f64));
            }
            // every nonterminal ends: one terminal rule each
            for k in 0..4 {
                rules.push((format!("N{k}"), vec![("a".into(), true)], 1.0));
            }
            let mut total = [0.0f64; 4];
            for r in &rules {
                total[r.0[1..].parse::<usize>().unwrap()] += r.2;
            }
            let named: Vec<NamedRule> = rules
                .into_iter()
                .map(|(l, r, w)| {
                    let p = w / total[l[1..].parse::<usize>().unwrap()];
                    (l, r, p)
                })
                .collect();
            Pcfg::from_named(&named, Some("N0")).unwrap()
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn best_and_inside_equal_cky_and_inside(
            g in compilable_grammar(),
            strings in prop::collection::vec(prop::collection::vec(0u32..3, 1..7), 1..6),
        ) {
            prop_assume!(is_compilable(&g));
            let r = Regular::new(&g, 1 << 16).unwrap().unwrap();
            let cky = Cky::new(&g).unwrap();
            let inside = Inside::new(&g).unwrap();
            for s in strings {
                let t: Vec<u32> = s.into_iter().filter(|&x| (x as usize) < g.terminals.len()).collect();
                if t.is_empty() { continue; }
                let want = cky.best(&t).unwrap().map(|b| b.0);
                let got = r.best(&t).unwrap().map(|d| d.logprob);
                match (want, got) {
                    (None, None) => {}
                    (Some(w), Some(v)) => prop_assert!((w - v).abs() <= 1e-9 * (1.0 + w.abs())),
                    other => prop_assert!(false, "{:?}", other),
                }
                let wi = inside.inside_logprob(&t, &Never).unwrap();
                let gi = r.inside(&t).unwrap();
                prop_assert!(wi == gi || (wi - gi).abs() <= 1e-9 * (1.0 + wi.abs()), "{} {}", wi, gi);
            }
        }
    }
}
