//! Kullback–Leibler divergence between Gaussian states (thesis Eq. 4.1 and 4.2).

use crate::gaussian::Gaussian;

/// D_KL(a || b), Eq. 4.1, in nats. O(d^2) with the cached precision matrices.
pub fn kl(a: &Gaussian, b: &Gaussian) -> f64 {
    let d = a.dim();
    let pb = b.precision();
    let sa = a.cov();
    let mut tr = 0.0;
    for i in 0..d {
        for j in 0..d {
            tr += pb[(i, j)] * sa[(j, i)];
        }
    }
    let maha = quad(pb, a.mean(), b.mean());
    finite_distance(0.5 * (b.log_det() - a.log_det() + tr + maha - d as f64))
}

/// Clamps rounding below zero; a NaN (an overflowed precision) is an infinite distance, so
/// it never passes a merge threshold.
fn finite_distance(v: f64) -> f64 {
    if v.is_nan() {
        f64::INFINITY
    } else {
        v.max(0.0)
    }
}

/// Symmetric KL divergence (D(a||b) + D(b||a)) / 2, Eq. 4.2. The log-determinants cancel,
/// which makes it cheaper and better conditioned than two calls to [`kl`]. O(d^2).
pub fn sym_kl(a: &Gaussian, b: &Gaussian) -> f64 {
    let d = a.dim();
    let (pa, pb) = (a.precision(), b.precision());
    let (sa, sb) = (a.cov(), b.cov());
    let mut tr = 0.0;
    for i in 0..d {
        for j in 0..d {
            tr += pb[(i, j)] * sa[(j, i)] + pa[(i, j)] * sb[(j, i)];
        }
    }
    let maha = quad(pa, a.mean(), b.mean()) + quad(pb, a.mean(), b.mean());
    finite_distance(0.25 * (tr + maha - 2.0 * d as f64))
}

/// (x - y)^T P (x - y)
fn quad(p: &nalgebra::DMatrix<f64>, x: &[f64], y: &[f64]) -> f64 {
    let d = x.len();
    let mut acc = 0.0;
    for i in 0..d {
        let di = x[i] - y[i];
        let mut row = 0.0;
        for j in 0..d {
            row += p[(i, j)] * (x[j] - y[j]);
        }
        acc += di * row;
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use nalgebra::DMatrix;
    use proptest::prelude::*;

    fn gauss(mean: Vec<f64>, a: f64, b: f64, c: f64) -> Gaussian {
        // covariance from a lower factor [[a,0],[b,c]] so it is always SPD
        let l = DMatrix::from_row_slice(2, 2, &[a, 0.0, b, c]);
        Gaussian::new(mean, &l * l.transpose(), 1e-9).unwrap()
    }

    #[test]
    fn identical_states_have_zero_distance() {
        let g = gauss(vec![1.0, 2.0], 1.0, 0.3, 0.5);
        assert!(sym_kl(&g, &g) < 1e-12);
        assert!(kl(&g, &g) < 1e-12);
    }

    #[test]
    fn equal_covariance_gives_half_mahalanobis() {
        let a = Gaussian::new(vec![0.0, 0.0], DMatrix::identity(2, 2), 0.0).unwrap();
        let b = Gaussian::new(vec![3.0, 4.0], DMatrix::identity(2, 2), 0.0).unwrap();
        assert!((sym_kl(&a, &b) - 12.5).abs() < 1e-12);
    }

    #[test]
    fn matches_monte_carlo_estimate() {
        let a = gauss(vec![0.0, 0.0], 1.0, 0.4, 0.7);
        let b = gauss(vec![0.8, -0.3], 1.3, -0.2, 0.9);
        let la = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.4, 0.7]);
        let mut rng = SplitMix64::new(11);
        let n = 400_000;
        let mut acc = 0.0;
        for _ in 0..n {
            let z = nalgebra::DVector::from_vec(vec![rng.normal(), rng.normal()]);
            let x = &la * z;
            acc += a.log_pdf(x.as_slice()) - b.log_pdf(x.as_slice());
        }
        let mc = acc / n as f64;
        let exact = kl(&a, &b);
        assert!((mc - exact).abs() < 0.01, "mc {mc} exact {exact}");
    }

    proptest! {
        #[test]
        fn symmetric_and_nonnegative(
            m1 in prop::collection::vec(-5.0f64..5.0, 2),
            m2 in prop::collection::vec(-5.0f64..5.0, 2),
            a1 in 0.1f64..3.0, b1 in -2.0f64..2.0, c1 in 0.1f64..3.0,
            a2 in 0.1f64..3.0, b2 in -2.0f64..2.0, c2 in 0.1f64..3.0,
        ) {
            let g1 = gauss(m1, a1, b1, c1);
            let g2 = gauss(m2, a2, b2, c2);
            let s12 = sym_kl(&g1, &g2);
            let s21 = sym_kl(&g2, &g1);
            prop_assert!(s12 >= 0.0);
            prop_assert!((s12 - s21).abs() <= 1e-9 * (1.0 + s12));
            let avg = 0.5 * (kl(&g1, &g2) + kl(&g2, &g1));
            prop_assert!((s12 - avg).abs() <= 1e-8 * (1.0 + avg));
        }
    }
}
