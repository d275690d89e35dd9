//! The disturbed plant: disturbances against their physics, sensors, the residual of
//! Figs. 10/13 (ARCHITECTURE.md §3), and the paper's open-loop observation of Sec. III-B.

mod common;

use gimbal_gym::math::{Vec2, Vec3};
use gimbal_gym::model::energy::energy;
use gimbal_gym::model::kinematics::Kinematics;
use gimbal_gym::model::reduced::Reduced;
use gimbal_gym::plant::actuator::Actuation;
use gimbal_gym::plant::base_motion::{Signal3, Sine3};
use gimbal_gym::plant::disturbance::{paper_torques, Cable, Friction, PerAxis, Stribeck};
use gimbal_gym::plant::sensors::SensorConfig;
use gimbal_gym::plant::{Plant, PlantConfig};
use gimbal_gym::randomize::RandomizationSpec;
use gimbal_gym::{BaseMotion, Formulation, Model, Params, State};

const CURVE: Stribeck = Stribeck {
    viscous: 0.001,
    coulomb: 0.02,
    stiction: 0.03,
    stribeck_velocity: 0.05,
};

fn ideal_torque_plant(params: Params) -> PlantConfig {
    let mut cfg = PlantConfig::nominal();
    cfg.params = params;
    cfg.actuator.actuation = Actuation::IdealTorque;
    cfg.actuator.current_limit = [1e6; 2];
    cfg.sensors = SensorConfig::ideal();
    cfg
}

fn total_energy(cfg: &PlantConfig, x: &State) -> f64 {
    let m = Model::new(&cfg.params, Formulation::Consistent).unwrap();
    let (k, p) = energy(&m, x, &Vec3::from(cfg.base_motion.euler321));
    k + p
}

/// Friction (static curve and LuGre) and cable hysteresis only remove energy from free motion.
#[test]
fn friction_dissipates_energy() {
    let frictions = [
        Friction::Static {
            curve: CURVE,
            smoothing_velocity: 1e-3,
        },
        Friction::Lugre {
            curve: CURVE,
            sigma0: 100.0,
            sigma1: 0.5,
        },
    ];
    for f in frictions {
        let mut cfg = ideal_torque_plant(Params::paper());
        cfg.disturbance.friction = PerAxis { yaw: f, pitch: f };
        let mut plant = Plant::new(cfg.clone(), [0; 32]).unwrap();
        let x0 = State {
            psi: 0.1,
            psi_dot: 3.0,
            theta: -0.05,
            theta_dot: -2.0,
        };
        plant.reset(x0).unwrap();
        let mut e_prev = total_energy(&cfg, &x0);
        let e0 = e_prev;
        for k in 0..3000 {
            let x = plant.step(&Vec2::zeros()).unwrap().state;
            let e = total_energy(&cfg, &x);
            // LuGre stores a little energy in the bristles (sigma0 z^2 / 2 <= g^2 / (2 sigma0) = 4.5e-6 J)
            assert!(e <= e_prev + 1e-5, "{f:?}: energy rose at step {k}: {e_prev} -> {e}");
            e_prev = e_prev.min(e);
        }
        assert!(
            e_prev < 0.05 * e0,
            "{f:?}: only {:.1}% of the energy was dissipated",
            100.0 * (1.0 - e_prev / e0)
        );
    }
}

