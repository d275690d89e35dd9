//! A plant's and a controller's state as data (`Plant::state`, `Controller::state`): taken
//! mid-run, written as JSON and given to a fresh one of the same configuration, it continues bit
//! for bit (the sensor noise, LuGre friction, cable hysteresis, a moving base and several physics
//! substeps included); a state that does not fit is refused, naming the field, and leaves the
//! object as it was.

use gimbal_gym::control::mlp::Mlp;
use gimbal_gym::control::mlp_comp::PidMlpConfig;
use gimbal_gym::control::{
    AdrcConfig, ControlInput, Controller, ControllerConfig, ControllerState, InverseCompConfig, PidConfig,
};
use gimbal_gym::math::Vec2;
use gimbal_gym::plant::actuator::Actuation;
use gimbal_gym::plant::base_motion::{Signal3, Sine3};
use gimbal_gym::plant::disturbance::{Cable, Friction, PerAxis, Stribeck};
use gimbal_gym::plant::{Plant, PlantConfig, PlantState};
use gimbal_gym::randomize::RandomizationSpec;
use gimbal_gym::reference::AxisReferences;
use gimbal_gym::seed::{key, Stream};
use gimbal_gym::{GimbalError, State};

const LUGRE: Friction = Friction::Lugre {
    curve: Stribeck {
        viscous: 0.001,
        coulomb: 0.02,
        stiction: 0.03,
        stribeck_velocity: 0.05,
    },
    sigma0: 100.0,
    sigma1: 0.5,
};

const CABLE: Cable = Cable {
    stiffness: 0.01,
    neutral: 0.02,
    hysteresis: 0.004,
    transition: 0.01,
};

/// Plants that exercise every part of the state: the presets' samples, and a noisy plant with
/// LuGre friction and cables on a moving base with reactions, four physics substeps and voltage
/// actuation.
fn plants() -> Vec<(String, PlantConfig)> {
    let mut out = Vec::new();
    for (preset, seed) in [("none", 1u64), ("paper", 2), ("wide", 3)] {
        let cfg = RandomizationSpec::preset(preset).unwrap().sample(seed, 0, 1).unwrap();
        out.push((format!("{preset} {seed}"), cfg));
    }
    let mut cfg = PlantConfig::nominal();
    cfg.sensors.gyro_noise = 2e-3;
    cfg.sensors.gyro_bias = [1e-3, -2e-3, 5e-4];
    cfg.disturbance.paper_scale = 1.0;
    cfg.disturbance.friction = PerAxis {
        yaw: LUGRE,
        pitch: LUGRE,
    };
    cfg.disturbance.cable = PerAxis {
        yaw: Some(CABLE),
        pitch: Some(CABLE),
    };
    out.push(("noisy, LuGre, cables".into(), cfg.clone()));
    cfg.base_motion.rate = Signal3::Sines {
        components: vec![Sine3 {
            amplitude: [0.05, 0.03, 0.02],
            freq_hz: 1.3,
            phase: [0.0, 0.5, 1.0],
        }],
    };
    cfg.options.reactions = true;
    cfg.options.physics_dt = cfg.options.control_dt / 4.0;
    cfg.actuator.actuation = Actuation::Voltage;
    out.push(("moving base, reactions, 4 substeps, voltage".into(), cfg));
    out
}

fn x0() -> State {
    State {
        psi: 0.05,
        psi_dot: 0.2,
        theta: -0.03,
        theta_dot: -0.1,
    }
}

fn command(k: usize) -> Vec2 {
    let t = k as f64 * 1e-3;
    Vec2::new(0.04 * (7.0 * t).sin(), 0.03 * (5.0 * t).cos())
}

/// Every bit of a value that has a `Debug` form (`f64`'s is exact and tells -0.0 from 0.0).
fn bits<T: std::fmt::Debug>(v: &T) -> String {
    format!("{v:?}")
}

#[test]
fn a_plant_restored_from_its_state_continues_bitwise() {
    for (name, cfg) in plants() {
        let mut a = Plant::new(cfg.clone(), key(7, 1, 2, Stream::Noise)).unwrap();
        a.reset(x0()).unwrap();
        for k in 0..300 {
            a.step(&command(k)).unwrap();
        }
        let json = serde_json::to_string(&a.state()).unwrap();
        let s: PlantState = serde_json::from_str(&json).unwrap();
        assert_eq!(s, a.state(), "{name}: the JSON form reads back as the state");
        // another noise key: the state carries the stream's own
        let mut b = Plant::new(cfg, [9; 32]).unwrap();
        b.set_state(&s).unwrap();
        assert_eq!(bits(b.signals()), bits(a.signals()), "{name}");
        for k in 300..1300 {
            let u = command(k);
            assert_eq!(bits(b.step(&u).unwrap()), bits(a.step(&u).unwrap()), "{name}: step {k}");
        }
        assert_eq!(bits(&b.state()), bits(&a.state()), "{name}");
        // and through a reset (the noise stream continues)
        let (sa, sb) = (*a.reset(x0()).unwrap(), *b.reset(x0()).unwrap());
        assert_eq!(bits(&sb), bits(&sa), "{name}: reset");
        assert_eq!(bits(b.step(&command(0)).unwrap()), bits(a.step(&command(0)).unwrap()));
    }
}

