//! Training: LM lowers the loss on every accepted step and fits a known smooth function; Adam
//! trains too; data sets are deterministic and carry the environment's residual.

use std::ops::ControlFlow;
use gimbal_gym::control::mlp::Mlp;
use gimbal_gym::learn::adam::{train_adam, AdamOptions};
use gimbal_gym::learn::dataset::{generate, DatasetConfig};
use gimbal_gym::learn::lm::{train_lm, LmOptions};
use gimbal_gym::learn::Dataset;
use gimbal_gym::task::{Env, ReferenceDistribution, TaskConfig};
use gimbal_gym::reference::AxisReferences;

fn smooth_function_data(n: usize) -> Dataset {
    let mut d = Dataset { n_in: 2, n_out: 1, ..Dataset::default() };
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
    let rep = train_lm(&mut mlp, &data, &LmOptions { max_iter: 150, patience: 30, ..LmOptions::default() }, |_, _, _| ControlFlow::Continue(())).unwrap();
    for w in rep.history.windows(2) {
        assert!(w[1].train_loss < w[0].train_loss, "an accepted step raised the loss: {w:?}");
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
    train_lm(&mut again, &data, &LmOptions { max_iter: 150, patience: 30, ..LmOptions::default() }, |_, _, _| ControlFlow::Continue(())).unwrap();
    assert_eq!(again, mlp);
}

#[test]
fn adam_trains() {
    let data = smooth_function_data(400);
    let mut mlp = Mlp::new(&[2, 12, 1], 1).unwrap();
    let rep = train_adam(&mut mlp, &data, &AdamOptions { epochs: 300, batch_size: 32, lr: 1e-2, patience: 50, ..AdamOptions::default() }, |_, _, _| ControlFlow::Continue(())).unwrap();
    let first = rep.history[0].val_loss;
    assert!(rep.best_val_loss < 0.05 * first, "Adam: best validation loss {} from {first}", rep.best_val_loss);
}

#[test]
fn dataset_is_deterministic_and_equals_the_env_residual() {
    let cfg = DatasetConfig { duration: 0.5, decimate: 1, coverage_deg: vec![], ..DatasetConfig::default() };
    let a = generate(&cfg).unwrap();
    assert_eq!(a, generate(&cfg).unwrap());
    assert_eq!(a.len(), 500);
    assert_eq!(generate(&DatasetConfig { duration: 0.5, ..DatasetConfig::default() }).unwrap().len(), 2000);
    // the same rollout through the environment
    let task = TaskConfig {
        episode_steps: 500,
        reference: ReferenceDistribution { fixed: Some(AxisReferences::training_sweep(0.5)), ..ReferenceDistribution::default() },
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