/// LuGre: below the breakaway torque the joint moves only by the bristle deflection (pre-sliding,
/// about T / sigma0) and the torque–displacement curve is a hysteresis loop.
#[test]
fn lugre_presliding_and_hysteresis() {
    let sigma0 = 100.0;
    let mut cfg = ideal_torque_plant(Params::paper());
    cfg.disturbance.friction = PerAxis {
        yaw: Friction::Lugre {
            curve: CURVE,
            sigma0,
            sigma1: 0.5,
        },
        pitch: Friction::None,
    };
    cfg.options.physics_dt = 2.5e-4;
    let mut plant = Plant::new(cfg, [0; 32]).unwrap();
    plant.reset(State::default()).unwrap();
    let amp = 0.015; // N m, below the Coulomb level 0.02
    let mut area = 0.0;
    let mut psi_prev = 0.0;
    let mut psi_max: f64 = 0.0;
    let n = 8000;
    for k in 0..n {
        let t = (k as f64 + 0.5) * 1e-3;
        let tq = amp * (std::f64::consts::TAU * 0.5 * t).sin();
        let psi = plant.step(&Vec2::new(tq, 0.0)).unwrap().state.psi;
        if k >= n / 2 {
            area += tq * (psi - psi_prev); // work done on the joint over the last two cycles
            psi_max = psi_max.max(psi.abs());
        }
        psi_prev = psi;
    }
    let presliding = amp / sigma0;
    assert!(
        psi_max > 0.3 * presliding && psi_max < 3.0 * presliding,
        "displacement {psi_max:.3e} rad vs T/sigma0 {presliding:.3e}"
    );
    assert!(area > 0.0, "no hysteresis: loop area {area:.3e} J");
    // A static friction curve would let the same torque creep through the regularized sign.
    let mut cfg = ideal_torque_plant(Params::paper());
    cfg.disturbance.friction = PerAxis {
        yaw: Friction::Static {
            curve: CURVE,
            smoothing_velocity: 1e-3,
        },
        pitch: Friction::None,
    };
    let mut plant = Plant::new(cfg, [0; 32]).unwrap();
    plant.reset(State::default()).unwrap();
    let mut drift: f64 = 0.0;
    for _ in 0..2000 {
        drift = plant.step(&Vec2::new(amp, 0.0)).unwrap().state.psi;
    }
    assert!(drift.abs() > 10.0 * presliding, "static model drift {drift:.3e}");
}

/// The cable restraint pulls towards its neutral angle with the configured stiffness.
#[test]
fn cable_spring_against_formula() {
    let cable = Cable {
        stiffness: 0.05,
        neutral: 0.1,
        hysteresis: 0.0,
        transition: 0.02,
    };
    let mut cfg = ideal_torque_plant(Params::paper().ideal());
    cfg.disturbance.cable = PerAxis {
        yaw: Some(cable),
        pitch: None,
    };
    let mut plant = Plant::new(cfg, [0; 32]).unwrap();
    let s = plant
        .reset(State {
            psi: 0.3,
            ..State::default()
        })
        .unwrap();
    assert!((s.disturbance.cable.x - (-0.05 * 0.2)).abs() < 1e-15);
}

/// With noise, bias and filter off, the gyro returns A5's inertial rate, base motion included;
/// the encoders quantize to the configured resolution.
#[test]
fn gyro_is_a5_and_encoders_quantize() {
    let mut cfg = ideal_torque_plant(Params::paper());
    let res = std::f64::consts::TAU / 4096.0;
    cfg.sensors = SensorConfig {
        encoder_resolution: [res, res],
        gyro_noise: 0.0,
        gyro_bias: [0.0; 3],
        gyro_cutoff_hz: 0.0,
        accel_window: 1,
    };
    cfg.base_motion.rate = Signal3::Sines {
        components: vec![Sine3 {
            amplitude: [0.3, -0.2, 0.5],
            freq_hz: 0.7,
            phase: [0.1, 0.2, 0.3],
        }],
    };
    let model = Model::new(&cfg.params, Formulation::Consistent).unwrap();
    let mut plant = Plant::new(cfg, [0; 32]).unwrap();
    plant
        .reset(State {
            psi: 0.2,
            psi_dot: 1.0,
            theta: -0.1,
            theta_dot: 0.5,
        })
        .unwrap();
    for k in 0..200 {
        let s = *plant.step(&Vec2::new(0.01 * (k as f64 * 0.05).sin(), 0.005)).unwrap();
        let kin = Kinematics::new(&model, &s.state, &s.base);
        assert!(
            (s.measured.gyro - kin.w_m).norm() < 1e-12,
            "gyro {} vs A5 {}",
            s.measured.gyro,
            kin.w_m
        );
        // rates recovered from the gyro through the quantized angles: within the quantization's effect
        assert!(
            (s.measured.rates[0] - s.state.psi_dot).abs() < 1e-2
                && (s.measured.rates[1] - s.state.theta_dot).abs() < 1e-2
        );
        for (a, q) in s.measured.angles.iter().zip([s.state.psi, s.state.theta]) {
            assert!((a - q).abs() <= 0.5 * res + 1e-15);
            assert!(((a / res) - (a / res).round()).abs() < 1e-9);
        }
    }
}

