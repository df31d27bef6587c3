//! Total (inside) and prefix probabilities of general PCFGs, and the next-symbol
//! distribution they give (thesis Sec. 4.2.9: predict the future observation of a partially
//! observed sequence).
//!
//! Inside: sum-product CKY over the binarised grammar ([`super::binarise`]); the unary
//! closure of each cell solves x = v + U x (U the unary rule matrix), so unary cycles sum
//! their infinite series instead of being cut. Prefix probabilities follow Jelinek and
//! Lafferty (1991): with P(A, i) the probability that A derives a string starting with
//! w_i .. w_{n-1},
//!
//! ```text
//! P(., i) = r_i + M P(., i),  M[A][B] = sum_{A -> B C} p Z_C + p(A -> B),
//! r_i[A]  = [i = n-1] p(A -> w_i) + sum_{j in i+1..n-1} sum_{A -> B C} p In(B, i, j) P(C, j)
//! ```
//!
//! where Z_C is the total probability of everything C derives (1 for a consistent grammar).
//! Values are kept in linear space with one log scale per chart cell, so long strings
//! neither underflow nor lose precision. Cost O(n^3 B) for the inside chart (n tokens, B
//! binary rules, counted over the nonzero entries), O(n^2 B) per prefix probability; memory
//! the nonzero entries of the n^2 / 2 cells. The fixed-point solves stop at relative change
//! 1e-14; a left or unary recursion so strong that they do not converge in 10,000 steps (a
//! grammar whose derivations do not terminate) is an error, never a hang.

use super::binarise::{binarise, Binarised};
use super::Pcfg;
use crate::error::{PrimError, Result};
use crate::interrupt::{check, Interrupt};

const MAX_ITER: usize = 10_000;
/// Bound on n^3 x binary rules / 6 for one parse: beyond it the string is refused.
const MAX_WORK: f64 = 2e10;

/// A sparse cell: nonzero (nonterminal, value) entries in linear space, times exp(scale).
#[derive(Debug, Clone, Default)]
struct Cell {
    entries: Vec<(u32, f64)>,
    scale: f64,
}

/// A grammar compiled for inside and prefix probabilities.
#[derive(Debug, Clone)]
pub struct Inside {
    n: usize,
    start: u32,
    n_terminals: usize,
    lexical: Vec<Vec<(u32, f64)>>,
    /// binary rules by left child: (A, C, p) of A -> B C
    by_left: Vec<Vec<(u32, u32, f64)>>,
    /// closure of the unary matrix U (U[a][b] = p(a -> b))
    unary: Closure,
    /// closure of the left-corner matrix M
    left_corner: Closure,
    /// partition function per nonterminal
    z: Vec<f64>,
    n_binary: usize,
}

/// x = r + M x for a fixed nonnegative M: through the precomputed (I - M)^-1 when the grammar
/// is small enough (exact, and fine for recursions of any strength), else by iteration.
#[derive(Debug, Clone)]
enum Closure {
    /// M = 0: x = r.
    Identity,
    /// (I - M)^-1, transposed (column b contiguous).
    Dense(Vec<f64>),
    Iterate(Vec<Vec<(u32, f64)>>),
}

impl Closure {
    fn new(rows: Vec<Vec<(u32, f64)>>) -> Self {
        let n = rows.len();
        if rows.iter().all(|r| r.is_empty()) {
            return Closure::Identity;
        }
        if n > NEWTON_MAX {
            return Closure::Iterate(rows);
        }
        let mut m = vec![0.0f64; n * n];
        for i in 0..n {
            m[i * n + i] = 1.0;
        }
        for (a, row) in rows.iter().enumerate() {
            for &(b, p) in row {
                m[a * n + b as usize] -= p;
            }
        }
        match gauss_inverse(m, n) {
            // transpose, and clamp the rounding below zero of a nonnegative series
            Some(inv) => {
                let mut t = vec![0.0; n * n];
                for a in 0..n {
                    for b in 0..n {
                        t[b * n + a] = inv[a * n + b].max(0.0);
                    }
                }
                Closure::Dense(t)
            }
            // singular: a part of the grammar never terminates; the iteration tells whether
            // the mass at hand reaches it (zero there is a fine answer, growth is an error)
            None => Closure::Iterate(rows),
        }
    }

