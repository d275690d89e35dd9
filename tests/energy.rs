//! Energy conservation of free, frictionless motion on a static base. The consistent formulation
//! must conserve kinetic + potential energy to about 1e-9 J over 2 s; the paper's formulation
//! (A1–A14 as printed) is recorded for comparison (ARCHITECTURE.md §3: it injects energy).

mod common;

use gimbal_gym::math::{Vec2, Vec3};
use gimbal_gym::model::energy::energy;
use gimbal_gym::model::reduced::Reduced;
use gimbal_gym::plant::integrator::{rk4_step, CurrentModel, Drive, Motors, Stage};
use gimbal_gym::{BaseMotion, Formulation, Model, MotorParams, Params, State};

/// Largest |E(t) - E(0)| over a free run of `duration` s with step `h`.
fn drift(model: &Model, x0: State, euler: Vec3, duration: f64, h: f64) -> f64 {
    let base = BaseMotion {
        euler321: euler,
        ..BaseMotion::STATIC
    };
    let motors = Motors {
        params: [MotorParams::PAPER_YAW, MotorParams::PAPER_PITCH],
        current_model: CurrentModel::Exact,
    };
    let e = |x: &State| {
        let (k, p) = energy(model, x, &euler);
        k + p
    };
    let e0 = e(&x0);
    let mut x = x0;
    let mut i = Vec2::zeros();
    let mut worst: f64 = 0.0;
    let steps = (duration / h).round() as usize;
    for k in 0..steps {
        rk4_step(
            &mut x,
            &mut i,
            &Drive::Torque(Vec2::zeros()),
            &motors,
            k as f64 * h,
            h,
            |_, xs| Ok(Stage::undisturbed(Reduced::new(model, xs, &base, &Vec2::zeros())?)),
        )
        .unwrap();
        worst = worst.max((e(&x) - e0).abs());
    }
    worst
}

#[test]
fn consistent_formulation_conserves_energy() {
    let mut r = common::rng(11);
    let x0 = State {
        psi: 0.3,
        psi_dot: 2.5,
        theta: -0.2,
        theta_dot: -3.0,
    };
    let level = Vec3::zeros();
    let tilted = Vec3::new(0.4, 0.35, -0.25);
    let perturbed = common::perturbed_params(&mut r, 5e-3);
    println!("| params | base | consistent drift (J) | paper drift (J) |");
    println!("|---|---|---|---|");
    let mut paper_worst: f64 = 0.0;
    for (pname, params) in [("paper", Params::paper()), ("perturbed", perturbed)] {
        for (bname, euler) in [("level", level), ("tilted", tilted)] {
            let consistent = drift(
                &Model::new(&params, Formulation::Consistent).unwrap(),
                x0,
                euler,
                2.0,
                2e-4,
            );
            let paper = drift(&Model::new(&params, Formulation::Paper).unwrap(), x0, euler, 2.0, 2e-4);
            println!("| {pname} | {bname} | {consistent:.2e} | {paper:.2e} |");
            assert!(
                consistent < 1e-9,
                "{pname}/{bname}: consistent formulation drifts {consistent:.3e} J in 2 s"
            );
            if pname == "perturbed" {
                paper_worst = paper_worst.max(paper);
            }
        }
    }
    // The test can tell a non-conservative model apart: the paper's does drift under offsets.
    assert!(paper_worst > 1e-4, "paper formulation drift {paper_worst:.3e} J");
}