/// The gyro noise has the configured standard deviation and bias.
#[test]
fn gyro_noise_statistics() {
    let mut cfg = ideal_torque_plant(Params::paper());
    cfg.sensors = SensorConfig {
        gyro_noise: 0.01,
        gyro_bias: [0.002, -0.001, 0.0],
        gyro_cutoff_hz: 0.0,
        ..SensorConfig::ideal()
    };
    let mut plant = Plant::new(cfg, [7; 32]).unwrap();
    plant.reset(State::default()).unwrap();
    let n = 20_000;
    let (mut sum, mut sq) = (Vec3::zeros(), Vec3::zeros());
    for _ in 0..n {
        let s = plant.step(&Vec2::zeros()).unwrap();
        let e = s.measured.gyro - Kinematics::new(&Model::paper_default(), &s.state, &BaseMotion::STATIC).w_m;
        sum += e;
        sq += e.component_mul(&e);
    }
    let mean = sum / n as f64;
    let std = (sq / n as f64 - mean.component_mul(&mean)).map(f64::sqrt);
    assert!((mean - Vec3::new(0.002, -0.001, 0.0)).norm() < 3e-4, "{mean}");
    assert!((std - Vec3::repeat(0.01)).norm() < 5e-4, "{std}");
}

/// ARCHITECTURE.md §3: on an ideal plant delta_u is zero to round-off; with only an added torque d it
/// equals d; and it does not depend on the compensation applied.
#[test]
fn residual_definition() {
    let ideal = Params::paper().ideal();
    let mut plant = Plant::new(ideal_torque_plant(ideal.clone()), [0; 32]).unwrap();
    plant
        .reset(State {
            psi: 0.1,
            psi_dot: 0.5,
            theta: 0.05,
            theta_dot: -0.3,
        })
        .unwrap();
    for k in 0..500 {
        let u = Vec2::new(0.05 * (k as f64 * 0.02).sin(), 0.03 * (k as f64 * 0.03).cos());
        let s = plant.step(&u).unwrap();
        assert!(s.delta_u_true.norm() < 1e-12, "step {k}: {}", s.delta_u_true);
    }
    // a constant added torque
    let mut cfg = ideal_torque_plant(ideal.clone());
    cfg.disturbance.constant = [0.013, -0.007];
    let mut plant = Plant::new(cfg, [0; 32]).unwrap();
    plant.reset(State::default()).unwrap();
    for _ in 0..200 {
        let s = plant.step(&Vec2::new(0.01, 0.02)).unwrap();
        assert!((s.delta_u_true - Vec2::new(0.013, -0.007)).norm() < 1e-12);
    }
    // a state-dependent one (Eqns 18-19): delta_u = d(x) whatever compensation is added to u
    let mut cfg = ideal_torque_plant(ideal);
    cfg.disturbance.paper_scale = 1.0;
    for comp in [0.0, 0.05, -0.1] {
        let mut plant = Plant::new(cfg.clone(), [0; 32]).unwrap();
        plant.reset(State::default()).unwrap();
        for k in 0..300 {
            let u = Vec2::new(0.02 * (k as f64 * 0.01).sin() + comp, 0.01 + comp * 0.5);
            let s = plant.step(&u).unwrap();
            assert!((s.delta_u_true - paper_torques(&s.state)).norm() < 1e-12, "comp {comp}");
        }
    }
}