    fn apply(&self, r: Vec<f64>, what: &str) -> Result<Vec<f64>> {
        match self {
            Closure::Identity => Ok(r),
            Closure::Iterate(rows) => solve(rows, r, what),
            Closure::Dense(t) => {
                let n = r.len();
                let mut x = vec![0.0; n];
                for (b, &rb) in r.iter().enumerate() {
                    if rb != 0.0 {
                        for (xa, &w) in x.iter_mut().zip(&t[b * n..(b + 1) * n]) {
                            *xa += w * rb;
                        }
                    }
                }
                if x.iter().any(|v| !v.is_finite()) {
                    return Err(diverges(what));
                }
                Ok(x)
            }
        }
    }
}

fn diverges(what: &str) -> PrimError {
    PrimError::InvalidInput(format!(
        "the {what} recursion of the grammar does not converge (its derivations need not \
         terminate); check the rule probabilities"
    ))
}

/// The inverse of a dense n x n matrix by Gauss-Jordan elimination with partial pivoting;
/// None when singular.
fn gauss_inverse(mut m: Vec<f64>, n: usize) -> Option<Vec<f64>> {
    let mut inv = vec![0.0f64; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| m[i * n + col].abs().total_cmp(&m[j * n + col].abs()))?;
        if m[piv * n + col].abs() < 1e-12 {
            return None;
        }
        if piv != col {
            for k in 0..n {
                m.swap(piv * n + k, col * n + k);
                inv.swap(piv * n + k, col * n + k);
            }
        }
        let d = m[col * n + col];
        for k in 0..n {
            m[col * n + k] /= d;
            inv[col * n + k] /= d;
        }
        for i in 0..n {
            if i == col {
                continue;
            }
            let f = m[i * n + col];
            if f != 0.0 {
                for k in 0..n {
                    m[i * n + k] -= f * m[col * n + k];
                    inv[i * n + k] -= f * inv[col * n + k];
                }
            }
        }
    }
    Some(inv)
}

/// Solves x = r + M x (M given by rows, nonnegative) by fixed-point iteration; `r` and the
/// result are dense over `n`.
fn solve(rows: &[Vec<(u32, f64)>], r: Vec<f64>, what: &str) -> Result<Vec<f64>> {
    if rows.iter().all(|row| row.is_empty()) {
        return Ok(r);
    }
    let mut x = r.clone();
    let mut next = vec![0.0; x.len()];
    for _ in 0..MAX_ITER {
        let mut change = 0.0f64;
        let mut size = 0.0f64;
        for (a, row) in rows.iter().enumerate() {
            let v = r[a] + row.iter().map(|&(b, p)| p * x[b as usize]).sum::<f64>();
            change = change.max((v - x[a]).abs());
            size = size.max(v.abs());
            next[a] = v;
        }
        std::mem::swap(&mut x, &mut next);
        if !size.is_finite() {
            break;
        }
        if change <= 1e-14 * size {
            return Ok(x);
        }
    }
    Err(diverges(what))
}

/// Largest grammar (nonterminals after binarisation) whose partition function is found by
/// Newton's method with a dense solve; larger ones use the plain fixed-point iteration.
const NEWTON_MAX: usize = 400;

