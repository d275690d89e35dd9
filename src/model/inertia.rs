//! Inertia tensors about a CoG (Table B.III): what makes one physical (finite, symmetric, positive
//! definite, principal moments obeying the triangle inequality), and a perturbation that keeps it
//! physical (scaled principal moments, tilted principal axes) for domain randomization.

use crate::error::{GimbalError, Result};
use crate::math::{rot1, rot2, rot3, Mat3, Vec3};

/// Relative tolerance of the triangle inequality of principal moments, as a fraction of the
/// trace. Table B.III's `J_a` violates it by about 2e-8 kg m^2 (2.5e-6 of its trace) through
/// rounding; 1e-5 accepts that and rejects physically impossible bodies.
pub const TRIANGLE_TOLERANCE: f64 = 1e-5;

/// Inertia about a CoG: finite, symmetric, positive definite, principal moments obeying the
/// triangle inequality `I1 + I2 >= I3` (within [`TRIANGLE_TOLERANCE`] of the trace).
pub fn validate_inertia(name: &str, j: &[[f64; 3]; 3]) -> Result<()> {
    for (r, row) in j.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(GimbalError::config(
                    name,
                    format!("entry [{r}][{c}] must be finite, got {v}"),
                ));
            }
        }
    }
    let scale = j[0][0].abs() + j[1][1].abs() + j[2][2].abs();
    for (r, c) in [(0, 1), (0, 2), (1, 2)] {
        if (j[r][c] - j[c][r]).abs() > 1e-9 * scale.max(f64::MIN_POSITIVE) {
            return Err(GimbalError::config(
                name,
                format!(
                    "must be symmetric: [{r}][{c}] = {} but [{c}][{r}] = {}",
                    j[r][c], j[c][r]
                ),
            ));
        }
    }
    let m = nalgebra::Matrix3::from_fn(|r, c| 0.5 * (j[r][c] + j[c][r]));
    let mut eig: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
    eig.sort_by(|a, b| a.total_cmp(b));
    if eig[0] <= 0.0 {
        return Err(GimbalError::config(
            name,
            format!(
                "must be positive definite (principal moments {:.6e}, {:.6e}, {:.6e} kg m^2)",
                eig[0], eig[1], eig[2]
            ),
        ));
    }
    let trace = eig.iter().sum::<f64>();
    if eig[0] + eig[1] < eig[2] - TRIANGLE_TOLERANCE * trace {
        return Err(GimbalError::config(
            name,
            format!(
                "principal moments {:.6e}, {:.6e}, {:.6e} kg m^2 violate the triangle inequality I1 + I2 >= I3: no rigid body has them",
                eig[0], eig[1], eig[2]
            ),
        ));
    }
    Ok(())
}

/// A physically valid inertia tensor: the nominal principal moments scaled by `scales` (the
/// largest is capped at the sum of the others, so the triangle inequality holds) and the
/// principal axes rotated by `tilt` (rad, about x, y, z).
pub fn perturb_inertia(nominal: &[[f64; 3]; 3], scales: [f64; 3], tilt: [f64; 3]) -> [[f64; 3]; 3] {
    let j = Mat3::from_fn(|r, c| nominal[r][c]);
    let eig = j.symmetric_eigen();
    let mut moments: Vec<(f64, usize)> = (0..3).map(|k| (eig.eigenvalues[k] * scales[k].max(1e-6), k)).collect();
    moments.sort_by(|a, b| a.0.total_cmp(&b.0));
    let cap = moments[0].0 + moments[1].0;
    if moments[2].0 > cap {
        moments[2].0 = cap;
    }
    let mut d = Vec3::zeros();
    for (m, k) in moments {
        d[k] = m;
    }
    let q = rot3(tilt[2]) * rot2(tilt[1]) * rot1(tilt[0]) * eig.eigenvectors;
    let out = q * Mat3::from_diagonal(&d) * q.transpose();
    let mut o = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            o[r][c] = 0.5 * (out[(r, c)] + out[(c, r)]);
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use crate::model::Params;

    #[test]
    fn paper_j_a_violates_triangle_inequality_by_rounding_only() {
        let j = Params::paper().J_a;
        let m = nalgebra::Matrix3::from_fn(|r, c| j[r][c]);
        let mut e: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
        e.sort_by(|a, b| a.total_cmp(b));
        let violation = e[2] - e[0] - e[1];
        assert!(violation > 0.0 && violation < 1e-7, "violation {violation}");
    }
}