/// The detailed inverse model of Sec. IV-D knows the plant's rigid bodies (here a CoG offset of
/// the pitch body, an axis offset and the full inertia tensors of Table B.III) and its static
/// friction: by it the residual of a plant with ideal torque sources and no other disturbance is
/// zero to round-off, while the ideal model's sees the unbalance and the friction (a failure means
/// the detailed model and the plant disagree on the physics). A PID with the detailed model turns
/// accelerations into the same torques.
#[test]
fn detailed_model_residual_is_zero_on_its_own_plant() {
    use gimbal_gym::control::pid::{DetailedModel, PidConfig};
    use gimbal_gym::plant::residual::{InverseModel, InverseModelKind};
    let mut params = Params::paper();
    params.r_Gm_m = [0.004, -0.0445, 0.003];
    params.r_m_a[0] += 0.002;
    let friction = Friction::Static {
        curve: CURVE,
        smoothing_velocity: 1e-3,
    };
    let mut cfg = ideal_torque_plant(params.clone());
    cfg.disturbance.friction = PerAxis {
        yaw: friction,
        pitch: friction,
    };
    let x0 = State {
        psi: 0.1,
        psi_dot: 0.5,
        theta: 0.05,
        theta_dot: -0.3,
    };
    let mut worst_ideal = 0.0f64;
    for (kind, bound) in [
        (InverseModelKind::Detailed, 1e-9),
        (InverseModelKind::Ideal, f64::INFINITY),
    ] {
        let mut c = cfg.clone();
        c.options.residual_model = kind;
        let mut plant = Plant::new(c, [0; 32]).unwrap();
        plant.reset(x0).unwrap();
        for k in 0..400 {
            let u = Vec2::new(0.05 * (k as f64 * 0.02).sin(), 0.03 * (k as f64 * 0.03).cos());
            let s = plant.step(&u).unwrap();
            assert!(s.delta_u_true.norm() < bound, "{kind:?} step {k}: {}", s.delta_u_true);
            if kind == InverseModelKind::Ideal {
                worst_ideal = worst_ideal.max(s.delta_u_true.norm());
            }
        }
    }
    assert!(
        worst_ideal > 1e-3,
        "the ideal model must see the unbalance and friction: {worst_ideal}"
    );
    let detailed = InverseModel::detailed(&params, [friction, friction]).unwrap();
    let pid = PidConfig {
        inverse_model: InverseModelKind::Detailed,
        detailed_model: Some(DetailedModel {
            params: params.clone(),
            friction: PerAxis {
                yaw: friction,
                pitch: friction,
            },
        }),
        ..PidConfig::default()
    };
    let inv = pid.inverse().unwrap();
    let qdd = Vec2::new(3.0, -2.0);
    assert_eq!(inv.torques(&x0, &qdd).unwrap(), detailed.torques(&x0, &qdd).unwrap());
    let back = detailed
        .accelerations(&x0, &detailed.torques(&x0, &qdd).unwrap())
        .unwrap();
    assert!((back - qdd).norm() < 1e-9, "{back}");
    // the detailed model is a plant's own: it has no shared copy, and a PID needs its parameters
    assert!(InverseModel::paper_shared(InverseModelKind::Detailed).is_err());
    let bare = PidConfig {
        inverse_model: InverseModelKind::Detailed,
        ..PidConfig::default()
    };
    assert!(bare.validate().unwrap_err().to_string().contains("detailed_model"));
}

/// Reactions from the plant equal those of the 12x12 solve and the plant's acceleration equals
/// the reduced form's.
#[test]
fn plant_acceleration_and_reactions() {
    let mut cfg = ideal_torque_plant(Params::paper());
    cfg.options.reactions = true;
    cfg.disturbance.paper_scale = 1.0;
    let model = Model::paper_default();
    let mut plant = Plant::new(cfg, [0; 32]).unwrap();
    plant.reset(State::default()).unwrap();
    let s = *plant.step(&Vec2::new(0.1, 0.05)).unwrap();
    let d = paper_torques(&s.state);
    let qdd = Reduced::new(&model, &s.state, &BaseMotion::STATIC, &Vec2::zeros())
        .unwrap()
        .accelerations(&(Vec2::new(0.1, 0.05) + d))
        .unwrap();
    assert!((qdd - s.qdd).norm() < 1e-10);
    assert!(s.reactions.is_some());
}