/// The partition function Z_A = sum over rules p prod Z_children (the total probability of
/// the finite derivations from A): the least fixed point, reached from 0 by Newton's method
/// (Etessami and Yannakakis: monotone, and fast even for critical grammars, where the plain
/// iteration crawls at 1/k), with the plain iteration for very large grammars.
fn partition_function(
    n: usize,
    lexical: &[Vec<(u32, f64)>],
    unary: &[(u32, u32, f64)],
    binary: &[(u32, u32, u32, f64)],
) -> Vec<f64> {
    let mut lex = vec![0.0; n];
    for rules in lexical {
        for &(a, lp) in rules {
            lex[a as usize] += lp.exp();
        }
    }
    let f = |z: &[f64]| -> Vec<f64> {
        let mut next = lex.clone();
        for &(a, b, lp) in unary {
            next[a as usize] += lp.exp() * z[b as usize];
        }
        for &(a, b, c, lp) in binary {
            next[a as usize] += lp.exp() * z[b as usize] * z[c as usize];
        }
        next
    };
    let mut z = vec![0.0f64; n];
    if n <= NEWTON_MAX {
        for _ in 0..200 {
            let fz = f(&z);
            let resid: Vec<f64> = fz.iter().zip(&z).map(|(u, v)| u - v).collect();
            // stop on the step, not the residual: at a critical point the residual is the
            // square of the error, so it is tiny long before z is
            if resid.iter().all(|r| *r == 0.0) {
                return z;
            }
            // (I - J) delta = F(z) - z, J the Jacobian of F at z
            let mut m = vec![0.0f64; n * n];
            for i in 0..n {
                m[i * n + i] = 1.0;
            }
            for &(a, b, lp) in unary {
                m[a as usize * n + b as usize] -= lp.exp();
            }
            for &(a, b, c, lp) in binary {
                let p = lp.exp();
                m[a as usize * n + b as usize] -= p * z[c as usize];
                m[a as usize * n + c as usize] -= p * z[b as usize];
            }
            let Some(delta) = gauss_solve(m, resid, n) else {
                break; // singular at a critical point: finish with the plain iteration
            };
            let next: Vec<f64> = z
                .iter()
                .zip(&delta)
                .map(|(v, d)| (v + d).max(0.0))
                .collect();
            if next.iter().any(|v| !v.is_finite()) {
                break;
            }
            let change = next
                .iter()
                .zip(&z)
                .map(|(u, v)| (u - v).abs())
                .fold(0.0, f64::max);
            z = next;
            if change <= 1e-15 * z.iter().fold(1e-300, |a: f64, &b| a.max(b)) {
                break;
            }
        }
    }
    for _ in 0..MAX_ITER {
        let next = f(&z);
        let change = next
            .iter()
            .zip(&z)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max);
        z = next;
        if change <= 1e-16 {
            break;
        }
    }
    z
}

/// Solves the dense system `m x = r` (n x n, row-major) by Gaussian elimination with
/// partial pivoting; None when singular.
fn gauss_solve(mut m: Vec<f64>, mut r: Vec<f64>, n: usize) -> Option<Vec<f64>> {
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| m[i * n + col].abs().total_cmp(&m[j * n + col].abs()))?;
        if m[piv * n + col].abs() < 1e-13 {
            return None;
        }
        if piv != col {
            for k in 0..n {
                m.swap(piv * n + k, col * n + k);
            }
            r.swap(piv, col);
        }
        let d = m[col * n + col];
        for i in col + 1..n {
            let f = m[i * n + col] / d;
            if f != 0.0 {
                for k in col..n {
                    m[i * n + k] -= f * m[col * n + k];
                }
                r[i] -= f * r[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| m[i * n + k] * x[k]).sum();
        x[i] = (r[i] - s) / m[i * n + i];
    }
    Some(x)
}

impl Inside {
    /// Compiles `g` (binarisation, partition function, unary and left-corner matrices).
    pub fn new(g: &Pcfg) -> Result<Self> {
        let Binarised {
            n,
            lexical,
            binary,
            unary,
            start,
            ..
        } = binarise(g)?;
        let z = partition_function(n, &lexical, &unary, &binary);
        let mut by_left: Vec<Vec<(u32, u32, f64)>> = vec![Vec::new(); n];
        let mut left_corner: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        for &(a, b, c, lp) in &binary {
            by_left[b as usize].push((a, c, lp.exp()));
            left_corner[a as usize].push((b, lp.exp() * z[c as usize]));
        }
        let mut unary_rows: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        for &(a, b, lp) in &unary {
            unary_rows[a as usize].push((b, lp.exp()));
            left_corner[a as usize].push((b, lp.exp()));
        }
        Ok(Inside {
            n,
            start,
            n_terminals: lexical.len(),
            lexical: lexical
                .into_iter()
                .map(|r| r.into_iter().map(|(a, lp)| (a, lp.exp())).collect())
                .collect(),
            by_left,
            unary: Closure::new(unary_rows),
            left_corner: Closure::new(left_corner),
            z,
            n_binary: binary.len(),
        })
    }

    fn check_tokens(&self, tokens: &[u32]) -> Result<()> {
        if let Some(bad) = tokens.iter().find(|&&x| x as usize >= self.n_terminals) {
            return Err(PrimError::InvalidInput(format!(
                "token id {bad} is not a terminal of the grammar"
            )));
        }
        let t = tokens.len() as f64;
        if t * t * t * self.n_binary.max(1) as f64 / 6.0 > MAX_WORK {
            return Err(PrimError::ResourceLimit(format!(
                "{} tokens are too many for a general grammar with {} binary rules (cubic \
                 cost); right-linear grammars parse streams of any length",
                tokens.len(),
                self.n_binary
            )));
        }
        Ok(())
    }

