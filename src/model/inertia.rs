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
    // The common case without eigenvalues: m positive definite and its largest principal moment
    // at most (1 + tol) tr / 2 (the triangle inequality: I1 + I2 - I3 = tr - 2 I3), both with a
    // margin far above rounding, so the eigenvalue test below would pass too. Anything closer
    // to a boundary takes that test.
    let bound = 0.5 * (1.0 + TRIANGLE_TOLERANCE) * m.trace();
    if clearly_positive_definite(&m) && clearly_positive_definite(&(Mat3::from_diagonal_element(bound) - m)) {
        return Ok(());
    }
    check_principal_moments(name, &m)
}

/// The eigenvalue test of [`validate_inertia`] on the symmetric `m`.
fn check_principal_moments(name: &str, m: &Mat3) -> Result<()> {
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

/// Whether the symmetric `a` is positive definite with its smallest eigenvalue above `1e-12`
/// of its trace: its leading principal minors exceed `1e-12` of the trace's powers (then
/// `lambda_min >= det / lambda_max^2 > 1e-12 tr`, and their rounding, of order `1e-16 tr^k`,
/// cannot decide it). False when unsure, never true for a matrix that is not.
fn clearly_positive_definite(a: &Mat3) -> bool {
    let s = a.trace();
    if !(s > 0.0) {
        return false;
    }
    let m1 = a[(0, 0)];
    let m2 = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)];
    let m3 = a.determinant();
    let eps = 1e-12;
    m1 > eps * s && m2 > eps * s * s && m3 > eps * s * s * s
}

/// The eigen-decomposition of a nominal inertia, remembered per thread for the last two
/// matrices (a plant's two bodies): resets perturb the same nominal every episode, and the
/// decomposition of the same bits is the same bits.
fn nominal_eigen(j: &Mat3) -> (Vec3, Mat3) {
    type Entry = ([u64; 9], Vec3, Mat3);
    thread_local! {
        static LAST: std::cell::RefCell<[Option<Entry>; 2]> = const { std::cell::RefCell::new([None, None]) };
    }
    let key: [u64; 9] = std::array::from_fn(|k| j[(k / 3, k % 3)].to_bits());
    LAST.with(|cell| {
        let mut last = cell.borrow_mut();
        if let Some((_, v, q)) = last.iter().flatten().find(|e| e.0 == key) {
            return (*v, *q);
        }
        let eig = j.symmetric_eigen();
        last[1] = last[0].take();
        last[0] = Some((key, eig.eigenvalues, eig.eigenvectors));
        (eig.eigenvalues, eig.eigenvectors)
    })
}

/// A physically valid inertia tensor: the nominal principal moments scaled by `scales` (the
/// largest is capped at the sum of the others, so the triangle inequality holds) and the
/// principal axes rotated by `tilt` (rad, about x, y, z).
pub fn perturb_inertia(nominal: &[[f64; 3]; 3], scales: [f64; 3], tilt: [f64; 3]) -> [[f64; 3]; 3] {
    let j = Mat3::from_fn(|r, c| nominal[r][c]);
    let (eigenvalues, eigenvectors) = nominal_eigen(&j);
    let mut moments: [(f64, usize); 3] = std::array::from_fn(|k| (eigenvalues[k] * scales[k].max(1e-6), k));
    moments.sort_by(|a, b| a.0.total_cmp(&b.0));
    let cap = moments[0].0 + moments[1].0;
    if moments[2].0 > cap {
        moments[2].0 = cap;
    }
    let mut d = Vec3::zeros();
    for (m, k) in moments {
        d[k] = m;
    }
    let q = rot3(tilt[2]) * rot2(tilt[1]) * rot1(tilt[0]) * eigenvectors;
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
    use super::*;
    use crate::model::Params;
    use proptest::prelude::*;

    proptest! {
        /// The shortcut decides as the eigenvalue test: random bodies on and near both
        /// boundaries (a moment near zero, the largest near the sum of the others).
        #[test]
        fn validation_decides_as_the_eigenvalue_test(
            a in 1e-4f64..1.0, b in 1e-4f64..1.0,
            near in prop_oneof![Just(0.0), -1e-4f64..1e-4, -1e-12f64..1e-12, -1.0f64..1.0],
            zero_moment in any::<bool>(),
            tilt in prop::array::uniform3(-3.2f64..3.2),
        ) {
            // (a, b, a + b (1 + near)) or (a, b, |near| a): at, inside and outside the boundaries
            let c = if zero_moment { near.abs() * a } else { (a + b) * (1.0 + near) };
            let q = rot3(tilt[2]) * rot2(tilt[1]) * rot1(tilt[0]);
            let m = q * Mat3::from_diagonal(&Vec3::new(a, b, c)) * q.transpose();
            let m = Mat3::from_fn(|r, k| 0.5 * (m[(r, k)] + m[(k, r)]));
            let j: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|k| m[(r, k)]));
            prop_assert_eq!(validate_inertia("J", &j).is_ok(), check_principal_moments("J", &m).is_ok());
        }
    }

    #[test]
    fn a_perturbed_inertia_is_the_same_from_the_remembered_decomposition() {
        let j = Params::paper().J_m;
        let first = perturb_inertia(&j, [1.1, 0.9, 1.05], [0.01, -0.02, 0.03]);
        let _ = perturb_inertia(&Params::paper().J_a, [1.0, 1.2, 0.8], [0.0, 0.1, 0.0]);
        let m = Mat3::from_fn(|r, c| j[r][c]);
        let eig = m.symmetric_eigen();
        let (v, q) = nominal_eigen(&m);
        assert_eq!((v, q), (eig.eigenvalues, eig.eigenvectors));
        assert_eq!(first, perturb_inertia(&j, [1.1, 0.9, 1.05], [0.01, -0.02, 0.03]));
    }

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
