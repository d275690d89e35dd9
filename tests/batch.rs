//! The native batch: bitwise identical for any thread count and batch size, sub-env i equals a
//! single env seeded seed + i, autoreset semantics, and divergence truncation.

use gimbal_gym::batch::{AutoReset, Batch, Outputs};
use gimbal_gym::task::{Env, TaskConfig, TaskKind};

fn actions(n: usize, k: usize) -> Vec<f64> {
    (0..2 * n)
        .map(|j| (0.3 * ((k * 7 + j * 13) as f64).sin()).clamp(-1.0, 1.0))
        .collect()
}

fn rollout(cfg: &TaskConfig, n: usize, threads: usize, steps: usize) -> Vec<(Vec<f32>, Vec<f64>)> {
    let mut b = Batch::new(cfg, n, AutoReset::NextStep, Some(threads)).unwrap();
    let mut out = Outputs::new(n, b.obs_dim());
    b.reset(Some(42), None, &mut out.view()).unwrap();
    let mut rec = vec![(out.obs.clone(), out.reward.clone())];
    for k in 0..steps {
        b.step(&actions(n, k), &mut out.view()).unwrap();
        rec.push((out.obs.clone(), out.reward.clone()));
    }
    rec
}

#[test]
fn identical_for_any_thread_count() {
    let cfg = TaskConfig {
        episode_steps: 40,
        randomization: gimbal_gym::randomize::RandomizationSpec::preset("wide").unwrap(),
        ..TaskConfig::default()
    };
    let a = rollout(&cfg, 100, 1, 90);
    let b = rollout(&cfg, 100, 2, 90);
    assert!(a == b, "thread count changed the results");
}

#[test]
fn sub_env_equals_single_env_with_offset_seed() {
    for task in [TaskKind::Compensation, TaskKind::Tracking, TaskKind::Stabilization] {
        let cfg = TaskConfig {
            episode_steps: 30,
            randomization: gimbal_gym::randomize::RandomizationSpec::preset("wide").unwrap(),
            ..TaskConfig::for_task(task)
        };
        let n = 8;
        let mut b = Batch::new(&cfg, n, AutoReset::NextStep, Some(1)).unwrap();
        let mut out = Outputs::new(n, b.obs_dim());
        b.reset(Some(100), None, &mut out.view()).unwrap();
        let d = b.obs_dim();
        let mut singles: Vec<Env> = (0..n).map(|i| Env::new(cfg.clone(), i as u64).unwrap()).collect();
        for (i, e) in singles.iter_mut().enumerate() {
            e.reset(Some(100 + i as u64)).unwrap();
            assert_eq!(e.obs(), &out.obs[i * d..(i + 1) * d], "{task:?} env {i} at reset");
        }
        for k in 0..70 {
            let act = actions(n, k);
            b.step(&act, &mut out.view()).unwrap();
            for (i, e) in singles.iter_mut().enumerate() {
                // NEXT_STEP: an ended env is reset by this step
                if e.needs_reset() {
                    e.reset(None).unwrap();
                    assert!(!out.stepped[i] && out.reward[i] == 0.0);
                } else {
                    e.step([act[2 * i], act[2 * i + 1]]).unwrap();
                    assert_eq!(e.info().reward, out.reward[i], "{task:?} env {i} step {k}");
                    assert_eq!(e.info().truncated, out.truncated[i]);
                }
                assert_eq!(e.obs(), &out.obs[i * d..(i + 1) * d], "{task:?} env {i} step {k}");
            }
        }
        // a batch of 1 is the single env too
        let mut one = Batch::new(&cfg, 1, AutoReset::NextStep, Some(1)).unwrap();
        let mut o1 = Outputs::new(1, d);
        one.reset(Some(103), None, &mut o1.view()).unwrap();
        let mut e = Env::new(cfg.clone(), 0).unwrap();
        e.reset(Some(103)).unwrap();
        assert_eq!(e.obs(), &o1.obs[..]);
    }
}

