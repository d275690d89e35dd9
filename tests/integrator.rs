//! The integrator: convergence of the default physics step, and the motor current's dynamics.

mod common;

use gimbal_gym::math::{Vec2, Vec3};
use gimbal_gym::model::reduced::Reduced;
use gimbal_gym::plant::base_motion::ConstantAcceleration;
use gimbal_gym::plant::integrator::{CurrentModel, Motors, DEFAULT_PHYSICS_DT};
use gimbal_gym::plant::motor::t2v;
use gimbal_gym::plant::open_loop::{simulate, InputKind, OpenLoop, Trajectory};
use gimbal_gym::{BaseMotion, Formulation, Model, MotorParams, Params, State};

fn opts(dt: f64, physics_dt: f64, current_model: CurrentModel) -> OpenLoop {
    OpenLoop {
        dt,
        physics_dt,
        euler321: Vec3::zeros(),
        base: ConstantAcceleration::default(),
        friction: Vec2::zeros(),
        motors: Motors {
            params: [MotorParams::PAPER_YAW, MotorParams::PAPER_PITCH],
            current_model,
        },
        reactions: false,
    }
}

/// The open-loop run of `model` from `x0` and zero currents on the voltages `u`, held for `dt` s
/// each, with the physics step `physics_dt` and `current_model`.
fn voltage_run(
    model: &Model,
    x0: State,
    u: &[Vec2],
    dt: f64,
    physics_dt: f64,
    current_model: CurrentModel,
) -> Trajectory {
    simulate(
        model,
        x0,
        Vec2::zeros(),
        u,
        InputKind::Voltage,
        &opts(dt, physics_dt, current_model),
        || Ok(()),
    )
    .unwrap()
}

/// T2V voltages of the ideal-inverse torques of a sine (azimuth) / cosine (elevation) reference
/// of amplitude `amp` rad at `freq` Hz, sampled at `dt` for `duration` s; and the start state.
fn ideal_inverse_voltages(amp: f64, freq: f64, dt: f64, duration: f64) -> (State, Vec<Vec2>) {
    let ideal = Model::new(&Params::paper().ideal(), Formulation::Consistent).unwrap();
    let reference = |t: f64| common::sine_cosine_reference(amp, freq, t);
    let n = (duration / dt).round() as usize;
    let mut u = Vec::with_capacity(n);
    for k in 0..n {
        // ZOH of the mid-sample torque
        let (x, qdd) = reference((k as f64 + 0.5) * dt);
        let t = Reduced::new(&ideal, &x, &BaseMotion::STATIC, &Vec2::zeros())
            .unwrap()
            .torques(&qdd);
        u.push(Vec2::new(
            t2v(&MotorParams::PAPER_YAW, t.x, x.psi_dot),
            t2v(&MotorParams::PAPER_PITCH, t.y, x.theta_dot),
        ));
    }
    (reference(0.0).0, u)
}

fn max_errors(a: &[State], b: &[State]) -> (f64, f64) {
    let mut ang: f64 = 0.0;
    let mut rate: f64 = 0.0;
    for (x, y) in a.iter().zip(b) {
        ang = ang.max((x.psi - y.psi).abs()).max((x.theta - y.theta).abs());
        rate = rate
            .max((x.psi_dot - y.psi_dot).abs())
            .max((x.theta_dot - y.theta_dot).abs());
    }
    (ang, rate)
}

/// The default physics step against a 10x finer one (the figures in the integrator's docs).
#[test]
fn physics_step_convergence() {
    let model = Model::new(&Params::paper(), Formulation::Consistent).unwrap();
    let dt = 1e-3;
    println!("| reference | physics dt | max angle error (rad) | max rate error (rad/s) |");
    println!("|---|---|---|---|");
    for (amp, freq) in [(5f64.to_radians(), 1.0), (5f64.to_radians(), 5.0)] {
        let (x0, u) = ideal_inverse_voltages(amp, freq, dt, 1.0);
        let mut errors = Vec::new();
        for h in [1e-3, 5e-4, 2.5e-4] {
            let coarse = voltage_run(&model, x0, &u, dt, h, CurrentModel::Exact);
            let fine = voltage_run(&model, x0, &u, dt, h / 10.0, CurrentModel::Exact);
            let (ang, rate) = max_errors(&coarse.states, &fine.states);
            println!(
                "| {:.0}°@{freq} Hz | {:.2} ms | {ang:.2e} | {rate:.2e} |",
                amp.to_degrees(),
                h * 1e3
            );
            errors.push(ang);
        }
        // The default step is accurate to a tenth of a 16-bit encoder count (9.6e-5 rad)...
        assert!(
            errors[0] < 1e-5,
            "{}°@{freq} Hz: {:.3e} rad at 1 ms",
            amp.to_degrees(),
            errors[0]
        );
        // ...and the error falls at least quadratically as the step shrinks (measured: ~cubic).
        assert!(errors[1] < errors[0] / 4.0 && errors[2] < errors[1] / 4.0, "{errors:?}");
    }
    assert_eq!(DEFAULT_PHYSICS_DT, 1e-3);
}

