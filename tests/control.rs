//! Controllers against analytic expectations: the cascaded PID on a double integrator, the ESO's
//! convergence at its designed bandwidth, anti-windup, and the tuned defaults.

use gimbal_gym::control::adrc::AdrcConfig;
use gimbal_gym::control::adrc::Eso;
use gimbal_gym::control::pid::{Pid, PidConfig};
use gimbal_gym::control::tune::TuningProblem;
use gimbal_gym::control::{ControlInput, Controller, ControllerConfig};
use gimbal_gym::math::Vec2;
use gimbal_gym::plant::actuator::Actuation;
use gimbal_gym::plant::sensors::{Measurement, SensorConfig};
use gimbal_gym::plant::{Plant, PlantConfig};
use gimbal_gym::reference::RefSample;
use gimbal_gym::{Params, State};
use nalgebra::{Matrix3, Vector3};

/// The ideal plant: with the ideal inverse dynamics in the loop it is a double integrator per
/// axis, `q_dd = a_cmd`.
fn double_integrator_plant() -> Plant {
    let mut cfg = PlantConfig::nominal();
    cfg.params = Params::paper().ideal();
    cfg.actuator.actuation = Actuation::IdealTorque;
    cfg.actuator.current_limit = [1e6; 2];
    cfg.sensors = SensorConfig::ideal();
    Plant::new(cfg, [0; 32]).unwrap()
}

/// The sampled closed loop of the cascaded PID on a double integrator is the linear recursion
/// `z_{k+1} = A z_k + b r` with `z = [q, q_dot, I]`; the simulation follows it and its poles
/// (the eigenvalues of A) are stable.
#[test]
fn pid_on_double_integrator_matches_the_sampled_closed_loop() {
    let cfg = PidConfig {
        acc_limit: [1e6; 2],
        torque_limit: [1e3; 2],
        ..PidConfig::default()
    };
    let dt = cfg.dt;
    let g = cfg.azimuth;
    let mut pid = Pid::new(cfg).unwrap();
    let mut plant = double_integrator_plant();
    plant.reset(State::default()).unwrap();
    let step = 0.2f64.to_radians();
    // a_k = kv (kp (r - q) - q_dot) + ki I ; I_{k+1} = I_k + (kp (r - q) - q_dot) dt
    let (kp, kv, ki) = (g.kp, g.kv, g.ki);
    let a_row = Vector3::new(-kv * kp, -kv, ki);
    let a = Matrix3::new(1.0, dt, 0.0, 0.0, 1.0, 0.0, -kp * dt, -dt, 1.0)
        + Vector3::new(0.5 * dt * dt, dt, 0.0) * a_row.transpose();
    let b = Vector3::new(0.5 * dt * dt * kv * kp, dt * kv * kp, kp * dt);
    let poles = a.complex_eigenvalues();
    assert!(poles.iter().all(|p| p.norm() < 1.0), "unstable poles {poles:?}");
    let mut z = Vector3::zeros();
    let mut overshoot: f64 = 0.0;
    for k in 0..1500 {
        let m = *plant.signals();
        let r = [
            RefSample {
                pos: step,
                vel: 0.0,
                acc: 0.0,
            },
            RefSample::default(),
        ];
        let u = pid
            .step(&ControlInput {
                t: k as f64 * dt,
                reference: r,
                measured: &m.measured,
            })
            .unwrap();
        let x = plant.step(&u).unwrap().state;
        z = a * z + b * step;
        assert!(
            (x.psi - z[0]).abs() < 1e-6 * step + 1e-9,
            "step {k}: simulated {} vs analytic {}",
            x.psi,
            z[0]
        );
        overshoot = overshoot.max(x.psi - step);
    }
    assert!((z[0] - step).abs() < 1e-3 * step, "steady-state error {}", z[0] - step);
    println!(
        "PID closed-loop poles {:?}, overshoot {:.1}%",
        poles.iter().map(|p| format!("{:.4}", p.norm())).collect::<Vec<_>>(),
        100.0 * overshoot / step
    );
}

/// The ESO's estimate of a constant disturbance converges like its triple pole at `-wo`:
/// `e3(t) = d (1 + wo t + (wo t)^2 / 2) exp(-wo t)`.
#[test]
fn eso_estimates_a_constant_disturbance_at_its_bandwidth() {
    let (wo, dt, d) = (50.0, 1e-4, 3.0);
    let mut eso = Eso::new(wo, 1.0, dt);
    eso.reset(0.0, 0.0);
    for k in 1..=2000 {
        let t = k as f64 * dt;
        eso.update(0.0, 0.5 * d * (t - dt) * (t - dt)); // y of y_dd = d sampled at the period start
        let expected = d * (1.0 + wo * t + 0.5 * (wo * t).powi(2)) * (-wo * t).exp();
        assert!(
            ((d - eso.z[2]) - expected).abs() < 0.03 * d,
            "t {t}: error {} vs {}",
            d - eso.z[2],
            expected
        );
    }
    // a sampled (staircase) measurement leaves a bias of order wo dt
    assert!((eso.z[2] - d).abs() < 1e-2 * d, "final estimate {} vs {d}", eso.z[2]);
}