#[test]
fn same_step_keeps_final_observation_and_disabled_needs_masked_reset() {
    let cfg = TaskConfig {
        episode_steps: 5,
        ..TaskConfig::default()
    };
    let n = 3;
    let mut b = Batch::new(&cfg, n, AutoReset::SameStep, Some(1)).unwrap();
    let mut out = Outputs::new(n, b.obs_dim());
    b.reset(Some(1), None, &mut out.view()).unwrap();
    let mut single = Env::new(cfg.clone(), 0).unwrap();
    single.reset(Some(1)).unwrap();
    for k in 0..5 {
        b.step(&vec![0.1; 2 * n], &mut out.view()).unwrap();
        single.step([0.1, 0.1]).unwrap();
        assert_eq!(out.truncated[0], k == 4);
        assert_eq!(out.has_final[0], k == 4);
    }
    let d = b.obs_dim();
    assert_eq!(
        &out.final_obs[..d],
        single.obs(),
        "final_obs is the last observation of the episode"
    );
    single.reset(None).unwrap();
    assert_eq!(
        &out.obs[..d],
        single.obs(),
        "obs is the first observation of the next episode"
    );

    let mut b = Batch::new(&cfg, n, AutoReset::Disabled, Some(1)).unwrap();
    let mut out = Outputs::new(n, b.obs_dim());
    b.reset(Some(1), None, &mut out.view()).unwrap();
    for _ in 0..5 {
        b.step(&vec![0.0; 2 * n], &mut out.view()).unwrap();
    }
    assert!(out.truncated.iter().all(|t| *t));
    assert!(
        b.step(&vec![0.0; 2 * n], &mut out.view()).is_err(),
        "stepping ended envs under DISABLED is an error"
    );
    b.reset(None, Some(&[true, false, true]), &mut out.view()).unwrap();
    assert!(!b.env(0).needs_reset() && b.env(1).needs_reset());
    b.reset(None, Some(&[false, true, false]), &mut out.view()).unwrap();
    b.step(&vec![0.0; 2 * n], &mut out.view()).unwrap();
}