/// The current's step response has time constant L/R (rotor nearly still over a few tau).
#[test]
fn current_step_response_time_constant() {
    let model = Model::paper_default();
    let h = 2e-6;
    for (axis, m) in [(0, MotorParams::PAPER_YAW), (1, MotorParams::PAPER_PITCH)] {
        let tau = m.l / m.r;
        let n = (5.0 * tau / h) as usize;
        let mut v = Vec2::zeros();
        v[axis] = 1.0;
        let u = vec![v; n];
        let traj = voltage_run(&model, State::default(), &u, h, h, CurrentModel::Exact);
        let i_final = 1.0 / m.r;
        let k63 = traj
            .currents
            .iter()
            .position(|i| i[axis] >= (1.0 - (-1f64).exp()) * i_final)
            .unwrap();
        let t63 = traj.t[k63];
        assert!(
            (t63 - tau).abs() < 0.01 * tau,
            "axis {axis}: t63 {t63:.3e} s vs L/R {tau:.3e} s"
        );
        // quasi-static current jumps at once
        let qs = voltage_run(&model, State::default(), &u[..2], h, h, CurrentModel::QuasiStatic);
        assert!((qs.currents[1][axis] - i_final).abs() < 1e-3 * i_final);
    }
}

/// With exact current handling, a large physics step still gives the right current.
#[test]
fn exact_current_is_stable_at_large_steps() {
    let model = Model::paper_default();
    let u = vec![Vec2::new(2.0, -1.0); 50];
    let traj = voltage_run(&model, State::default(), &u, 1e-3, 1e-3, CurrentModel::Exact);
    let fine = voltage_run(&model, State::default(), &u, 1e-3, 1e-5, CurrentModel::Exact);
    for (a, b) in traj.currents.iter().zip(&fine.currents) {
        assert!((a - b).norm() < 1e-4, "{a} vs {b}");
    }
}

/// A plant steps with its motors' exponentials computed once ([`Motors::tables`]); the step is
/// bit for bit the one that computes them every time.
#[test]
fn tabled_rk4_step_is_bitwise_the_plain_step() {
    use gimbal_gym::plant::integrator::{rk4_step, rk4_step_tabled, Drive, Stage};
    let model = Model::new(&Params::paper(), Formulation::Consistent).unwrap();
    for current_model in [CurrentModel::Exact, CurrentModel::QuasiStatic] {
        let motors = Motors {
            params: [MotorParams::PAPER_YAW, MotorParams::PAPER_PITCH],
            current_model,
        };
        for h in [1e-3, 2.5e-4, 3e-5] {
            let tables = motors.tables(h);
            let dynamics = |_t: f64, x: &State| {
                Ok(Stage::undisturbed(Reduced::new(
                    &model,
                    x,
                    &BaseMotion::STATIC,
                    &Vec2::zeros(),
                )?))
            };
            let (mut xa, mut ia) = (State::from_array([0.1, -0.4, 0.2, 1.3]), Vec2::new(0.5, -0.2));
            let (mut xb, mut ib) = (xa, ia);
            let drive = Drive::Voltage(Vec2::new(3.0, -1.5));
            for k in 0..50 {
                let t = k as f64 * h;
                let ra = rk4_step(&mut xa, &mut ia, &drive, &motors, t, h, dynamics).unwrap();
                let rb = rk4_step_tabled(&mut xb, &mut ib, &drive, &motors, t, &tables, dynamics).unwrap();
                assert_eq!(xa.to_array().map(f64::to_bits), xb.to_array().map(f64::to_bits));
                assert_eq!([ia.x.to_bits(), ia.y.to_bits()], [ib.x.to_bits(), ib.y.to_bits()]);
                assert_eq!(ra, rb);
            }
        }
    }
}