/// Anti-windup: with the torque limited for a long time the integrator stays bounded.
#[test]
fn anti_windup_bounds_the_integrator() {
    let cfg = PidConfig {
        torque_limit: [0.01, 0.01],
        ..PidConfig::default()
    };
    let mut pid = Pid::new(cfg.clone()).unwrap();
    let m = Measurement::default();
    let r = [
        RefSample {
            pos: 0.5,
            vel: 0.0,
            acc: 0.0,
        },
        RefSample {
            pos: -0.5,
            vel: 0.0,
            acc: 0.0,
        },
    ];
    for k in 0..2000 {
        let u = pid
            .step(&ControlInput {
                t: k as f64 * 1e-3,
                reference: r,
                measured: &m,
            })
            .unwrap();
        assert!(u.x.abs() <= 0.01 && u.y.abs() <= 0.01);
    }
    // without anti-windup the integral would be kp * 0.5 * 2 s
    let unbounded = cfg.azimuth.kp * 0.5 * 2.0;
    assert!(
        pid.integral()[0].abs() < 1e-9 * unbounded && pid.integral()[1].abs() < 1e-9 * unbounded,
        "{:?}",
        pid.integral()
    );
    // unsaturated, it integrates
    let mut free = Pid::new(PidConfig::default()).unwrap();
    let small = [
        RefSample {
            pos: 1e-4,
            vel: 0.0,
            acc: 0.0,
        },
        RefSample::default(),
    ];
    for _ in 0..10 {
        free.step(&ControlInput {
            t: 0.0,
            reference: small,
            measured: &m,
        })
        .unwrap();
    }
    assert!(free.integral()[0] > 0.0);
    let _ = Vec2::zeros();
}

/// The shipped defaults are a local minimum of the tuning cost (each gain 10% up or down costs
/// more), i.e. they are what `gimbal-gym tune` finds.
#[test]
fn tuned_defaults_are_a_local_optimum() {
    let problem = TuningProblem::default();
    let pid = PidConfig::default();
    let base = problem.cost(&ControllerConfig::Pid(pid.clone()));
    for i in 0..6 {
        for f in [0.9, 1.1] {
            let mut c = pid.clone();
            let g = if i < 3 { &mut c.azimuth } else { &mut c.elevation };
            match i % 3 {
                0 => g.kp *= f,
                1 => g.kv *= f,
                _ => g.ki *= f,
            }
            let j = problem.cost(&ControllerConfig::Pid(c));
            assert!(j >= base - 1e-6 * base, "PID gain {i} x{f}: cost {j} < default {base}");
        }
    }
    let adrc = AdrcConfig::default();
    let base = problem.cost(&ControllerConfig::Adrc(adrc.clone()));
    for i in 0..4 {
        for f in [0.9, 1.1] {
            let mut c = adrc.clone();
            let a = if i < 2 { &mut c.azimuth } else { &mut c.elevation };
            if i % 2 == 0 {
                a.wc *= f
            } else {
                a.wo *= f
            }
            let j = problem.cost(&ControllerConfig::Adrc(c));
            assert!(
                j >= base - 1e-6 * base,
                "ADRC bandwidth {i} x{f}: cost {j} < default {base}"
            );
        }
    }
}

/// Run `c` on the double integrator along a ramp `r = v t` on the azimuth, starting on it, and
/// return the tracking errors `r - q` (rad) of every step.
fn ramp_errors(c: &mut dyn Controller, v: f64, steps: usize) -> Vec<f64> {
    let dt = 1e-3;
    let mut plant = double_integrator_plant();
    plant
        .reset(State {
            psi_dot: v,
            ..State::default()
        })
        .unwrap();
    c.reset();
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * dt;
        let m = *plant.signals();
        let r = [
            RefSample {
                pos: v * t,
                vel: v,
                acc: 0.0,
            },
            RefSample::default(),
        ];
        let u = c
            .step(&ControlInput {
                t,
                reference: r,
                measured: &m.measured,
            })
            .unwrap();
        let x = plant.step(&u).unwrap().state;
        out.push(v * (t + dt) - x.psi);
    }
    out
}

