//! The polynomial disturbance torques of the paper: the general form of Eqn 14 and the torques
//! of Eqns 18–19 used in the paper's simulations. These are torques *added* to the drive
//! (ARCHITECTURE.md §3: `-0.2 psi_dot` damps).
//!
//! ## The basis of Eqn 14
//!
//! Eqn 14 uses the single and dual combinations of eight basis variables plus a bias (8 + 28 + 1
//! = 37 coefficients per axis). The paper prints only `k1 theta_dot`, `k2 theta`,
//! `k34 psi_dot^2 theta^2`, `k35 psi_dot^2 theta_dot^2`, `k36 theta_dot^2 theta^2` and the bias
//! `k37`; the ordering below is the one consistent with all five:
//!
//! `x = [theta_dot, theta, psi_dot, psi, psi^2, psi_dot^2, theta^2, theta_dot^2]`,
//! `k1..k8` multiply `x1..x8`, `k9..k36` multiply the products `x_i x_j` (`i < j`) in
//! lexicographic order (`k9 = x1 x2 = theta_dot theta`, ..., `k36 = x7 x8`), and `k37` is the bias.
//! Every term of Eqns 18–19 lies in this basis (e.g. `theta^3 = x2 x7`).

use std::ops::{Mul, Sub};

use serde::{Deserialize, Serialize};

use crate::math::{State, Vec2};

/// Number of coefficients per axis in Eqn 14.
pub const N_TERMS: usize = 37;

/// The eight basis variables of Eqn 14 at `x` (rad, rad/s).
pub fn basis_variables(x: &State) -> [f64; 8] {
    [
        x.theta_dot,
        x.theta,
        x.psi_dot,
        x.psi,
        x.psi * x.psi,
        x.psi_dot * x.psi_dot,
        x.theta * x.theta,
        x.theta_dot * x.theta_dot,
    ]
}

/// All 37 regressors of Eqn 14 at `x` (the rows of the matrix A of Eqn 15).
pub fn regressors(x: &State) -> [f64; N_TERMS] {
    let v = basis_variables(x);
    let mut out = [0.0; N_TERMS];
    out[..8].copy_from_slice(&v);
    let mut k = 8;
    for i in 0..8 {
        for j in (i + 1)..8 {
            out[k] = v[i] * v[j];
            k += 1;
        }
    }
    out[36] = 1.0;
    out
}

/// Index (0-based) of the product `x_i x_j` (`i < j`, 0-based) among the 37 regressors.
pub fn pair_index(i: usize, j: usize) -> usize {
    assert!(i < j && j < 8);
    8 + (0..i).map(|r| 7 - r).sum::<usize>() + (j - i - 1)
}

/// Eqn 14 with coefficients `k[axis][term]` (N m per unit of the regressor).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Polynomial {
    /// `k1..k37` of the azimuth axis (`T_da`).
    pub yaw: Vec<f64>,
    /// `k1..k37` of the elevation axis (`T_dm`).
    pub pitch: Vec<f64>,
}

impl Polynomial {
    /// All coefficients zero.
    pub fn zero() -> Self {
        Self {
            yaw: vec![0.0; N_TERMS],
            pitch: vec![0.0; N_TERMS],
        }
    }

    /// Eqns 18–19 written in the basis of Eqn 14.
    pub fn paper() -> Self {
        // x indices: 0 th_dot, 1 th, 2 psi_dot, 3 psi, 4 psi^2, 5 psi_dot^2, 6 th^2, 7 th_dot^2
        let mut yaw = vec![0.0; N_TERMS];
        yaw[0] = -0.08; // theta_dot
        yaw[1] = -0.01; // theta
        yaw[6] = -0.02; // theta^2
        yaw[2] = -0.2; // psi_dot
        yaw[3] = -0.01; // psi
        yaw[pair_index(1, 3)] = -0.01; // theta psi
        yaw[pair_index(1, 6)] = -0.02; // theta^3
        yaw[pair_index(1, 4)] = -0.1; // theta psi^2
        yaw[pair_index(3, 6)] = -0.05; // psi theta^2
        yaw[36] = -0.00045;
        let mut pitch = vec![0.0; N_TERMS];
        pitch[0] = -0.08; // theta_dot
        pitch[1] = -0.05; // theta
        pitch[6] = -0.08; // theta^2
        pitch[2] = -0.02; // psi_dot
        pitch[3] = -0.01; // psi
        pitch[4] = -0.02; // psi^2
        pitch[pair_index(1, 3)] = -0.03; // theta psi
        pitch[pair_index(1, 4)] = -0.02; // theta psi^2
        pitch[pair_index(3, 6)] = -0.02; // psi theta^2
        pitch[36] = -0.00045;
        Self { yaw, pitch }
    }