    /// Dense vector (linear, with log scale) to a sparse cell, normalised by its maximum.
    fn to_cell(dense: &[f64], scale: f64) -> Cell {
        let m = dense.iter().copied().fold(0.0, f64::max);
        if m <= 0.0 || m.is_nan() || !scale.is_finite() {
            return Cell {
                entries: Vec::new(),
                scale: f64::NEG_INFINITY,
            };
        }
        Cell {
            entries: dense
                .iter()
                .enumerate()
                .filter(|(_, &v)| v > 0.0)
                .map(|(a, &v)| (a as u32, v / m))
                .collect(),
            scale: scale + m.ln(),
        }
    }

    /// The inside chart: cell (i, j) over tokens i..j (closed under unary rules).
    fn chart(&self, tokens: &[u32], stop: &dyn Interrupt) -> Result<Vec<Cell>> {
        let t = tokens.len();
        let n = self.n;
        let idx = |i: usize, j: usize| i * (t + 1) + j;
        let mut chart = vec![Cell::default(); (t + 1) * (t + 1)];
        for (i, &tok) in tokens.iter().enumerate() {
            let mut v = vec![0.0; n];
            for &(a, p) in &self.lexical[tok as usize] {
                v[a as usize] += p;
            }
            let v = self.unary.apply(v, "unary")?;
            chart[idx(i, i + 1)] = Self::to_cell(&v, 0.0);
        }
        let mut acc = vec![0.0f64; n];
        let mut right = vec![0.0f64; n];
        for w in 2..=t {
            check(stop)?;
            for i in 0..=t - w {
                let j = i + w;
                let base = (i + 1..j)
                    .map(|k| chart[idx(i, k)].scale + chart[idx(k, j)].scale)
                    .fold(f64::NEG_INFINITY, f64::max);
                if base == f64::NEG_INFINITY {
                    chart[idx(i, j)] = Self::to_cell(&[], base);
                    continue;
                }
                acc.iter_mut().for_each(|v| *v = 0.0);
                for k in i + 1..j {
                    self.add_binary(
                        &chart[idx(i, k)],
                        &chart[idx(k, j)],
                        base,
                        &mut acc,
                        &mut right,
                    );
                }
                let v = self.unary.apply(acc.clone(), "unary")?;
                chart[idx(i, j)] = Self::to_cell(&v, base);
            }
        }
        Ok(chart)
    }

    /// acc[A] += sum over A -> B C of p * l[B] * r[C], in the scale `base` (both the inside
    /// chart and the prefix recursion combine a left span with a right part this way).
    /// `right` is an all-zero scratch vector over the nonterminals, left all zero.
    fn add_binary(&self, l: &Cell, r: &Cell, base: f64, acc: &mut [f64], right: &mut [f64]) {
        let f = (l.scale + r.scale - base).exp();
        if f == 0.0 {
            return;
        }
        for &(c, v) in &r.entries {
            right[c as usize] = v;
        }
        for &(b, lb) in &l.entries {
            for &(a, c, p) in &self.by_left[b as usize] {
                acc[a as usize] += f * p * lb * right[c as usize];
            }
        }
        for &(c, _) in &r.entries {
            right[c as usize] = 0.0;
        }
    }

    fn value(cell: &Cell, a: u32) -> f64 {
        cell.entries
            .iter()
            .find(|e| e.0 == a)
            .map_or(f64::NEG_INFINITY, |e| e.1.ln() + cell.scale)
    }

    /// ln P(tokens) summed over all derivations from the start symbol (-inf: not in the
    /// language). Empty input has probability 0.
    pub fn inside_logprob(&self, tokens: &[u32], stop: &dyn Interrupt) -> Result<f64> {
        self.check_tokens(tokens)?;
        if tokens.is_empty() {
            return Ok(f64::NEG_INFINITY);
        }
        let t = tokens.len();
        let chart = self.chart(tokens, stop)?;
        Ok(Self::value(&chart[t], self.start))
    }