/// The state of a plant is of fixed size: its JSON form after 20,000 steps is as long as after
/// 20, but for the digits of its numbers.
#[test]
fn a_plant_state_does_not_grow() {
    let (_, cfg) = plants().swap_remove(3);
    let mut p = Plant::new(cfg, [3; 32]).unwrap();
    let mut len = Vec::new();
    for k in 0..20_000 {
        p.step(&command(k)).unwrap();
        if k == 20 || k == 19_999 {
            len.push(serde_json::to_string(&p.state()).unwrap().len());
        }
    }
    assert!(len[1] <= len[0] + 64, "{len:?}");
}

#[test]
fn a_state_that_does_not_fit_is_refused_and_changes_nothing() {
    let (_, cfg) = plants().swap_remove(3);
    let mut p = Plant::new(cfg.clone(), [1; 32]).unwrap();
    for k in 0..50 {
        p.step(&command(k)).unwrap();
    }
    let good = p.state();
    let mut short = cfg;
    short.sensors.accel_window = 4;
    let mut other = Plant::new(short, [1; 32]).unwrap();
    let field = |r: gimbal_gym::Result<()>| match r {
        Err(GimbalError::InvalidConfig { field, .. }) => field,
        other => panic!("expected an invalid-config error, got {other:?}"),
    };
    let before = bits(&other.state());
    assert_eq!(field(other.set_state(&good)), "state.sensors.rates");
    assert_eq!(
        bits(&other.state()),
        before,
        "a refused state leaves the plant as it was"
    );

    let before = bits(&p.state());
    let mut bad = good.clone();
    bad.sensors.head = 11;
    assert_eq!(field(p.set_state(&bad)), "state.sensors.head");
    let mut bad = good.clone();
    bad.sensors.filled = 0;
    assert_eq!(field(p.set_state(&bad)), "state.sensors.filled");
    for seed in ["zz".repeat(32), "ab".into(), format!("{}é", "0".repeat(62))] {
        let mut bad = good.clone();
        bad.noise.seed = seed;
        assert_eq!(field(p.set_state(&bad)), "state.noise.seed");
    }
    for pos in ["-1", "x", "295147905179352825856"] {
        let mut bad = good.clone();
        bad.noise.word_pos = pos.into();
        assert_eq!(field(p.set_state(&bad)), "state.noise.word_pos", "{pos}");
    }
    assert_eq!(bits(&p.state()), before);
    // unknown and missing fields do not read as a state
    let mut v = serde_json::to_value(&good).unwrap();
    v["extra"] = 1.into();
    assert!(serde_json::from_value::<PlantState>(v.clone()).is_err());
    v.as_object_mut().unwrap().remove("extra");
    v.as_object_mut().unwrap().remove("current");
    assert!(serde_json::from_value::<PlantState>(v).is_err());
}

/// A plant restored from its state starts with its reuse caches empty: a PID that would have taken
/// the plant's inverse model at the measured state (the Compensation task's) computes it afresh,
/// with the same bits.
#[test]
fn a_pid_on_a_restored_plant_gives_the_same_torques() {
    let refs = AxisReferences::paper_set(1);
    for (name, cfg) in plants() {
        let mut a = Plant::new(cfg, key(1, 0, 0, Stream::Noise)).unwrap();
        let mut pid_a = gimbal_gym::control::Pid::new(PidConfig::default()).unwrap();
        let mut pid_b = pid_a.clone();
        let mut b = None;
        for k in 0..600 {
            let t = k as f64 * 1e-3;
            if k == 300 {
                let mut p = a.clone();
                p.set_state(&a.state()).unwrap();
                assert!(p.ideal_at_measured().is_none());
                assert!(a.ideal_at_measured().is_some(), "{name}: the cache is in use");
                b = Some(p);
            }
            fn input<'a>(p: &'a Plant, t: f64, refs: &AxisReferences) -> ControlInput<'a> {
                ControlInput {
                    t,
                    reference: refs.eval(t),
                    measured: &p.signals().measured,
                }
            }
            let ua = pid_a
                .step_with_ideal(&input(&a, t, &refs), a.ideal_at_measured())
                .unwrap();
            if let Some(p) = &mut b {
                let ub = pid_b
                    .step_with_ideal(&input(p, t, &refs), p.ideal_at_measured())
                    .unwrap();
                assert_eq!(bits(&ub), bits(&ua), "{name}: step {k}");
                assert_eq!(
                    bits(p.step(&ub).unwrap()),
                    bits(a.step(&ua).unwrap()),
                    "{name}: step {k}"
                );
            } else {
                pid_b
                    .step_with_ideal(&input(&a, t, &refs), a.ideal_at_measured())
                    .unwrap();
                a.step(&ua).unwrap();
            }
        }
    }
}

