//! Multivariate Gaussian densities with a cached Cholesky factor.

use crate::error::{PrimError, Result};
use nalgebra::{DMatrix, DVector};

const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// A d-dimensional Gaussian. The Cholesky factor, the precision matrix and the
/// log-normaliser are computed once at construction, so `log_pdf` costs O(d^2) and no
/// allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian {
    mean: Vec<f64>,
    cov: DMatrix<f64>,
    /// Lower Cholesky factor L (cov = L L^T), row-major, d*d.
    chol: Vec<f64>,
    prec: DMatrix<f64>,
    log_det: f64,
    /// -0.5 (d ln 2 pi + ln |cov|)
    log_norm: f64,
}

impl Gaussian {
    /// Builds a Gaussian from a mean and a covariance. The covariance is symmetrised and
    /// `min_covar` is added to its diagonal (the floor that keeps every state positive
    /// definite). If the Cholesky factorisation still fails, the floor is raised tenfold up
    /// to eight times before giving up with [`PrimError::NotPositiveDefinite`].
    pub fn new(mean: Vec<f64>, cov: DMatrix<f64>, min_covar: f64) -> Result<Self> {
        let d = mean.len();
        if d == 0 || cov.nrows() != d || cov.ncols() != d {
            return Err(PrimError::InvalidInput(format!(
                "Gaussian needs a mean of length d >= 1 and a d x d covariance, got {} and {}x{}",
                d,
                cov.nrows(),
                cov.ncols()
            )));
        }
        if mean.iter().any(|v| !v.is_finite()) || cov.iter().any(|v| !v.is_finite()) {
            return Err(PrimError::InvalidInput(
                "Gaussian parameters must be finite".to_string(),
            ));
        }
        let sym = (&cov + cov.transpose()) * 0.5;
        let scale = (sym.trace() / d as f64).abs().max(f64::MIN_POSITIVE);
        let mut floor = min_covar.max(0.0);
        for attempt in 0..9 {
            let mut c = sym.clone();
            for i in 0..d {
                c[(i, i)] += floor;
            }
            if let Some(ch) = c.clone().cholesky() {
                let l = ch.l();
                let log_det = 2.0 * (0..d).map(|i| l[(i, i)].ln()).sum::<f64>();
                let prec = ch.inverse();
                if log_det.is_finite() && prec.iter().all(|v| v.is_finite()) {
                    let mut chol = vec![0.0; d * d];
                    for i in 0..d {
                        for j in 0..=i {
                            chol[i * d + j] = l[(i, j)];
                        }
                    }
                    return Ok(Self {
                        mean,
                        cov: c,
                        chol,
                        prec,
                        log_det,
                        log_norm: -0.5 * (d as f64 * LN_2PI + log_det),
                    });
                }
            }
            // Raise the floor relative to the matrix scale so that huge and tiny data both work.
            floor = if attempt == 0 {
                floor.max(scale * 1e-12)
            } else {
                floor * 10.0
            };
        }
        Err(PrimError::NotPositiveDefinite { floor })
    }

    /// Maximum-likelihood mean and covariance of `rows` (row-major, `n x d`), widened by
    /// `extra_var` (added to the diagonal: the expected per-dimension noise variance) and
    /// floored by `min_covar`. Cost O(n d^2). The tests' reference for the covering's
    /// streaming moments.
    #[cfg(test)]
    pub(crate) fn from_points(
        rows: &[f64],
        d: usize,
        extra_var: &[f64],
        min_covar: f64,
    ) -> Result<Self> {
        let n = rows.len() / d.max(1);
        if n == 0 || rows.len() != n * d {
            return Err(PrimError::InvalidInput(
                "a Gaussian needs at least one point".to_string(),
            ));
        }
        let mut mean = vec![0.0; d];
        for r in rows.chunks_exact(d) {
            for (m, v) in mean.iter_mut().zip(r) {
                *m += v / n as f64;
            }
        }
        let mut cov = DMatrix::<f64>::zeros(d, d);
        for r in rows.chunks_exact(d) {
            for i in 0..d {
                for j in 0..d {
                    cov[(i, j)] += (r[i] - mean[i]) * (r[j] - mean[j]) / n as f64;
                }
            }
        }
        for (i, v) in extra_var.iter().enumerate().take(d) {
            cov[(i, i)] += v;
        }
        Self::new(mean, cov, min_covar)
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }
    pub fn mean_vector(&self) -> DVector<f64> {
        DVector::from_column_slice(&self.mean)
    }
    pub fn cov(&self) -> &DMatrix<f64> {
        &self.cov
    }
    pub fn precision(&self) -> &DMatrix<f64> {
        &self.prec
    }
    pub fn log_det(&self) -> f64 {
        self.log_det
    }
    /// -0.5 (d ln 2 pi + ln |cov|).
    pub fn log_norm(&self) -> f64 {
        self.log_norm
    }
    /// The lower Cholesky factor L (cov = L L^T), row-major d x d.
    pub fn chol_factor(&self) -> &[f64] {
        &self.chol
    }

