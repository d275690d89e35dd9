//! An independent derivation of the gimbal's equations of motion: Lagrange's equations of the
//! same two-body chain, built from rotation matrices and Jacobians alone (nothing from the paper's
//! Appendix A), on a static base with an arbitrary attitude. Partial derivatives of the mass
//! matrix and of the potential energy are taken by complex-step differentiation, which is exact
//! to round-off. A disagreement with the consistent forward dynamics means one of the two models
//! has a wrong term.

mod common;

use gimbal_gym::math::{c_base_from_inertial, Mat3, Vec2, Vec3};
use gimbal_gym::model::newton_euler::forward;
use gimbal_gym::{BaseMotion, Formulation, Model, Params, State};
use nalgebra::{Complex, Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};

type C = Complex<f64>;
const H: f64 = 1e-30; // complex step

fn c(x: f64) -> C {
    C::new(x, 0.0)
}
fn lift_m(m: &Mat3) -> Matrix3<C> {
    m.map(c)
}
fn lift_v(v: &Vec3) -> Vector3<C> {
    v.map(c)
}
fn tilde_c(v: &Vector3<C>) -> Matrix3<C> {
    let z = c(0.0);
    Matrix3::new(z, -v.z, v.y, v.z, z, -v.x, -v.y, v.x, z)
}
/// Active rotations R2, R3 (child -> parent components).
fn rot2c(x: C) -> Matrix3<C> {
    let (s, co) = (x.sin(), x.cos());
    let (o, z) = (c(1.0), c(0.0));
    Matrix3::new(co, z, s, z, o, z, -s, z, co)
}
fn rot3c(x: C) -> Matrix3<C> {
    let (s, co) = (x.sin(), x.cos());
    let (o, z) = (c(1.0), c(0.0));
    Matrix3::new(co, -s, z, s, co, z, z, z, o)
}

struct Chain {
    m_a: C,
    m_m: C,
    j_a: Matrix3<C>,
    j_m: Matrix3<C>,
    r_ga: Vector3<C>,
    r_gm: Vector3<C>,
    r_ma: Vector3<C>,
    r_ab: Vector3<C>,
    c_ob: Matrix3<C>,
    g: C,
}

impl Chain {
    fn new(p: &Params, euler321: &Vec3) -> Self {
        let m = Model::new(p, Formulation::Consistent).unwrap();
        Self {
            m_a: c(m.m_a),
            m_m: c(m.m_m),
            j_a: lift_m(&m.j_a),
            j_m: lift_m(&m.j_m),
            r_ga: lift_v(&m.r_ga),
            r_gm: lift_v(&m.r_gm),
            r_ma: lift_v(&m.r_ma),
            r_ab: lift_v(&m.r_ab),
            c_ob: lift_m(&c_base_from_inertial(euler321).transpose()),
            g: c(m.g),
        }
    }

    /// M(q) = sum over bodies of m Jv^T Jv + Jw^T J Jw (Jv in base axes, Jw in body axes).
    fn mass(&self, psi: C, theta: C) -> Matrix2<C> {
        let u2 = Vector3::new(c(0.0), c(1.0), c(0.0));
        let u3 = Vector3::new(c(0.0), c(0.0), c(1.0));
        let a = rot3c(psi);
        let b = rot2c(theta);
        let z = Vector3::new(c(0.0), c(0.0), c(0.0));
        let jv_a = Matrix3x2::from_columns(&[a * tilde_c(&u3) * self.r_ga, z]);
        let jw_a = Matrix3x2::from_columns(&[u3, z]);
        let jv_m = Matrix3x2::from_columns(&[
            a * tilde_c(&u3) * (self.r_ma + b * self.r_gm),
            a * b * tilde_c(&u2) * self.r_gm,
        ]);
        let jw_m = Matrix3x2::from_columns(&[b.transpose() * u3, u2]);
        jv_a.transpose() * jv_a * self.m_a
            + jw_a.transpose() * self.j_a * jw_a
            + jv_m.transpose() * jv_m * self.m_m
            + jw_m.transpose() * self.j_m * jw_m
    }

