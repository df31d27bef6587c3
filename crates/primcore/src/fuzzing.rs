//! Entry points of the fuzz targets (`fuzz/`, run with `cargo +nightly fuzz run NAME`), kept
//! here so a stable smoke test can drive the same code with random inputs. Each takes raw
//! bytes and must return without panicking whatever they are: the grammar text reader (and
//! the parsers it feeds), and the loader of model and chain parts (what a model file's JSON
//! becomes before the model is rebuilt).

use crate::grammar::{cky::Cky, inside::Inside, Pcfg, RightLinear};
use crate::interrupt::Never;
use crate::serial::{ChainParts, ModelParts};

/// Grammar text: read it; when it is a grammar, compile every engine and parse a few token
/// strings drawn from its own terminals.
pub fn grammar_text(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok((rules, start)) = crate::grammar::text::parse(text) else {
        return;
    };
    let Ok(g) = Pcfg::from_named(&rules, Some(&start)) else {
        return;
    };
    let n = g.terminals.len() as u32;
    let probes: Vec<Vec<u32>> = (0..4u32)
        .map(|k| (0..k + 1).map(|i| (i * 7 + k) % n.max(1)).collect())
        .collect();
    if let Some(rl) = RightLinear::new(&g) {
        for p in &probes {
            let _ = rl.best(p);
            let _ = rl.inside(p);
            let _ = rl.next_symbols(p);
        }
    }
    if let Ok(cky) = Cky::new(&g) {
        for p in &probes {
            let _ = cky.best(p);
        }
    }
    if let Ok(ins) = Inside::new(&g) {
        for p in &probes {
            let _ = ins.inside_logprob(p, &Never);
            let _ = ins.next_symbols(p, &Never);
        }
    }
}

/// A little reader of fuzz bytes: sizes and floats, zero when the bytes run out.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }
    fn small(&mut self, max: usize) -> usize {
        self.u8() as usize % (max + 1)
    }
    fn f64(&mut self) -> f64 {
        match self.u8() % 8 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => -1.0,
            3 => 0.0,
            _ => {
                let mut b = [0u8; 8];
                for x in &mut b {
                    *x = self.u8();
                }
                f64::from_le_bytes(b)
            }
        }
    }
}

/// Model and chain parts built from the bytes (sizes, indices and values all hostile): the
/// loader must refuse them with an error or rebuild a valid model, never panic.
pub fn model_parts(data: &[u8]) {
    let mut b = Bytes(data);
    let d = b.small(4);
    let n = b.small(6);
    let nc = b.small(8);
    let parts = ModelParts {
        d,
        rule: ["fusion", "mixture", "moment", "bogus"][b.small(3)].to_string(),
        min_covar: b.f64(),
        n_types: b.small(4),
        state_n: (0..n).map(|_| b.small(3)).collect(),
        state_labels: (0..n)
            .map(|_| (0..b.small(2)).map(|_| b.small(4)).collect())
            .collect(),
        rank: (0..n).map(|_| b.small(7)).collect(),
        comp_state: (0..nc).map(|_| b.small(7)).collect(),
        comp_weight: (0..nc).map(|_| b.f64()).collect(),
        comp_mean: (0..nc * d + b.small(1)).map(|_| b.f64()).collect(),
        comp_cov: (0..nc * d * d).map(|_| b.f64()).collect(),
        trans: (0..b.small(10))
            .map(|_| (b.small(7), b.small(7), b.f64()))
            .collect(),
        start: (0..b.small(3)).map(|_| (b.small(7), b.f64())).collect(),
    };
    if let Ok(model) = crate::hmm::Model::from_parts(&parts) {
        // a model that loads must decode without panicking
        let x: Vec<f64> = (0..3 * model.d).map(|i| i as f64 * 0.1).collect();
        if let Ok(seq) = crate::seq::Seq::new(&x, 3, model.d) {
            let _ = crate::fit::decode(&model, seq);
        }
    }
    let m = b.small(8);
    let chains = ChainParts {
        d,
        lens: (0..b.small(3)).map(|_| b.small(3)).collect(),
        frames: (0..m).map(|_| b.small(5)).collect(),
        starts: (0..m).map(|_| b.small(9)).collect(),
        means: (0..m * d).map(|_| b.f64()).collect(),
        covs: (0..m * d * d + b.small(1)).map(|_| b.f64()).collect(),
    };
    let _ = chains.to_chains();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// The stable smoke run of the fuzz targets: thousands of random and mutated inputs.
    #[test]
    fn fuzz_targets_survive_random_inputs() {
        let mut rng = SplitMix64::new(2024);
        let seeds: [&[u8]; 3] = [
            b"S -> 'a' S [0.5] | 'b' [0.5]\n",
            b"S -> A B [1.0]\nA -> 'a' [0.6] | A A [0.4]\nB -> 'b' [1.0]\n",
            b"S -> A [1.0]\nA -> S [0.5] | 'x' [0.5]\n",
        ];
        for k in 0..3000 {
            let n = (rng.next_u64() % 64) as usize;
            let mut data: Vec<u8> = if k % 2 == 0 {
                seeds[k % 3].to_vec()
            } else {
                (0..n).map(|_| rng.next_u64() as u8).collect()
            };
            // mutate: flip, insert, delete a few bytes
            for _ in 0..(rng.next_u64() % 4) {
                if data.is_empty() {
                    break;
                }
                let i = (rng.next_u64() as usize) % data.len();
                match rng.next_u64() % 3 {
                    0 => data[i] ^= 1 << (rng.next_u64() % 8),
                    1 => data.insert(i, rng.next_u64() as u8),
                    _ => {
                        data.remove(i);
                    }
                }
            }
            grammar_text(&data);
            model_parts(&data);
        }
    }
}