/// Reference feedforward, PID: with `r_dot` fed forward a ramp that starts on the gimbal is
/// tracked with no error at all; without it the cascade (a type-1 position loop around a rate
/// loop with an integrator) follows the ramp with the velocity error `v / kp`.
#[test]
fn pid_feedforward_switch_ramp_error() {
    let v = 0.2;
    let base = PidConfig {
        acc_limit: [1e6; 2],
        torque_limit: [1e3; 2],
        ..PidConfig::default()
    };
    let with = ramp_errors(&mut Pid::new(base.clone()).unwrap(), v, 3000);
    assert!(
        with.iter().all(|e| e.abs() < 1e-12),
        "feedforward: max error {:e}",
        with.iter().fold(0.0f64, |m, e| m.max(e.abs()))
    );
    let cfg = PidConfig {
        feedforward: false,
        ..base
    };
    let kp = cfg.azimuth.kp;
    let without = ramp_errors(&mut Pid::new(cfg).unwrap(), v, 3000);
    let e_ss = *without.last().unwrap();
    assert!(
        (e_ss - v / kp).abs() < 1e-3 * v / kp,
        "steady ramp error {e_ss} vs v / kp = {}",
        v / kp
    );
}

/// Reference feedforward, ADRC: on the double integrator the full law follows a ramp with only
/// the small error of the ESO's sampled (staircase) measurement; the setpoint law
/// `u = wc^2 (r - z1) - 2 wc z2` settles at the ramp error `2 v / wc` (its acceleration is zero
/// once `wc^2 e = 2 wc v`), up to the same sampling error.
#[test]
fn adrc_setpoint_law_ramp_error() {
    let v = 0.2;
    let base = AdrcConfig {
        acc_limit: [1e6; 2],
        torque_limit: [1e3; 2],
        ..AdrcConfig::default()
    };
    let with = ramp_errors(ControllerConfig::Adrc(base.clone()).build().unwrap().as_mut(), v, 3000);
    let cfg = AdrcConfig {
        feedforward: false,
        ..base
    };
    let wc = cfg.azimuth.wc;
    let without = ramp_errors(ControllerConfig::Adrc(cfg).build().unwrap().as_mut(), v, 3000);
    let (e_ff, e_sp) = (*with.last().unwrap(), *without.last().unwrap());
    println!(
        "ramp errors: feedforward {e_ff:e}, setpoint law {e_sp:e}, 2 v / wc = {:e}",
        2.0 * v / wc
    );
    // the sampling error is the same in both (the loop is linear): it cancels in the difference
    assert!(e_ff.abs() < 0.2 * 2.0 * v / wc, "feedforward: steady ramp error {e_ff}");
    assert!(
        ((e_sp - e_ff) - 2.0 * v / wc).abs() < 1e-9 * 2.0 * v / wc,
        "setpoint law: {e_sp} - {e_ff} vs 2 v / wc = {}",
        2.0 * v / wc
    );
}

/// The paper regime's PID preset is the protocol's central member (docs/PROTOCOL.md): it meets
/// every admissibility target within its tolerance, and the shipped calibration block says the
/// same of it; the tuned PID misses the bandwidth targets by far (it keeps the whole 1° chirp at
/// 5 Hz). Fig. 16 is reported, not met: on this plant the loop that keeps 73% at 5 Hz reaches
/// more than 5° at 1 Hz (the calibration records `fig16_compatible: false`).
#[test]
fn paper_regime_pid_meets_the_protocol_targets() {
    use gimbal_gym::control::calibrate::{calibration, shipped_calibration, ElevationWaveform};
    use gimbal_gym::control::regime::{preset, Regime};
    let problem = TuningProblem::default();
    let pid = |r| match preset("pid", r).unwrap() {
        ControllerConfig::Pid(p) => p,
        other => panic!("{other:?}"),
    };
    let shipped = shipped_calibration().unwrap();
    let fig16_compatible = shipped["fig16_compatible"].as_bool().unwrap();
    let (targets, measured) = calibration(&problem, &pid(Regime::Paper), ElevationWaveform::Cosine).unwrap();
    assert_eq!(targets.len(), 5);
    for t in &targets {
        println!(
            "{}: paper {} ours {:?} (tolerance {})",
            t.id, t.paper, t.ours, t.tolerance
        );
        if t.id != "fig16_pid" || fig16_compatible {
            assert!(
                t.met,
                "{}: ours {:?} vs the paper's {} +- {}",
                t.id, t.ours, t.paper, t.tolerance
            );
        }
    }
    // the shipped block's central member is this preset, measured the same way (bitwise)
    let central = &shipped["members"][0];
    assert_eq!(central["name"], "central");
    assert_eq!(central["measured"], serde_json::to_value(&measured).unwrap());
    let (tuned, _) = calibration(&problem, &pid(Regime::Tuned), ElevationWaveform::Cosine).unwrap();
    let by_id = |id: &str| tuned.iter().find(|r| r.id == id).unwrap();
    assert!(
        !by_id("fig17a_gain").met && !by_id("fig17b_pid").met,
        "tuned: {tuned:?}"
    );
    assert!(by_id("fig17a_gain").ours.unwrap() > 0.95);
}
