//! Invariants of the Newton–Euler forward and inverse dynamics (Eqns 12–13) and of the reduced
//! 2x2 form, for both formulations.

mod common;

use gimbal_gym::math::Vec2;
use gimbal_gym::model::newton_euler::{forward, inverse, System};
use gimbal_gym::model::reduced::Reduced;
use gimbal_gym::{BaseMotion, Formulation, Model, Params, State};
use proptest::prelude::*;

const FORMULATIONS: [Formulation; 2] = [Formulation::Consistent, Formulation::Paper];

fn rel_close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// inverse(forward(T)) == T with identical reactions, on random states, base motion, friction
    /// and perturbed parameters. A failure means Eqns 12 and 13 are not solving the same system.
    #[test]
    fn inverse_of_forward_is_identity(seed in any::<u64>()) {
        let (params, x, base, friction, torque) = common::dynamics_case(&mut common::rng(seed));
        for f in FORMULATIONS {
            let model = Model::new(&params, f).unwrap();
            let (qdd, react_f) = forward(&model, &x, &torque, &base, &friction).unwrap();
            let (t_back, react_i) = inverse(&model, &x, &qdd, &base, &friction).unwrap();
            for k in 0..2 {
                prop_assert!(rel_close(t_back[k], torque[k], 1e-9), "{f:?}: torque {t_back} vs {torque}");
            }
            for k in 0..10 {
                prop_assert!(rel_close(react_f[k], react_i[k], 1e-9), "{f:?}: reaction {k}: {} vs {}", react_f[k], react_i[k]);
            }
            // The solution satisfies Eqn 12 itself.
            let sys = System::new(&model, &x, &base, &friction);
            prop_assert!(sys.residual(&qdd, &react_f, &torque).norm() < 1e-9);
        }
    }

    /// The reduced 2x2 form agrees with the 12x12 solve to round-off, both ways.
    #[test]
    fn reduced_form_matches_full_solve(seed in any::<u64>()) {
        let (params, x, base, friction, torque) = common::dynamics_case(&mut common::rng(seed));
        for f in FORMULATIONS {
            let model = Model::new(&params, f).unwrap();
            let red = Reduced::new(&model, &x, &base, &friction).unwrap();
            let (qdd, _) = forward(&model, &x, &torque, &base, &friction).unwrap();
            let qdd_red = red.accelerations(&torque).unwrap();
            for k in 0..2 {
                prop_assert!(rel_close(qdd_red[k], qdd[k], 1e-10), "{f:?}: {qdd_red} vs {qdd}");
            }
            let (tq, _) = inverse(&model, &x, &qdd, &base, &friction).unwrap();
            let tq_red = red.torques(&qdd);
            for k in 0..2 {
                prop_assert!(rel_close(tq_red[k], tq[k], 1e-10), "{f:?}: {tq_red} vs {tq}");
            }
            if f == Formulation::Consistent {
                // A Lagrangian mass matrix: symmetric positive definite.
                let m = red.mass;
                prop_assert!((m[(0, 1)] - m[(1, 0)]).abs() < 1e-12 * m.norm());
                prop_assert!(m[(0, 0)] > 0.0 && m.determinant() > 0.0);
            }
        }
    }
}

/// Signs (ARCHITECTURE.md §3, error 4): +T_a accelerates +psi_a in both formulations; +T_e accelerates
/// +theta_m under "consistent" and -theta_m under "paper" (the paper's sign).
#[test]
fn drive_signs() {
    let x = State::default();
    for (f, pitch_sign) in [(Formulation::Consistent, 1.0), (Formulation::Paper, -1.0)] {
        let model = Model::new(&Params::paper(), f).unwrap();
        let (qdd, _) = forward(&model, &x, &Vec2::new(0.1, 0.0), &BaseMotion::STATIC, &Vec2::zeros()).unwrap();
        assert!(qdd.x > 0.0, "{f:?}: +T_a gave psi_dd = {}", qdd.x);
        let (qdd, _) = forward(&model, &x, &Vec2::new(0.0, 0.1), &BaseMotion::STATIC, &Vec2::zeros()).unwrap();
        assert!(qdd.y * pitch_sign > 0.0, "{f:?}: +T_e gave theta_dd = {}", qdd.y);
        // A joint friction torque opposes the drive: T_e = T_frm gives no pitch acceleration
        // (balanced gimbal at rest).
        let (qdd, _) = forward(
            &model,
            &x,
            &Vec2::new(0.05, 0.1),
            &BaseMotion::STATIC,
            &Vec2::new(0.05, 0.1),
        )
        .unwrap();
        assert!(
            qdd.norm() < 1e-12,
            "{f:?}: friction equal to the drive left qdd = {qdd}"
        );
    }
}

