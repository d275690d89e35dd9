//! Throughput of the dynamics kernels (not a timed test): ns per call of the 12x12 forward and
//! inverse solves (with reactions), the reduced 2x2 forward, and one RK4 physics step.
//! Run: `cargo bench --bench dynamics`.

use std::hint::black_box;
use std::time::Instant;

use gimbal_gym::math::{Vec2, Vec3};
use gimbal_gym::model::newton_euler::System;
use gimbal_gym::model::reduced::Reduced;
use gimbal_gym::plant::integrator::{rk4_step, CurrentModel, Drive, Motors, Stage};
use gimbal_gym::{BaseMotion, Formulation, Model, MotorParams, Params, State};

fn time<F: FnMut(usize) -> f64>(name: &str, n: usize, mut f: F) -> f64 {
    // warm up, then the best of 5 repetitions
    let mut sink = 0.0;
    for k in 0..n / 10 {
        sink += f(k);
    }
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t0 = Instant::now();
        for k in 0..n {
            sink += f(k);
        }
        best = best.min(t0.elapsed().as_secs_f64() / n as f64);
    }
    black_box(sink);
    println!("{name:<40} {:>9.1} ns/call", best * 1e9);
    best
}

fn main() {
    let model = Model::new(&Params::paper(), Formulation::Consistent).unwrap();
    let base = BaseMotion {
        euler321: Vec3::new(0.1, 0.2, -0.1),
        omega: Vec3::new(0.3, -0.2, 0.1),
        ..BaseMotion::STATIC
    };
    let states: Vec<State> = (0..1024)
        .map(|k| {
            let s = k as f64 * 0.01;
            State {
                psi: s.sin(),
                psi_dot: 2.0 * s.cos(),
                theta: 0.3 * s.sin(),
                theta_dot: -s.cos(),
            }
        })
        .collect();
    let fr = Vec2::new(0.01, -0.02);
    let tq = Vec2::new(0.05, 0.02);
    let n = 200_000;
    let full = time("forward, 12x12 LU with reactions", n, |k| {
        let sys = System::new(&model, &states[k & 1023], &base, &fr);
        sys.forward(&tq).unwrap().0.x
    });
    time("inverse, 12x12 LU with reactions", n, |k| {
        let sys = System::new(&model, &states[k & 1023], &base, &fr);
        sys.inverse(&tq).unwrap().0.x
    });
    let red = time("forward, reduced 2x2", n, |k| {
        Reduced::new(&model, &states[k & 1023], &base, &fr)
            .unwrap()
            .accelerations(&tq)
            .unwrap()
            .x
    });
    let motors = Motors {
        params: [MotorParams::PAPER_YAW, MotorParams::PAPER_PITCH],
        current_model: CurrentModel::Exact,
    };
    time("RK4 step (voltage drive, exact current)", n / 4, |k| {
        let mut x = states[k & 1023];
        let mut i = Vec2::new(0.1, 0.1);
        rk4_step(
            &mut x,
            &mut i,
            &Drive::Voltage(Vec2::new(1.0, 0.5)),
            &motors,
            0.0,
            1e-3,
            |_, xs| Ok(Stage::undisturbed(Reduced::new(&model, xs, &base, &fr)?)),
        )
        .unwrap();
        x.psi
    });
    println!("reduced / 12x12 forward speed-up: {:.1}x", full / red);
}
