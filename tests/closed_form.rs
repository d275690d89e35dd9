//! The closed-form reduced form of a static level base (src/model/closed_form.rs) against the
//! Newton–Euler reduced form, over random parameters (CoG offsets, full inertia tensors with
//! tilted principal axes, masses) and random states.

use gimbal_gym::model::closed_form::ClosedForm;
use gimbal_gym::model::inertia::perturb_inertia;
use gimbal_gym::model::reduced::Reduced;
use gimbal_gym::{BaseMotion, Formulation, Model, Params, State};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_params(r: &mut ChaCha8Rng) -> Params {
    let mut p = Params::paper();
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * r.random::<f64>();
    p.m_a *= u(0.5, 2.0);
    p.m_m *= u(0.5, 2.0);
    for v in [&mut p.r_Ga_a, &mut p.r_Gm_m, &mut p.r_m_a] {
        for x in v.iter_mut() {
            *x += u(-0.02, 0.02);
        }
    }
    p.J_a = perturb_inertia(
        &p.J_a,
        [u(0.5, 2.0), u(0.5, 2.0), u(0.5, 2.0)],
        [u(-0.5, 0.5), u(-0.5, 0.5), u(-0.5, 0.5)],
    );
    p.J_m = perturb_inertia(
        &p.J_m,
        [u(0.5, 2.0), u(0.5, 2.0), u(0.5, 2.0)],
        [u(-0.5, 0.5), u(-0.5, 0.5), u(-0.5, 0.5)],
    );
    p.g = u(1.0, 20.0);
    p
}

#[test]
fn closed_form_equals_the_newton_euler_reduced_form() {
    let mut r = ChaCha8Rng::seed_from_u64(7);
    let mut worst = (0.0f64, 0.0f64);
    for k in 0..400 {
        let p = if k == 0 { Params::paper() } else { random_params(&mut r) };
        let p = if k % 2 == 0 { p.ideal() } else { p };
        p.validate().unwrap();
        let model = Model::new(&p, Formulation::Consistent).unwrap();
        let cf = ClosedForm::new(&model).unwrap();
        for _ in 0..10 {
            let mut u = |a: f64| a * (2.0 * r.random::<f64>() - 1.0);
            let x = State {
                psi: u(4.0),
                psi_dot: u(30.0),
                theta: u(4.0),
                theta_dot: u(30.0),
            };
            let ne = Reduced::new(&model, &x, &BaseMotion::STATIC, &nalgebra::Vector2::zeros()).unwrap();
            let c = cf.reduced(&x).unwrap();
            let m_scale = ne.mass.abs().max();
            let h_scale =
                ne.bias.abs().max() + m_scale * (x.psi_dot.powi(2) + x.theta_dot.powi(2)) + p.m_m * p.g * 0.05;
            let dm = (c.mass - ne.mass).abs().max() / m_scale;
            let dh = (c.bias - ne.bias).abs().max() / h_scale;
            worst = (worst.0.max(dm), worst.1.max(dh));
            assert!(dm < 1e-13, "mass differs by {dm:e} (relative) at {x:?}");
            assert!(dh < 1e-13, "bias differs by {dh:e} (relative) at {x:?}");
            // and the torques for an acceleration
            let qdd = nalgebra::Vector2::new(u(500.0), u(500.0));
            let dt = (c.torques(&qdd) - ne.torques(&qdd)).abs().max();
            assert!(dt <= 1e-12 * (h_scale + m_scale * 500.0), "torques differ by {dt:e}");
        }
    }
    eprintln!("worst relative differences: mass {:.1e}, bias {:.1e}", worst.0, worst.1);
}

#[test]
fn closed_form_is_only_for_the_consistent_formulation() {
    let paper = Model::new(&Params::paper(), Formulation::Paper).unwrap();
    assert!(ClosedForm::new(&paper).is_none());
}

#[test]
fn closed_form_does_not_depend_on_yaw() {
    let model = Model::new(&Params::paper(), Formulation::Consistent).unwrap();
    let cf = ClosedForm::new(&model).unwrap();
    let x = |psi: f64| State {
        psi,
        psi_dot: 1.5,
        theta: 0.3,
        theta_dot: -2.0,
    };
    assert_eq!(cf.reduced(&x(0.0)).unwrap(), cf.reduced(&x(2.5)).unwrap());
}