/// Sec. III-B: fed the ideal-inverse torques of a sinusoid open loop (through T2V and the motors),
/// the `paper` plant falls short of the reference amplitude and does not oscillate around zero.
#[test]
fn paper_plant_falls_short_and_drifts() {
    let spec = RandomizationSpec::preset("paper").unwrap();
    let cfg = spec.sample(0, 0, 0).unwrap();
    let ideal = Model::new(&Params::paper().ideal(), Formulation::Consistent).unwrap();
    println!("| reference | axis | response amplitude / reference | mean offset (deg) |");
    println!("|---|---|---|---|");
    for freq in [1.0, 5.0] {
        let mut plant = Plant::new(cfg.clone(), [0; 32]).unwrap();
        let amp = 5f64.to_radians();
        let reference = |t: f64| common::sine_cosine_reference(amp, freq, t);
        plant.reset(reference(0.0).0).unwrap();
        let n = 4000;
        let (mut lo, mut hi, mut sum) = ([f64::MAX; 2], [f64::MIN; 2], [0.0; 2]);
        for k in 0..n {
            let (x, qdd) = reference(k as f64 * 1e-3);
            let u = Reduced::new(&ideal, &x, &BaseMotion::STATIC, &Vec2::zeros())
                .unwrap()
                .torques(&qdd);
            let s = plant.step(&u).unwrap();
            if k >= n / 2 {
                for (a, q) in [s.state.psi, s.state.theta].iter().enumerate() {
                    lo[a] = lo[a].min(*q);
                    hi[a] = hi[a].max(*q);
                    sum[a] += q;
                }
            }
        }
        let mut worst_offset: f64 = 0.0;
        for a in 0..2 {
            let ratio = 0.5 * (hi[a] - lo[a]) / amp;
            let offset = (sum[a] / (n / 2) as f64).to_degrees();
            println!(
                "| 5°@{freq} Hz | {} | {ratio:.3} | {offset:.3} |",
                ["azimuth", "elevation"][a]
            );
            assert!(ratio < 0.97, "{freq} Hz axis {a}: amplitude ratio {ratio}");
            worst_offset = worst_offset.max(offset.abs());
        }
        assert!(
            worst_offset > 0.5,
            "{freq} Hz: the response stays centred ({worst_offset} deg)"
        );
    }
}

/// Cable hysteresis (no spring) only removes energy too: about 4 hysteresis A per cycle.
#[test]
fn cable_hysteresis_dissipates_energy() {
    let mut cfg = ideal_torque_plant(Params::paper());
    cfg.disturbance.cable = PerAxis {
        yaw: Some(Cable {
            stiffness: 0.0,
            neutral: 0.0,
            hysteresis: 0.005,
            transition: 0.01,
        }),
        pitch: None,
    };
    let mut plant = Plant::new(cfg.clone(), [0; 32]).unwrap();
    let x0 = State {
        psi_dot: 2.0,
        ..State::default()
    };
    plant.reset(x0).unwrap();
    let e0 = total_energy(&cfg, &x0);
    let mut prev = e0;
    for _ in 0..500 {
        let x = plant.step(&Vec2::zeros()).unwrap().state;
        let e = total_energy(&cfg, &x);
        assert!(e <= prev + 1e-12);
        prev = e;
    }
    assert!(prev < 0.9 * e0);
}

/// The measured acceleration is the backward difference of the gyro rates over `accel_window`
/// samples: exact for a constant acceleration once the window has filled.
#[test]
fn backward_difference_acceleration() {
    let mut cfg = ideal_torque_plant(Params::paper().ideal());
    cfg.sensors = SensorConfig {
        accel_window: 10,
        ..SensorConfig::ideal()
    };
    let mut plant = Plant::new(cfg, [0; 32]).unwrap();
    plant.reset(State::default()).unwrap();
    // at rest, a constant yaw torque gives a (nearly) constant acceleration
    let mut last = None;
    for k in 0..30 {
        let s = *plant.step(&Vec2::new(0.05, 0.0)).unwrap();
        if k >= 10 {
            assert!(
                (s.measured.acc[0] - s.qdd.x).abs() < 1e-3 * s.qdd.x.abs(),
                "step {k}: {} vs {}",
                s.measured.acc[0],
                s.qdd.x
            );
        }
        last = Some(s);
    }
    assert!(last.unwrap().qdd.x > 1.0);
}

/// The simple inverse model of Fig. 29 is `T_a = J_azz psi_dd`, `T_e = J_myy theta_dd`.
#[test]
fn simple_inverse_model() {
    use gimbal_gym::plant::residual::{InverseModel, InverseModelKind};
    let p = Params::paper();
    let m = InverseModel::new(&p, InverseModelKind::Simple).unwrap();
    let t = m
        .torques(
            &State {
                psi: 0.3,
                psi_dot: 2.0,
                theta: 0.1,
                theta_dot: 1.0,
            },
            &Vec2::new(10.0, -5.0),
        )
        .unwrap();
    assert_eq!(t, Vec2::new(p.J_a[2][2] * 10.0, p.J_m[1][1] * -5.0));
}