#[test]
fn bad_actions_and_divergence() {
    let cfg = TaskConfig::default();
    let mut b = Batch::new(&cfg, 2, AutoReset::NextStep, Some(1)).unwrap();
    let mut out = Outputs::new(2, b.obs_dim());
    b.reset(Some(0), None, &mut out.view()).unwrap();
    assert!(b.step(&[0.0, f64::NAN, 0.0, 0.0], &mut out.view()).is_err());
    assert!(b.step(&[0.0, 0.0, 0.0], &mut out.view()).is_err());
    // an absurd disturbance makes the plant diverge: truncated, flagged, finite
    let spec = gimbal_gym::randomize::RandomizationSpec::from_json(r#"{"disturbance": {"paper_scale": 1e7}}"#).unwrap();
    let cfg = TaskConfig {
        randomization: spec,
        task: TaskKind::Tracking,
        ..TaskConfig::default()
    };
    let mut b = Batch::new(&cfg, 1, AutoReset::NextStep, Some(1)).unwrap();
    let mut out = Outputs::new(1, b.obs_dim());
    b.reset(Some(0), None, &mut out.view()).unwrap();
    let mut diverged = false;
    for _ in 0..2000 {
        b.step(&[1.0, 1.0], &mut out.view()).unwrap();
        assert!(out.obs.iter().all(|v| v.is_finite()) && out.reward[0].is_finite());
        if out.diverged[0] {
            assert!(out.truncated[0]);
            diverged = true;
            break;
        }
    }
    assert!(diverged, "the configuration did not diverge");
}

/// The fused parallel step-and-gather writes every output row as the serial pass does, for
/// chunkings that do not divide the batch and for both autoreset modes.
#[test]
fn every_output_row_is_the_same_for_any_thread_count_and_chunking() {
    let cfg = TaskConfig {
        episode_steps: 25,
        randomization: gimbal_gym::randomize::RandomizationSpec::preset("wide").unwrap(),
        ..TaskConfig::default()
    };
    for mode in [AutoReset::NextStep, AutoReset::SameStep] {
        let run = |threads: usize| {
            let n = 333;
            let mut b = Batch::new(&cfg, n, mode, Some(threads)).unwrap();
            let mut out = Outputs::new(n, b.obs_dim());
            b.reset(Some(9), None, &mut out.view()).unwrap();
            let mut rec = Vec::new();
            for k in 0..60 {
                b.step(&actions(n, k), &mut out.view()).unwrap();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                rec.push((
                    out.obs.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    out.final_obs.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    [
                        bits(&out.reward),
                        bits(&out.terms),
                        bits(&out.delta_u_true),
                        bits(&out.delta_u_measured),
                    ],
                    [
                        bits(&out.u_d),
                        bits(&out.torque),
                        bits(&out.error),
                        bits(&out.state),
                        bits(&out.qdd),
                    ],
                    [
                        out.truncated.clone(),
                        out.stepped.clone(),
                        out.diverged.clone(),
                        out.has_final.clone(),
                    ],
                ));
            }
            rec
        };
        let one = run(1);
        assert!(one == run(2), "{mode:?}: 2 threads changed an output row");
        assert!(one == run(3), "{mode:?}: 3 threads changed an output row");
        assert!(
            one == run(5),
            "{mode:?}: 5 threads (more than the cores) changed an output row"
        );
    }
}

/// Every reset and step writes every row of every output field but `final_obs` (valid only
/// where `has_final`), so that the Python batch can give a write new, uninitialized arrays once
/// it has lent the last ones as a step's results: the same calls into two buffers filled with
/// different markers leave the same bits. Covers a masked first reset (envs without a plant yet),
/// per-env seeds, steps with NEXT_STEP and SAME_STEP autoresets, and DISABLED's masked resets.
#[test]
fn every_reset_and_step_writes_every_row_of_every_field_but_final_obs() {
    let cfg = TaskConfig {
        episode_steps: 7,
        randomization: gimbal_gym::randomize::RandomizationSpec::preset("wide").unwrap(),
        ..TaskConfig::default()
    };
    let n = 70; // above the parallel threshold with 2 threads: the fused parallel gather
    for mode in [AutoReset::NextStep, AutoReset::SameStep, AutoReset::Disabled] {
        let mut batches = [
            Batch::new(&cfg, n, mode, Some(2)).unwrap(),
            Batch::new(&cfg, n, mode, Some(2)).unwrap(),
        ];
        let mut outs = [
            Outputs::new(n, batches[0].obs_dim()),
            Outputs::new(n, batches[0].obs_dim()),
        ];
        let compare = |outs: &[Outputs; 2], what: &str| {
            for ((name, a), (_, b)) in outs[0].bits().into_iter().zip(outs[1].bits()) {
                if name != "final_obs" {
                    assert!(a == b, "{mode:?}, {what}: a row of `{name}` was not written");
                }
            }
        };
        let every_third: Vec<bool> = (0..n).map(|i| i % 3 == 0).collect();
        for (k, (b, o)) in batches.iter_mut().zip(&mut outs).enumerate() {
            o.fill_markers(k == 1);
            b.reset(Some(5), Some(&every_third), &mut o.view()).unwrap();
        }
        compare(&outs, "a masked first reset");
        let seeds: Vec<Option<u64>> = (0..n).map(|i| (i % 2 == 0).then_some(100 + i as u64)).collect();
        let every_other: Vec<bool> = (0..n).map(|i| i % 2 == 1).collect();
        for (k, (b, o)) in batches.iter_mut().zip(&mut outs).enumerate() {
            o.fill_markers(k == 1);
            b.reset_each(&seeds, Some(&every_other), &mut o.view()).unwrap();
        }
        compare(&outs, "a masked reset_each");
        for (k, (b, o)) in batches.iter_mut().zip(&mut outs).enumerate() {
            o.fill_markers(k == 1);
            b.reset_each(&seeds, None, &mut o.view()).unwrap();
        }
        compare(&outs, "reset_each");
        for step in 0..20 {
            for (k, (b, o)) in batches.iter_mut().zip(&mut outs).enumerate() {
                let ended: Vec<bool> = (0..n).map(|i| b.env(i).needs_reset()).collect();
                if mode == AutoReset::Disabled && ended.contains(&true) {
                    o.fill_markers(k == 1);
                    b.reset(None, Some(&ended), &mut o.view()).unwrap();
                }
                o.fill_markers(k == 1);
                b.step(&actions(n, step), &mut o.view()).unwrap();
            }
            compare(&outs, &format!("step {step}"));
        }
    }
}
