//! Training: LM lowers the loss on every accepted step and fits a known smooth function; Adam
//! trains too; data sets are deterministic and carry the environment's residual; the regime,
//! the input mode and the references reach the data; the limits stop training with their
//! reason; a diverged run raises.

use gimbal_gym::control::mlp::Mlp;
use gimbal_gym::control::mlp_comp::PidMlpConfig;
use gimbal_gym::control::Regime;
use gimbal_gym::learn::adam::{train_adam, AdamOptions};
use gimbal_gym::learn::dataset::{generate, DatasetConfig, NnInput};
use gimbal_gym::learn::lm::{train_lm, LmOptions};
use gimbal_gym::learn::{Dataset, TrainReport};
use gimbal_gym::learn::{STOP_MAX_ITER, STOP_MAX_SECONDS, STOP_MIN_GRAD, STOP_MU_MAX, STOP_VALIDATION};
use gimbal_gym::reference::AxisReferences;
use gimbal_gym::task::{Env, ReferenceDistribution, TaskConfig};
use gimbal_gym::GimbalError;
use std::ops::ControlFlow;

fn smooth_function_data(n: usize) -> Dataset {
    let mut d = Dataset {
        n_in: 2,
        n_out: 1,
        ..Dataset::default()
    };
    for k in 0..n {
        let a = -1.0 + 2.0 * ((k * 37) % n) as f64 / n as f64;
        let b = -1.0 + 2.0 * ((k * 91) % n) as f64 / n as f64;
        d.x.extend_from_slice(&[a, b]);
        d.y.push((2.0 * a).sin() * b + 0.5 * a * a);
    }
    d
}

#[test]
fn lm_decreases_the_loss_and_fits_a_smooth_function() {
    let data = smooth_function_data(600);
    let mut mlp = Mlp::new(&[2, 12, 12, 1], 4).unwrap();
    let opts = LmOptions {
        max_iter: 150,
        patience: 30,
        ..LmOptions::default()
    };
    let rep = train_lm(&mut mlp, &data, &opts, quiet).unwrap();
    for w in rep.history.windows(2) {
        assert!(
            w[1].train_loss < w[0].train_loss,
            "an accepted step raised the loss: {w:?}"
        );
    }
    // RMS error of the fit in the target's units
    let mut se = 0.0;
    for k in 0..data.len() {
        let mut y = [0.0];
        mlp.predict(&data.x[2 * k..2 * k + 2], &mut y);
        se += (y[0] - data.y[k]).powi(2);
    }
    let rms = (se / data.len() as f64).sqrt();
    assert!(rms < 5e-3, "RMS fit error {rms}");
    // deterministic for a seed
    let mut again = Mlp::new(&[2, 12, 12, 1], 4).unwrap();
    train_lm(&mut again, &data, &opts, quiet).unwrap();
    assert_eq!(again, mlp);
}

#[test]
fn adam_trains() {
    let data = smooth_function_data(400);
    let mut mlp = Mlp::new(&[2, 12, 1], 1).unwrap();
    let rep = train_adam(
        &mut mlp,
        &data,
        &AdamOptions {
            epochs: 300,
            batch_size: 32,
            lr: 1e-2,
            patience: 50,
            ..AdamOptions::default()
        },
        quiet,
    )
    .unwrap();
    let first = rep.history[0].val_loss;
    assert!(
        rep.best_val_loss < 0.05 * first,
        "Adam: best validation loss {} from {first}",
        rep.best_val_loss
    );
}

#[test]
fn dataset_is_deterministic_and_equals_the_env_residual() {
    let cfg = DatasetConfig {
        duration: 0.5,
        decimate: 1,
        coverage_deg: vec![],
        ..DatasetConfig::default()
    };
    let a = generate(&cfg).unwrap();
    assert_eq!(a, generate(&cfg).unwrap());
    assert_eq!(a.len(), 500);
    assert_eq!(
        generate(&DatasetConfig {
            duration: 0.5,
            ..DatasetConfig::default()
        })
        .unwrap()
        .len(),
        2000
    );
    // the same rollout through the environment
    let task = TaskConfig {
        episode_steps: 500,
        reference: ReferenceDistribution {
            fixed: Some(AxisReferences::training_sweep(0.5)),
            ..ReferenceDistribution::default()
        },
        ..TaskConfig::default()
    };
    let mut env = Env::new(task, 0).unwrap();
    env.reset(Some(0)).unwrap();
    for k in 0..500 {
        env.step([0.0, 0.0]).unwrap();
        let info = env.info();
        assert_eq!(&a.y[2 * k..2 * k + 2], info.delta_u_true.as_slice());
        let r = env.references().eval(k as f64 * 1e-3);
        assert_eq!(&a.x[6 * k..6 * k + 4], &[r[0].pos, r[1].pos, r[0].vel, r[1].vel]);
    }
}