fn controllers() -> Vec<ControllerConfig> {
    let pid = PidConfig::default();
    vec![
        ControllerConfig::Pid(pid.clone()),
        ControllerConfig::Pid(PidConfig {
            feedforward: false,
            azimuth: gimbal_gym::control::pid::PidAxis {
                kd: 0.02,
                ..pid.azimuth
            },
            ..pid.clone()
        }),
        ControllerConfig::Adrc(AdrcConfig::default()),
        ControllerConfig::Inverse(InverseCompConfig::default()),
        ControllerConfig::PidMlp(PidMlpConfig {
            pid,
            mlp: Mlp::new(&[6, 8, 2], 5).unwrap(),
            nn_input: Default::default(),
        }),
    ]
}

#[test]
fn a_controller_restored_from_its_state_continues_bitwise() {
    let refs = AxisReferences::paper_set(2);
    let (_, plant_cfg) = plants().swap_remove(2);
    for cfg in controllers() {
        let mut plant = Plant::new(plant_cfg.clone(), [4; 32]).unwrap();
        let mut a = cfg.build().unwrap();
        let mut b = cfg.build().unwrap();
        let step = |c: &mut Box<dyn Controller>, k: usize, p: &Plant| {
            let t = k as f64 * 1e-3;
            c.step(&ControlInput {
                t,
                reference: refs.eval(t),
                measured: &p.signals().measured,
            })
            .unwrap()
        };
        for k in 0..400 {
            let u = step(&mut a, k, &plant);
            plant.step(&u).unwrap();
        }
        let json = serde_json::to_string(&a.state()).unwrap();
        let s: ControllerState = serde_json::from_str(&json).unwrap();
        assert_eq!(s, a.state());
        b.set_state(&s).unwrap();
        assert_eq!(b.state(), a.state());
        for k in 400..1400 {
            let (ua, ub) = (step(&mut a, k, &plant), step(&mut b, k, &plant));
            assert_eq!(bits(&ub), bits(&ua), "{:?} step {k}", s.kind());
            plant.step(&ua).unwrap();
        }
        // a reset state restores a reset controller
        a.reset();
        b.set_state(&a.state()).unwrap();
        let (ua, ub) = (step(&mut a, 0, &plant), step(&mut b, 0, &plant));
        assert_eq!(bits(&ub), bits(&ua));
    }
}

#[test]
fn a_controller_refuses_a_state_that_does_not_fit() {
    let field = |r: gimbal_gym::Result<()>| match r {
        Err(GimbalError::InvalidConfig { field, .. }) => field,
        other => panic!("expected an invalid-config error, got {other:?}"),
    };
    let mut all: Vec<_> = controllers().iter().map(|c| c.build().unwrap()).collect();
    let states: Vec<_> = all.iter().map(|c| c.state()).collect();
    for c in &mut all {
        let kind = c.state().kind();
        for s in states.iter().filter(|s| s.kind() != kind) {
            let before = c.state();
            assert_eq!(field(c.set_state(s)), "state.kind");
            assert_eq!(c.state(), before);
        }
    }
    let short = InverseCompConfig {
        window: 5,
        ..InverseCompConfig::default()
    };
    let mut c = ControllerConfig::Inverse(short).build().unwrap();
    let ten = ControllerConfig::Inverse(InverseCompConfig::default())
        .build()
        .unwrap()
        .state();
    assert_eq!(field(c.set_state(&ten)), "state.history");
    let mut s = c.state();
    if let ControllerState::Inverse(i) = &mut s {
        i.head = 5;
    }
    assert_eq!(field(c.set_state(&s)), "state.head");
    if let ControllerState::Inverse(i) = &mut s {
        i.head = 4;
        i.filled = 6;
    }
    assert_eq!(field(c.set_state(&s)), "state.filled");
}