/// Near rest on a static level base, a 0.1 N m yaw torque gives the acceleration of the total
/// inertia about the yaw axis (analytic check of the magnitude).
#[test]
fn yaw_acceleration_magnitude_at_rest() {
    let model = Model::new(&Params::paper().ideal(), Formulation::Consistent).unwrap();
    let (qdd, _) = forward(
        &model,
        &State::default(),
        &Vec2::new(0.1, 0.0),
        &BaseMotion::STATIC,
        &Vec2::zeros(),
    )
    .unwrap();
    // Both CoGs lie on the yaw axis, so the yaw inertia is J_azz + J_mzz (theta = 0).
    let j = model.j_a[(2, 2)] + model.j_m[(2, 2)];
    assert!((qdd.x - 0.1 / j).abs() < 1e-12, "{} vs {}", qdd.x, 0.1 / j);
    assert!(qdd.y.abs() < 1e-12);
}

/// The formulations agree on a static, level base with the paper's balanced parameters, and
/// differ once the base moves or the CoGs are offset.
#[test]
fn formulations_agree_only_where_the_paper_is_right() {
    let mut r = common::rng(7);
    let consistent = Model::new(&Params::paper(), Formulation::Consistent).unwrap();
    let paper = Model::new(&Params::paper(), Formulation::Paper).unwrap();
    // The paper's T_e sign: compare with the pitch torque negated.
    let flip = |t: Vec2| Vec2::new(t.x, -t.y);
    for _ in 0..50 {
        let x = common::state(&mut r);
        let t = Vec2::new(common::uniform(&mut r, -0.3, 0.3), common::uniform(&mut r, -0.3, 0.3));
        let (a, _) = forward(&consistent, &x, &t, &BaseMotion::STATIC, &Vec2::zeros()).unwrap();
        let (b, _) = forward(&paper, &x, &flip(t), &BaseMotion::STATIC, &Vec2::zeros()).unwrap();
        assert!(
            (a - b).norm() < 1e-9 * (1.0 + a.norm()),
            "static level base: {a} vs {b}"
        );
    }
    let mut max_moving: f64 = 0.0;
    let mut max_offset: f64 = 0.0;
    for _ in 0..50 {
        let x = common::state(&mut r);
        let t = Vec2::new(common::uniform(&mut r, -0.3, 0.3), common::uniform(&mut r, -0.3, 0.3));
        let base = common::base(&mut r);
        let (a, _) = forward(&consistent, &x, &t, &base, &Vec2::zeros()).unwrap();
        let (b, _) = forward(&paper, &x, &flip(t), &base, &Vec2::zeros()).unwrap();
        max_moving = max_moving.max((a - b).norm());
        let p = common::perturbed_params(&mut r, 5e-3);
        let (a, _) = forward(
            &Model::new(&p, Formulation::Consistent).unwrap(),
            &x,
            &t,
            &BaseMotion::STATIC,
            &Vec2::zeros(),
        )
        .unwrap();
        let (b, _) = forward(
            &Model::new(&p, Formulation::Paper).unwrap(),
            &x,
            &flip(t),
            &BaseMotion::STATIC,
            &Vec2::zeros(),
        )
        .unwrap();
        max_offset = max_offset.max((a - b).norm());
    }
    println!(
        "max |qdd_consistent - qdd_paper|: moving base {max_moving:.3} rad/s^2, CoG offsets {max_offset:.3} rad/s^2"
    );
    assert!(max_moving > 1.0, "moving base: {max_moving}");
    assert!(max_offset > 1.0, "CoG offsets: {max_offset}");
}

/// Bad input is an error, never a panic or a NaN.
#[test]
fn non_finite_inputs_are_errors() {
    let model = Model::paper_default();
    let bad = State {
        psi: f64::NAN,
        ..State::default()
    };
    assert!(forward(&model, &bad, &Vec2::zeros(), &BaseMotion::STATIC, &Vec2::zeros()).is_err());
    assert!(forward(
        &model,
        &State::default(),
        &Vec2::new(f64::INFINITY, 0.0),
        &BaseMotion::STATIC,
        &Vec2::zeros()
    )
    .is_err());
    assert!(inverse(
        &model,
        &State::default(),
        &Vec2::new(0.0, f64::NAN),
        &BaseMotion::STATIC,
        &Vec2::zeros()
    )
    .is_err());
    let base = BaseMotion {
        omega: gimbal_gym::math::Vec3::new(0.0, f64::NAN, 0.0),
        ..BaseMotion::STATIC
    };
    assert!(forward(&model, &State::default(), &Vec2::zeros(), &base, &Vec2::zeros()).is_err());
    assert!(forward(
        &model,
        &State::default(),
        &Vec2::zeros(),
        &BaseMotion::STATIC,
        &Vec2::new(f64::NAN, 0.0)
    )
    .is_err());
}