    /// Check the coefficient counts and finiteness; `field` prefixes error names.
    pub fn validate(&self, field: &str) -> crate::Result<()> {
        for (axis, k) in [("yaw", &self.yaw), ("pitch", &self.pitch)] {
            if k.len() != N_TERMS {
                return Err(crate::GimbalError::config(
                    format!("{field}.{axis}"),
                    format!("needs {N_TERMS} coefficients k1..k37, got {}", k.len()),
                ));
            }
            if let Some(i) = k.iter().position(|v| !v.is_finite()) {
                return Err(crate::GimbalError::config(
                    format!("{field}.{axis}[{i}]"),
                    "must be finite",
                ));
            }
        }
        Ok(())
    }

    /// `[T_da, T_dm]` (N m) at `x`, times `scale`.
    pub fn torques(&self, x: &State, scale: f64) -> Vec2 {
        let r = regressors(x);
        let dot = |k: &[f64]| k.iter().zip(r.iter()).map(|(a, b)| a * b).sum::<f64>();
        Vec2::new(dot(&self.yaw), dot(&self.pitch)) * scale
    }
}

/// Eqns 18–19 exactly as printed: `[T_da, T_dm]` (N m) at `x = [psi_a, psi_a_dot, theta_m,
/// theta_m_dot]` (rad, rad/s).
pub fn paper_torques(x: &State) -> Vec2 {
    let [t_da, t_dm] = paper_torques_of(x.psi, x.psi_dot, x.theta, x.theta_dot, |c| c);
    Vec2::new(t_da, t_dm)
}

/// Eqns 18–19 in any arithmetic `T` with constants `k(c)`: the one statement of the printed
/// polynomials, evaluated term by term in the printed order (so that the SIMD kernel's lanes,
/// `T` = a vector of f64, are bitwise [`paper_torques`]). `p, pd, t, td` = `psi_a, psi_a_dot,
/// theta_m, theta_m_dot` (rad, rad/s); returns `[T_da, T_dm]` (N m).
#[inline(always)]
pub fn paper_torques_of<T>(p: T, pd: T, t: T, td: T, k: impl Fn(f64) -> T) -> [T; 2]
where
    T: Copy + Mul<Output = T> + Sub<Output = T>,
{
    let t_da = k(-0.08) * td
        - k(0.01) * t
        - k(0.02) * t * t
        - k(0.2) * pd
        - k(0.01) * p
        - k(0.01) * t * p
        - k(0.02) * t * t * t
        - k(0.1) * t * p * p
        - k(0.05) * p * t * t
        - k(0.00045);
    let t_dm = k(-0.08) * td
        - k(0.05) * t
        - k(0.08) * t * t
        - k(0.02) * pd
        - k(0.01) * p
        - k(0.02) * p * p
        - k(0.03) * t * p
        - k(0.02) * t * p * p
        - k(0.02) * p * t * t
        - k(0.00045);
    [t_da, t_dm]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_matches_the_printed_indices() {
        let x = State {
            psi: 0.3,
            psi_dot: -1.1,
            theta: 0.2,
            theta_dot: 0.7,
        };
        let r = regressors(&x);
        assert_eq!(r[0], x.theta_dot); // k1
        assert_eq!(r[1], x.theta); // k2
        assert!((r[33] - x.psi_dot.powi(2) * x.theta.powi(2)).abs() < 1e-15); // k34
        assert!((r[34] - x.psi_dot.powi(2) * x.theta_dot.powi(2)).abs() < 1e-15); // k35
        assert!((r[35] - x.theta_dot.powi(2) * x.theta.powi(2)).abs() < 1e-15); // k36
        assert_eq!(r[36], 1.0); // k37
        assert_eq!(pair_index(0, 1), 8);
        assert_eq!(pair_index(6, 7), 35);
    }

    #[test]
    fn eqn_14_basis_reproduces_eqns_18_19() {
        let p = Polynomial::paper();
        for k in 0..100 {
            let s = k as f64 * 0.37;
            let x = State {
                psi: 0.7 * s.sin(),
                psi_dot: 3.0 * (1.3 * s).cos(),
                theta: 0.3 * (0.7 * s).sin(),
                theta_dot: -2.0 * s.cos(),
            };
            assert!((p.torques(&x, 1.0) - paper_torques(&x)).norm() < 1e-15);
        }
    }
}