    /// Squared Mahalanobis distance (x - mu)^T cov^-1 (x - mu), by forward substitution
    /// with the cached factor: O(d^2), no allocation for d <= 16.
    pub fn mahalanobis_sq(&self, x: &[f64]) -> f64 {
        let d = self.mean.len();
        let mut buf = [0.0f64; 16];
        let mut heap;
        let z: &mut [f64] = if d <= 16 {
            &mut buf[..d]
        } else {
            heap = vec![0.0; d];
            &mut heap[..]
        };
        let mut acc = 0.0;
        for i in 0..d {
            let row = &self.chol[i * d..i * d + i + 1];
            let mut s = x[i] - self.mean[i];
            for j in 0..i {
                s -= row[j] * z[j];
            }
            let zi = s / row[i];
            z[i] = zi;
            acc += zi * zi;
        }
        acc
    }

    /// Natural-log density at `x` (length d). O(d^2).
    pub fn log_pdf(&self, x: &[f64]) -> f64 {
        self.log_norm - 0.5 * self.mahalanobis_sq(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_normal_density() {
        let g = Gaussian::new(vec![0.0, 0.0], DMatrix::identity(2, 2), 0.0).unwrap();
        let lp = g.log_pdf(&[0.0, 0.0]);
        assert!((lp - (-(2.0 * std::f64::consts::PI).ln())).abs() < 1e-12);
        let lp1 = g.log_pdf(&[1.0, 0.0]);
        assert!((lp - lp1 - 0.5).abs() < 1e-12);
    }

    #[test]
    fn correlated_density_matches_closed_form() {
        let cov = DMatrix::from_row_slice(2, 2, &[2.0, 0.6, 0.6, 1.0]);
        let g = Gaussian::new(vec![1.0, -1.0], cov.clone(), 0.0).unwrap();
        let x = DVector::from_column_slice(&[0.3, 0.2]);
        let mu = DVector::from_column_slice(&[1.0, -1.0]);
        let inv = cov.clone().try_inverse().unwrap();
        let diff = &x - &mu;
        let m = (diff.transpose() * &inv * &diff)[(0, 0)];
        let expect = -0.5 * (2.0 * LN_2PI + cov.determinant().ln() + m);
        assert!((g.log_pdf(x.as_slice()) - expect).abs() < 1e-12);
    }

    #[test]
    fn singular_covariance_is_floored() {
        // Collinear points: rank-1 scatter.
        let pts = [0.0, 0.0, 1.0, 1.0, 2.0, 2.0];
        let g = Gaussian::from_points(&pts, 2, &[0.0, 0.0], 1e-6).unwrap();
        assert!(g.log_det().is_finite());
        assert!(g.log_pdf(&[1.0, 1.0]).is_finite());
    }

    #[test]
    fn single_point_with_noise_is_isotropic() {
        let g = Gaussian::from_points(&[3.0, 4.0], 2, &[0.25, 0.25], 0.0).unwrap();
        assert_eq!(g.mean(), &[3.0, 4.0]);
        assert!((g.cov()[(0, 0)] - 0.25).abs() < 1e-15);
        assert!(g.cov()[(0, 1)].abs() < 1e-15);
    }

    #[test]
    fn non_finite_is_rejected() {
        assert!(Gaussian::new(vec![f64::NAN], DMatrix::identity(1, 1), 0.0).is_err());
    }
}