    /// V(q) = m g z for both CoGs (inertial z up).
    fn potential(&self, psi: C, theta: C) -> C {
        let a = rot3c(psi);
        let b = rot2c(theta);
        let r_ga = self.r_ab + a * self.r_ga;
        let r_gm = self.r_ab + a * (self.r_ma + b * self.r_gm);
        ((self.c_ob * r_ga).z * self.m_a + (self.c_ob * r_gm).z * self.m_m) * self.g
    }

    /// Lagrange: M qdd = tau - Mdot qd + 1/2 grad(qd^T M qd) - grad V.
    fn accelerations(&self, x: &State, tau: &Vec2) -> Vec2 {
        let (psi, theta) = (x.psi, x.theta);
        let qd = Vector2::new(x.psi_dot, x.theta_dot);
        let m = self.mass(c(psi), c(theta)).map(|v| v.re);
        let dm_dpsi = self.mass(C::new(psi, H), c(theta)).map(|v| v.im / H);
        let dm_dtheta = self.mass(c(psi), C::new(theta, H)).map(|v| v.im / H);
        let dv = Vector2::new(
            self.potential(C::new(psi, H), c(theta)).im / H,
            self.potential(c(psi), C::new(theta, H)).im / H,
        );
        let mdot = dm_dpsi * qd.x + dm_dtheta * qd.y;
        let grad_ke = Vector2::new(0.5 * qd.dot(&(dm_dpsi * qd)), 0.5 * qd.dot(&(dm_dtheta * qd)));
        let rhs = tau - mdot * qd + grad_ke - dv;
        m.lu().solve(&rhs).unwrap()
    }
}

#[test]
fn lagrange_agrees_with_consistent_newton_euler() {
    let mut r = common::rng(2024);
    let mut worst: f64 = 0.0;
    for case in 0..200 {
        let params = if case % 2 == 0 {
            Params::paper()
        } else {
            common::perturbed_params(&mut r, 8e-3)
        };
        let euler = if case % 4 < 2 {
            Vec3::zeros()
        } else {
            Vec3::new(
                common::uniform(&mut r, -3.0, 3.0),
                common::uniform(&mut r, -1.2, 1.2),
                common::uniform(&mut r, -3.0, 3.0),
            )
        };
        let x = common::state(&mut r);
        let torque = Vec2::new(common::uniform(&mut r, -0.5, 0.5), common::uniform(&mut r, -0.5, 0.5));
        let friction = Vec2::new(common::uniform(&mut r, -0.1, 0.1), common::uniform(&mut r, -0.1, 0.1));
        let chain = Chain::new(&params, &euler);
        let lagrange = chain.accelerations(&x, &(torque - friction));
        let model = Model::new(&params, Formulation::Consistent).unwrap();
        let base = BaseMotion {
            euler321: euler,
            ..BaseMotion::STATIC
        };
        let (ne, _) = forward(&model, &x, &torque, &base, &friction).unwrap();
        let err = (lagrange - ne).norm() / (1.0 + ne.norm());
        worst = worst.max(err);
        assert!(err < 1e-9, "case {case}: Lagrange {lagrange} vs Newton-Euler {ne}");
    }
    println!("worst relative disagreement Lagrange vs consistent Newton-Euler: {worst:.2e}");
}

/// The paper's formulation, taken literally, does not agree with Lagrange once the CoGs are offset
/// (this is what the consistent formulation fixes).
#[test]
fn paper_formulation_disagrees_with_lagrange_under_offsets() {
    let mut r = common::rng(99);
    let params = common::perturbed_params(&mut r, 8e-3);
    let euler = Vec3::new(0.0, 0.4, 0.3);
    let x = common::state(&mut r);
    let torque = Vec2::new(0.1, 0.1);
    let lagrange = Chain::new(&params, &euler).accelerations(&x, &torque);
    let model = Model::new(&params, Formulation::Paper).unwrap();
    let base = BaseMotion {
        euler321: euler,
        ..BaseMotion::STATIC
    };
    // the paper's T_e sign
    let (paper, _) = forward(&model, &x, &Vec2::new(0.1, -0.1), &base, &Vec2::zeros()).unwrap();
    assert!((lagrange - paper).norm() > 1e-2, "Lagrange {lagrange} vs paper {paper}");
}