/// FNV-1a (64 bit) over the little-endian bytes of `values`: the data sets' checksums below were
/// computed with main's code before the regime, input and reference options existed (the same
/// checksum in Python: tests/python/test_train_compensator.py), and re-pinned three times since
/// (issue 16). Twice when the reduced form became closed form (src/model/closed_form.rs), which
/// equals the Newton–Euler reduced form to 4.4e-16 relative (tests/closed_form.rs): first the
/// ideal inverse model (the CLI's default data set moved by at most 6.0e-15 N m, targets up to
/// 1.4 N m, and 1.7e-18 in the inputs), then the plant's own model on a static level base
/// (targets by at most 8.0e-15 N m in the CLI's default set and 5.0e-16 N m in this 0.5 s one;
/// inputs not at all). Then when the sines and cosines became the `libm` crate's rather than
/// glibc's (src/math.rs): targets by at most 1.5e-14 N m in the CLI's default set and 1.6e-15
/// N m in this one, inputs (the references) by at most 8.9e-16 rad in both.
fn fnv(values: &[&[f64]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for x in v.iter() {
            for b in x.to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

#[test]
fn the_default_dataset_is_bitwise_what_it_was() {
    // the tuned regime, the ideal-inverse input, the sweep plus three coverage sweeps
    let d = generate(&DatasetConfig {
        duration: 0.5,
        ..DatasetConfig::default()
    })
    .unwrap();
    assert_eq!(d.len(), 2000);
    assert_eq!(
        fnv(&[&d.x, &d.y]),
        0xb4d2_8428_04fd_807b,
        "the default data set changed"
    );
    // naming the defaults explicitly changes nothing
    let explicit = DatasetConfig {
        duration: 0.5,
        regime: Regime::Tuned,
        controller: Some(serde_json::json!({})),
        nn_input: NnInput::DesiredInverse,
        ..DatasetConfig::default()
    };
    assert_eq!(generate(&explicit).unwrap(), d);
}

#[test]
fn the_default_lm_recipe_is_bitwise_what_it_was() {
    // the CLI's default data set (measured residual, every 10th step), its first 128 rows: one
    // block of the blocked normal-equation sum (two chunks of the old one), so neither result
    // depends on the threads
    let d = generate(&DatasetConfig {
        residual: gimbal_gym::learn::dataset::ResidualKind::Measured,
        decimate: 10,
        ..DatasetConfig::default()
    })
    .unwrap();
    let small = Dataset {
        x: d.x[..128 * 6].to_vec(),
        y: d.y[..128 * 2].to_vec(),
        n_in: 6,
        n_out: 2,
    };
    let opts = LmOptions {
        max_iter: 5,
        ..LmOptions::default()
    };
    let fnv_json = |m: &Mlp| {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in m.to_json().bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        h
    };
    let mut m = Mlp::new(&[6, 8, 2], 0).unwrap();
    let rep = train_lm(&mut m, &small, &opts, quiet).unwrap();
    assert_eq!((rep.history.len(), rep.stop_reason.as_str()), (5, STOP_MAX_ITER));
    // the blocked sums' value (the same in tests/python/test_train_compensator.py)
    assert_eq!(fnv_json(&m), 0x9deb_0927_4c75_8315, "the default LM recipe changed");
    // the old accumulation still gives main's value, and the two agree within the tolerances of
    // lm_blocked_sums_agree_with_the_old_accumulation
    let mut old = Mlp::new(&[6, 8, 2], 0).unwrap();
    let rep_old = gimbal_gym::learn::lm::train_lm_reference(&mut old, &small, &opts, quiet).unwrap();
    assert_eq!(
        fnv_json(&old),
        0xb3a5_82c7_9e91_31d7,
        "the old LM accumulation changed (main's code on today's data set)"
    );
    // (128 rows hold no validation block: the validation losses are NaN in both)
    for (a, b) in rep.history.iter().zip(&rep_old.history) {
        assert_eq!(a.mu, b.mu);
        assert!(rel_gap(a.train_loss, b.train_loss) < 1e-9, "{a:?} vs {b:?}");
    }
    let gap = m
        .params()
        .iter()
        .zip(old.params())
        .fold(0.0f64, |g, (a, b)| g.max((a - b).abs()));
    assert!(gap < 1e-9, "weights differ by {gap}");
}

#[test]
fn the_regime_changes_the_residual_but_not_the_desired_inverse_input() {
    let cfg = DatasetConfig {
        duration: 0.5,
        coverage_deg: vec![],
        ..DatasetConfig::default()
    };
    let tuned = generate(&cfg).unwrap();
    let paper = generate(&DatasetConfig {
        regime: Regime::Paper,
        ..cfg.clone()
    })
    .unwrap();
    // the input is a function of the reference alone
    assert_eq!(paper.x, tuned.x);
    // the paper PID tracks worse, so the plant moves differently and the residual differs
    let diff = paper
        .y
        .iter()
        .zip(&tuned.y)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        diff > 1e-4,
        "largest residual difference {diff} N m: the regime did not reach the env"
    );
    // a partial controller is merged over the regime's preset: a zero position gain changes it
    let soft = generate(&DatasetConfig {
        regime: Regime::Paper,
        controller: Some(serde_json::json!({"azimuth": {"kp": 1.0}})),
        ..cfg.clone()
    })
    .unwrap();
    assert_ne!(soft.y, paper.y);
    let bad = generate(&DatasetConfig {
        controller: Some(serde_json::json!({"azimuth": {"kp": -1.0}})),
        ..cfg
    })
    .unwrap_err();
    assert!(bad.to_string().contains("controller.azimuth.kp"), "{bad}");
}

#[test]
fn the_pid_torque_input_is_the_envs_pid_torque() {
    let cfg = DatasetConfig {
        duration: 0.3,
        coverage_deg: vec![],
        regime: Regime::Paper,
        nn_input: NnInput::PidTorque,
        ..DatasetConfig::default()
    };
    let d = generate(&cfg).unwrap();
    let task = TaskConfig::from_json(&serde_json::json!({"episode_steps": 300, "regime": "paper", "reference": {"fixed": AxisReferences::training_sweep(0.3)}}).to_string()).unwrap();
    let mut env = Env::new(task, 0).unwrap();
    env.reset(Some(0)).unwrap();
    for k in 0..300 {
        env.step([0.0, 0.0]).unwrap();
        let info = env.info();
        assert_eq!(&d.x[6 * k + 4..6 * k + 6], info.u_d.as_slice(), "step {k}");
        assert_eq!(&d.y[2 * k..2 * k + 2], info.delta_u_true.as_slice());
    }
    // positions and velocities are the same as under the default input
    let desired = generate(&DatasetConfig {
        nn_input: NnInput::DesiredInverse,
        ..cfg
    })
    .unwrap();
    for k in 0..300 {
        assert_eq!(&d.x[6 * k..6 * k + 4], &desired.x[6 * k..6 * k + 4]);
    }
}

#[test]
fn references_replace_the_sweeps_and_bad_ones_are_named() {
    let sine = |a: f64, f: f64, cosine: bool| {
        let kind = if cosine { "cosine" } else { "sine" };
        serde_json::json!({"kind": kind, "amplitude": a.to_radians(), "freq_hz": f})
    };
    let refs: Vec<AxisReferences> = [(5.0, 3.0), (2.0, 5.0)]
        .iter()
        .map(|&(a, f)| {
            serde_json::from_value(serde_json::json!({"azimuth": sine(a, f, false), "elevation": sine(a, f, true)}))
                .unwrap()
        })
        .collect();
    let cfg = DatasetConfig {
        duration: 0.2,
        references: refs.clone(),
        episodes: 2,
        ..DatasetConfig::default()
    };
    let d = generate(&cfg).unwrap();
    assert_eq!(
        d.len(),
        2 * 2 * 200,
        "two references, two plants, 200 steps each (no coverage sweeps)"
    );
    let r = refs[1].eval(0.05);
    let k = 2 * 200 + 50; // the second reference's first plant, step 50
    assert_eq!(&d.x[6 * k..6 * k + 4], &[r[0].pos, r[1].pos, r[0].vel, r[1].vel]);
    let mut bad = refs.clone();
    bad[1].azimuth =
        serde_json::from_value(serde_json::json!({"kind": "sine", "amplitude": 0.1, "freq_hz": -1.0})).unwrap();
    let e = generate(&DatasetConfig {
        references: bad,
        ..cfg.clone()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("references[1]"), "{e}");
    let e = generate(&DatasetConfig {
        reference: Some(refs[0].clone()),
        ..cfg
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("references"), "{e}");
}

fn quiet(_: usize, _: f64, _: f64) -> ControlFlow<()> {
    ControlFlow::Continue(())
}

/// How many iterations a training ran, and why it stopped.
fn ran(rep: &TrainReport) -> (usize, &str) {
    (rep.history.len(), rep.stop_reason.as_str())
}

#[test]
fn lm_limits_stop_training_with_their_reason() {
    let data = smooth_function_data(300);
    let fresh = || Mlp::new(&[2, 6, 1], 2).unwrap();
    let lm = |m: &mut Mlp, o: LmOptions| train_lm(m, &data, &o, quiet);
    // the iteration limit (patience large so that early stopping does not come first)
    let o = LmOptions {
        max_iter: 3,
        patience: 100,
        ..LmOptions::default()
    };
    assert_eq!(ran(&lm(&mut fresh(), o).unwrap()), (3, STOP_MAX_ITER));
    // the wall-time cap: checked after every accepted step, so one step is always taken
    let o = LmOptions {
        max_iter: 1000,
        patience: 1000,
        max_seconds: Some(1e-9),
        ..LmOptions::default()
    };
    assert_eq!(ran(&lm(&mut fresh(), o).unwrap()), (1, STOP_MAX_SECONDS));
    // the gradient limit: any gradient is below 1e9 before the first step
    let mut m = fresh();
    let before = m.clone();
    let o = LmOptions {
        min_grad: 1e9,
        ..LmOptions::default()
    };
    assert_eq!(ran(&lm(&mut m, o).unwrap()), (0, STOP_MIN_GRAD));
    assert_eq!(m.params(), before.params(), "no step was taken");
    // trainlm's limits: at most 1000 epochs, and the limit that stops it is named
    let rep = lm(&mut fresh(), LmOptions::trainlm()).unwrap();
    match rep.stop_reason.as_str() {
        STOP_MAX_ITER => assert_eq!(rep.history.len(), 1000),
        r => assert!(
            [STOP_VALIDATION, STOP_MIN_GRAD, STOP_MU_MAX].contains(&r) && rep.history.len() < 1000,
            "{r} after {}",
            rep.history.len()
        ),
    }
    let t = LmOptions::trainlm();
    assert_eq!(
        (
            t.max_iter,
            t.patience,
            t.mu,
            t.mu_dec,
            t.mu_inc,
            t.mu_max,
            t.min_grad,
            t.goal,
            t.max_seconds
        ),
        (1000, 6, 1e-3, 0.1, 10.0, 1e10, 1e-7, 0.0, None)
    );
    // bad limits are named
    for (o, field) in [
        (
            LmOptions {
                max_seconds: Some(0.0),
                ..LmOptions::default()
            },
            "max_seconds",
        ),
        (
            LmOptions {
                min_grad: -1.0,
                ..LmOptions::default()
            },
            "min_grad",
        ),
    ] {
        let e = lm(&mut fresh(), o).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}

#[test]
fn adam_stops_on_its_wall_time_cap_and_raises_on_divergence() {
    let data = smooth_function_data(200);
    let adam = |o: AdamOptions| train_adam(&mut Mlp::new(&[2, 6, 1], 1).unwrap(), &data, &o, quiet);
    let o = AdamOptions {
        epochs: 500,
        patience: 500,
        max_seconds: Some(1e-9),
        ..AdamOptions::default()
    };
    assert_eq!(ran(&adam(o).unwrap()), (1, STOP_MAX_SECONDS));
    let e = adam(AdamOptions {
        epochs: 50,
        lr: 1e300,
        ..AdamOptions::default()
    });
    assert!(
        matches!(e, Err(GimbalError::NonFinite { .. })),
        "a diverged run must not report success: {e:?}"
    );
}

#[test]
fn lm_raises_on_a_network_that_overflows() {
    let data = smooth_function_data(100);
    let mut m = Mlp::new(&[2, 4, 1], 0).unwrap();
    let huge = vec![1e300; m.n_params()];
    m.set_params(&huge);
    let e = train_lm(&mut m, &data, &LmOptions::default(), quiet);
    assert!(matches!(e, Err(GimbalError::NonFinite { .. })), "{e:?}");
}

#[test]
fn pid_mlp_config_without_nn_input_still_loads() {
    // a configuration written before `nn_input` existed: the default input
    let mlp = Mlp::new(&[6, 3, 2], 0).unwrap();
    let old = format!("{{\"mlp\": {}}}", mlp.to_json());
    let cfg: PidMlpConfig = serde_json::from_str(&old).unwrap();
    assert_eq!(cfg.nn_input, NnInput::DesiredInverse);
    let lit: PidMlpConfig =
        serde_json::from_str(&format!("{{\"mlp\": {}, \"nn_input\": \"pid_torque\"}}", mlp.to_json())).unwrap();
    assert_eq!(lit.nn_input, NnInput::PidTorque);
    assert!(
        serde_json::from_str::<PidMlpConfig>(&format!("{{\"mlp\": {}, \"nn_input\": \"torque\"}}", mlp.to_json()))
            .is_err()
    );
}

/// Six inputs, two smooth targets: the paper network's shape on data it can fit.
fn six_by_two_data(n: usize) -> Dataset {
    let mut d = Dataset {
        n_in: 6,
        n_out: 2,
        ..Dataset::default()
    };
    for k in 0..n {
        let u: Vec<f64> = (0..6)
            .map(|c| -1.0 + 2.0 * ((k * [37, 91, 53, 71, 29, 113][c] + 7 * c) % n) as f64 / n as f64)
            .collect();
        d.x.extend_from_slice(&u);
        d.y.push((2.0 * u[0]).sin() * u[1] + 0.5 * u[2] * u[3] - 0.3 * u[4]);
        d.y.push((u[5] + u[0]).cos() * 0.7 + 0.2 * u[1] * u[1]);
    }
    d
}

fn rel_gap(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn lm_blocked_sums_agree_with_the_old_accumulation() {
    // The paper's network (602 parameters) on 1500 samples (1300 train: ten full blocks of
    // 128 and a partial one, in eleven lanes). Only the summation order of J^T J and J^T e
    // differs (a relative 1e-16 per entry); through the damped solve that stays far below 1e-9
    // in the losses over the first 15 steps, every accept/reject decision is the same (equal mu
    // sequences), and the weights agree to 1e-7 of their scale. (benches/lm.rs shows the
    // same at the paper's data size, and how far apart the two end after 100 iterations.)
    let data = six_by_two_data(1500);
    let opts = LmOptions {
        max_iter: 15,
        patience: usize::MAX,
        ..LmOptions::default()
    };
    let mut old = Mlp::new(&[6, 20, 20, 2], 2).unwrap();
    let ro = gimbal_gym::learn::lm::train_lm_reference(&mut old, &data, &opts, quiet).unwrap();
    let mut new = Mlp::new(&[6, 20, 20, 2], 2).unwrap();
    let rn = train_lm(&mut new, &data, &opts, quiet).unwrap();
    assert_eq!(rn.history.len(), 15);
    assert_eq!(ro.history.len(), 15);
    for (a, b) in rn.history.iter().zip(&ro.history) {
        assert_eq!(a.mu, b.mu, "a different accept/reject decision at {a:?} vs {b:?}");
        assert!(
            rel_gap(a.train_loss, b.train_loss) < 1e-9 && rel_gap(a.val_loss, b.val_loss) < 1e-9,
            "iteration {}: {a:?} vs {b:?}",
            a.iteration
        );
    }
    assert!(rel_gap(rn.best_val_loss, ro.best_val_loss) < 1e-9);
    let scale = old.params().iter().fold(0.0f64, |m, w| m.max(w.abs()));
    let gap = old
        .params()
        .iter()
        .zip(new.params())
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(gap < 1e-7 * scale, "weights differ by {gap} (scale {scale})");
}

#[test]
fn lm_is_bitwise_independent_of_the_thread_count() {
    // 2600 samples (2250 train: 18 blocks, 16 lanes, the last block partial): the blocked sum is
    // cut by the data alone and added in a fixed order, so any pool gives the same bits
    let data = six_by_two_data(2600);
    let opts = LmOptions {
        max_iter: 4,
        ..LmOptions::default()
    };
    let train_in = |threads: usize| {
        let opts = LmOptions {
            num_threads: Some(threads),
            ..opts
        };
        let mut m = Mlp::new(&[6, 12, 2], 5).unwrap();
        let rep = train_lm(&mut m, &data, &opts, quiet).unwrap();
        (m.params().iter().map(|w| w.to_bits()).collect::<Vec<_>>(), rep)
    };
    let (w1, r1) = train_in(1);
    assert_eq!(r1.history.len(), 4);
    for threads in [2, 3, 7] {
        let (w, r) = train_in(threads);
        assert_eq!(w, w1, "{threads} threads: other weights");
        let bits = |r: &gimbal_gym::learn::TrainReport| {
            r.history
                .iter()
                .map(|e| (e.train_loss.to_bits(), e.val_loss.to_bits(), e.mu.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&r), bits(&r1), "{threads} threads: another history");
    }
}
