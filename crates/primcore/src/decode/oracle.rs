//! Independent references for the decoders' tests (a table Viterbi that keeps every
//! back-pointer, enumeration of every path) and the demonstrations they fit models to.

/// The inputs of one Viterbi run.
pub(crate) struct Lattice<'a> {
    /// ln start probability per decoding state (-inf: cannot start there).
    pub(crate) log_start: &'a [f64],
    /// `preds[j]` = (i, ln p_ij) for every transition into j.
    pub(crate) preds: &'a [Vec<(usize, f64)>],
    /// Row-major `t x n_base` table of ln emission densities.
    pub(crate) log_b: &'a [f64],
    pub(crate) n_base: usize,
    /// Emission column of each decoding state (identity when `None`).
    pub(crate) map: Option<&'a [usize]>,
    /// States the path may end in (all when `None`).
    pub(crate) accept: Option<&'a [bool]>,
}

/// Runs Viterbi over `t` frames. Returns `None` when no path has non-zero probability.
pub(crate) fn viterbi(lat: &Lattice<'_>, t: usize) -> Option<super::Decoded> {
    let n = lat.preds.len();
    if t == 0 || n == 0 {
        return None;
    }
    let col = |e: usize| lat.map.map_or(e, |m| m[e]);
    let mut delta: Vec<f64> = (0..n)
        .map(|e| lat.log_start[e] + lat.log_b[col(e)])
        .collect();
    let mut next = vec![f64::NEG_INFINITY; n];
    let mut back = vec![u32::MAX; t * n];
    for f in 1..t {
        let row = &lat.log_b[f * lat.n_base..(f + 1) * lat.n_base];
        let bp = &mut back[f * n..(f + 1) * n];
        for j in 0..n {
            let mut best = f64::NEG_INFINITY;
            let mut arg = u32::MAX;
            for &(i, lp) in &lat.preds[j] {
                let v = delta[i] + lp;
                if v > best {
                    best = v;
                    arg = i as u32;
                }
            }
            next[j] = best + row[col(j)];
            bp[j] = arg;
        }
        std::mem::swap(&mut delta, &mut next);
    }
    let mut end = None;
    let mut best = f64::NEG_INFINITY;
    for (j, &v) in delta.iter().enumerate() {
        if lat.accept.is_some_and(|a| !a[j]) {
            continue;
        }
        if v > best {
            best = v;
            end = Some(j);
        }
    }
    let mut s = end?;
    if !best.is_finite() {
        return None;
    }
    let mut path = vec![0usize; t];
    path[t - 1] = s;
    for f in (1..t).rev() {
        let p = back[f * n + s];
        if p == u32::MAX {
            return None;
        }
        s = p as usize;
        path[f - 1] = s;
    }
    Some(super::Decoded {
        logprob: best,
        path,
    })
}

/// The best score of any path by enumeration (tiny models only): `logp[i][j]` dense ln
/// transition probabilities, `log_b` a `t x n` emission table.
pub(crate) fn brute_force(start: &[f64], logp: &[Vec<f64>], log_b: &[f64], t: usize) -> f64 {
    let n = start.len();
    let mut best = f64::NEG_INFINITY;
    let total = n.pow(t as u32);
    for code in 0..total {
        let mut c = code;
        let path: Vec<usize> = (0..t)
            .map(|_| {
                let s = c % n;
                c /= n;
                s
            })
            .collect();
        let mut v = start[path[0]] + log_b[path[0]];
        for f in 1..t {
            v += logp[path[f - 1]][path[f]] + log_b[f * n + path[f]];
        }
        best = best.max(v);
    }
    best
}

/// The ends the demonstrations of [`branching_demos`] turn to.
pub(crate) const BRANCH_ENDS: [(f64, f64); 3] = [(6.0, 2.0), (5.0, -3.0), (2.0, 5.0)];

/// `count` 2-D demonstrations (flat `2 per(k)` frames each) that go right for `per(k)`
/// frames, then turn to end k mod 3 of [`BRANCH_ENDS`], with marker noise: fitted, their
/// valid paths share a prefix.
pub(crate) fn branching_demos(
    rng: &mut crate::rng::SplitMix64,
    count: usize,
    per: impl Fn(usize) -> usize,
) -> Vec<Vec<f64>> {
    (0..count)
        .map(|k| {
            let e = BRANCH_ENDS[k % 3];
            let per = per(k);
            (0..2 * per)
                .flat_map(|i| {
                    let (a, b) = if i < per {
                        (3.0 * i as f64 / per as f64, 0.0)
                    } else {
                        let u = (i - per) as f64 / per as f64;
                        (3.0 + u * (e.0 - 3.0), u * e.1)
                    };
                    [a + 0.03 * rng.normal(), b + 0.03 * rng.normal()]
                })
                .collect()
        })
        .collect()
}

/// The merged model of 2-D demonstrations at the test covering of `alpha` and `noise`.
pub(crate) fn fit_2d(data: &[Vec<f64>], alpha: f64, noise: f64) -> crate::fit::Fitted {
    let seqs: Vec<crate::seq::Seq> = data
        .iter()
        .map(|x| crate::seq::Seq::new(x, x.len() / 2, 2).expect("2-D frames"))
        .collect();
    let cfg = crate::fit::FitConfig {
        cover: crate::covering::test_config(alpha, noise),
        theta: None,
        rule: crate::hmm::MergeRule::Fusion,
        online: false,
    };
    crate::fit::fit(&seqs, &cfg).expect("a fit of the test demonstrations")
}