    /// P(., i) for every suffix start i of a prefix of length `len` whose inside chart is
    /// `chart` (over `t + 1` columns) and whose last token is `last`; returns the cell of
    /// i = 0.
    fn prefix_cells(&self, chart: &[Cell], t: usize, len: usize, last: u32) -> Result<Cell> {
        let n = self.n;
        let idx = |i: usize, j: usize| i * (t + 1) + j;
        let mut pre: Vec<Cell> = vec![Cell::default(); len];
        let mut acc = vec![0.0f64; n];
        let mut right = vec![0.0f64; n];
        for i in (0..len).rev() {
            // terms: the lexical rule at the last position (scale 0), and every split j
            let mut base = if i == len - 1 { 0.0 } else { f64::NEG_INFINITY };
            for j in i + 1..len {
                base = base.max(chart[idx(i, j)].scale + pre[j].scale);
            }
            if base == f64::NEG_INFINITY {
                pre[i] = Self::to_cell(&[], base);
                continue;
            }
            acc.iter_mut().for_each(|v| *v = 0.0);
            if i == len - 1 {
                let f = (-base).exp();
                for &(a, p) in &self.lexical[last as usize] {
                    acc[a as usize] += f * p;
                }
            }
            for j in i + 1..len {
                self.add_binary(&chart[idx(i, j)], &pre[j], base, &mut acc, &mut right);
            }
            let v = self.left_corner.apply(acc.clone(), "left-corner")?;
            pre[i] = Self::to_cell(&v, base);
        }
        Ok(pre.swap_remove(0))
    }

    /// ln of the probability that a string of the language starts with `prefix` (ln Z_S,
    /// 0 for a consistent grammar, for the empty prefix).
    pub fn prefix_logprob(&self, prefix: &[u32], stop: &dyn Interrupt) -> Result<f64> {
        self.check_tokens(prefix)?;
        let Some(&last) = prefix.last() else {
            return Ok(self.z[self.start as usize].ln());
        };
        let t = prefix.len();
        let chart = self.chart(prefix, stop)?;
        let cell = self.prefix_cells(&chart, t, t, last)?;
        Ok(Self::value(&cell, self.start))
    }

    /// The distribution of the next token after `prefix`: (terminal id, probability) for
    /// every terminal that can follow, and `None` for the end of the string; empty when the
    /// prefix cannot occur. Normalised to sum to 1 (a consistent grammar needs no
    /// normalisation). Cost: one inside chart plus O(n^2 B) per terminal.
    pub fn next_symbols(
        &self,
        prefix: &[u32],
        stop: &dyn Interrupt,
    ) -> Result<Vec<(Option<u32>, f64)>> {
        self.check_tokens(prefix)?;
        let t = prefix.len();
        let chart = self.chart(prefix, stop)?;
        let mut out: Vec<(Option<u32>, f64)> = Vec::new();
        if t > 0 {
            let end = Self::value(&chart[t], self.start);
            if end > f64::NEG_INFINITY {
                out.push((None, end));
            }
        }
        for a in 0..self.n_terminals as u32 {
            check(stop)?;
            // the chart of prefix + a is the chart of prefix plus its last column, which
            // prefix_cells does not read: spans ending at the new token never enter r_i
            let cell = self.prefix_cells(&chart, t, t + 1, a)?;
            let lp = Self::value(&cell, self.start);
            if lp > f64::NEG_INFINITY {
                out.push((Some(a), lp));
            }
        }
        let m = out.iter().map(|e| e.1).fold(f64::NEG_INFINITY, f64::max);
        if m == f64::NEG_INFINITY {
            return Ok(Vec::new());
        }
        let total: f64 = out.iter().map(|e| (e.1 - m).exp()).sum();
        Ok(out
            .into_iter()
            .map(|(s, lp)| (s, (lp - m).exp() / total))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grammar::NamedRule;
    use crate::interrupt::Never;

    type R<'a> = (&'a str, &'a [(&'a str, bool)], f64);

    fn g(rules: &[R<'_>]) -> Pcfg {
        let named: Vec<NamedRule> = rules
            .iter()
            .map(|(l, r, p)| {
                (
                    l.to_string(),
                    r.iter().map(|(s, t)| (s.to_string(), *t)).collect(),
                    *p,
                )
            })
            .collect();
        Pcfg::from_named(&named, None).unwrap()
    }

    fn ids(g: &Pcfg, s: &str) -> Vec<u32> {
        s.split_whitespace()
            .map(|w| g.terminal(w).unwrap())
            .collect()
    }

    #[test]
    fn ambiguous_grammar_sums_both_parses() {
        // S -> S S [0.3] | 'a' [0.7]: "a a a" has two trees, each 0.3^2 0.7^3
        let gr = g(&[
            ("S", &[("S", false), ("S", false)], 0.3),
            ("S", &[("a", true)], 0.7),
        ]);
        let ins = Inside::new(&gr).unwrap();
        let lp = ins.inside_logprob(&ids(&gr, "a a a"), &Never).unwrap();
        let want = (2.0 * 0.3f64.powi(2) * 0.7f64.powi(3)).ln();
        assert!((lp - want).abs() < 1e-12, "{lp} vs {want}");
        // Catalan numbers of trees: 5 for four tokens
        let lp4 = ins.inside_logprob(&ids(&gr, "a a a a"), &Never).unwrap();
        assert!((lp4 - (5.0 * 0.3f64.powi(3) * 0.7f64.powi(4)).ln()).abs() < 1e-12);
    }

    #[test]
    fn unary_cycles_sum_their_series() {
        // S -> A [1]; A -> S [0.5] | 'a' [0.5]: P(a) = 0.5 / (1 - 0.5) = 1
        let gr = g(&[
            ("S", &[("A", false)], 1.0),
            ("A", &[("S", false)], 0.5),
            ("A", &[("a", true)], 0.5),
        ]);
        let ins = Inside::new(&gr).unwrap();
        let lp = ins.inside_logprob(&ids(&gr, "a"), &Never).unwrap();
        assert!(lp.abs() < 1e-12, "{lp}");
        // a probability-one unary cycle never terminates: an error, not a hang
        let bad = g(&[
            ("S", &[("A", false)], 1.0),
            ("A", &[("S", false)], 1.0),
            ("B", &[("b", true)], 1.0),
        ]);
        let ins = Inside::new(&bad).unwrap();
        let t = ins.inside_logprob(&[0], &Never);
        assert!(t.is_err() || t.unwrap() == f64::NEG_INFINITY);
    }

    #[test]
    fn prefix_and_next_symbols_of_a_small_language() {
        // S -> 'a' S 'b' [0.4] | 'a' 'b' [0.6]: the language a^k b^k
        let gr = g(&[
            ("S", &[("a", true), ("S", false), ("b", true)], 0.4),
            ("S", &[("a", true), ("b", true)], 0.6),
        ]);
        let ins = Inside::new(&gr).unwrap();
        let (a, b) = (gr.terminal("a").unwrap(), gr.terminal("b").unwrap());
        // every string starts with a
        assert!(ins.prefix_logprob(&[a], &Never).unwrap().abs() < 1e-12);
        // a a ...: only through the first rule
        let lp = ins.prefix_logprob(&[a, a], &Never).unwrap();
        assert!((lp - 0.4f64.ln()).abs() < 1e-12, "{lp}");
        // after "a": b with 0.6, a with 0.4; never the end
        let next = ins.next_symbols(&[a], &Never).unwrap();
        let get = |s: Option<u32>| next.iter().find(|e| e.0 == s).map_or(0.0, |e| e.1);
        assert!((get(Some(b)) - 0.6).abs() < 1e-12 && (get(Some(a)) - 0.4).abs() < 1e-12);
        assert_eq!(get(None), 0.0);
        // after "a b": the end for sure
        let next = ins.next_symbols(&[a, b], &Never).unwrap();
        assert_eq!(next.len(), 1);
        assert_eq!(next[0].0, None);
        assert!((next[0].1 - 1.0).abs() < 1e-12);
        // an impossible prefix has no continuation
        assert!(ins.next_symbols(&[b], &Never).unwrap().is_empty());
        assert_eq!(ins.prefix_logprob(&[b], &Never).unwrap(), f64::NEG_INFINITY);
    }

    #[test]
    fn long_inputs_are_refused_not_run() {
        let gr = g(&[
            ("S", &[("S", false), ("S", false)], 0.3),
            ("S", &[("a", true)], 0.7),
        ]);
        let ins = Inside::new(&gr).unwrap();
        let many = vec![0u32; 100_000];
        assert!(ins.inside_logprob(&many, &Never).is_err());
        assert!(ins.inside_logprob(&[7], &Never).is_err());
    }
}
