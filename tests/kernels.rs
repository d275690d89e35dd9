//! The SIMD kernel against the scalar one (ARCHITECTURE.md §6, "Kernels"): the same rollouts,
//! every output field of every row bitwise equal, and every env's state equal at the end, over
//! the three tasks, the three autoreset modes, plants in and out of the lanes' usual path, and
//! random batch sizes and thread counts (a proptest); asynchronous pools too. The per-step work
//! beyond the physics is compared as well: the drive's `saturated` flags and the episode
//! statistics each step adds (every field of `Outputs::bits`, the envs' running statistics).

mod common;

use gimbal_gym::batch::{AutoReset, Batch, Kernel, Outputs, Pool};
use gimbal_gym::randomize::{BaseSpec, Dist, FrictionKind, RandomizationSpec, SensorSpec};
use gimbal_gym::task::{EpisodeStats, TaskConfig, TaskKind};
use proptest::prelude::*;

const MODES: [AutoReset; 3] = [AutoReset::NextStep, AutoReset::SameStep, AutoReset::Disabled];

/// Plants for the comparison: the presets, and the `wide` preset's parameters, Eqns 18–19 scale
/// and gyro bias on a static base without friction, cable or gyro noise (every env in the lanes,
/// each with its own parameters), and the same with ideal sensors (no encoder quantization, no
/// gyro filter, one-sample differences).
fn specs() -> Vec<(&'static str, RandomizationSpec)> {
    let wide = RandomizationSpec::preset("wide").unwrap();
    let mut lanes = wide.clone();
    lanes.base_motion = BaseSpec::default();
    lanes.disturbance.friction = FrictionKind::None;
    lanes.disturbance.cable = false;
    lanes.sensors = SensorSpec {
        gyro_noise: Dist::Fixed(0.0),
        gyro_bias: wide.sensors.gyro_bias.clone(),
    };
    lanes.nominal.disturbance.constant = [0.002, -0.001];
    let mut ideal = lanes.clone();
    ideal.nominal.sensors = gimbal_gym::plant::sensors::SensorConfig::ideal();
    vec![
        ("none", RandomizationSpec::preset("none").unwrap()),
        ("paper", RandomizationSpec::preset("paper").unwrap()),
        ("wide", wide),
        ("lanes", lanes),
        ("ideal", ideal),
    ]
}

fn cfg(task: TaskKind, spec: &RandomizationSpec, episode: usize) -> TaskConfig {
    TaskConfig {
        episode_steps: episode,
        randomization: spec.clone(),
        ..TaskConfig::for_task(task)
    }
}

/// Env `i`'s action at step `k` (beyond [-1, 1] at times: the env clips it).
fn action(i: usize, k: usize) -> [f64; 2] {
    [
        1.2 * ((k * 7 + i * 13) as f64 * 0.37).sin(),
        0.9 * ((k * 5 + i * 3) as f64 * 0.21).cos(),
    ]
}

/// Every env's state as its public accessors and Debug show it: its info (the drive's
/// `saturated` flags too) and the running statistics of its episode (but their wall time).
fn env_states(b: &Batch) -> Vec<String> {
    (0..b.len())
        .map(|i| {
            let e = b.env(i);
            let stats = EpisodeStats {
                episode_time: 0.0,
                ..e.episode_stats()
            };
            format!(
                "{:?} {:?} {:?} {:?} {:?} {:?}",
                e.episode_key(),
                e.needs_reset(),
                e.obs(),
                e.info(),
                e.plant().map(|p| *p.signals()),
                stats
            )
        })
        .collect()
}

/// The fields of the per-step work that the comparison must cover (`Outputs::bits` holds every
/// field but the wall times): the drive's saturation and the episode statistics.
const COVERED: [&str; 8] = [
    "saturated",
    "episode_return",
    "episode_length",
    "episode_mean_abs_error_deg",
    "episode_max_abs_error_deg",
    "episode_rms_error_deg",
    "episode_effort_rms_nm",
    "episode_saturation_fraction",
];

/// What a comparison saw: rows with `saturated` set, rows with an ended episode's statistics.
#[derive(Clone, Copy, Debug, Default)]
struct Seen {
    saturated: usize,
    episodes: usize,
}

impl Seen {
    fn add(&mut self, out: &Outputs) {
        self.saturated += out.saturated.iter().filter(|s| **s).count();
        self.episodes += out.episode_length.iter().filter(|l| **l > 0).count();
    }
}

/// Step a scalar and a SIMD batch side by side and compare every output bit (episodes of 23
/// steps, truncated at `time_limit` steps if that comes first).
fn compare_sync(
    task: TaskKind,
    spec: &RandomizationSpec,
    mode: AutoReset,
    n: usize,
    threads: usize,
    steps: usize,
    time_limit: Option<usize>,
) -> Seen {
    let mut seen = Seen::default();
    let c = TaskConfig {
        max_episode_steps: time_limit,
        ..cfg(task, spec, 23)
    };
    let mut scalar = Batch::with_kernel(&c, n, mode, Some(threads), Kernel::Scalar).unwrap();
    let mut simd = Batch::with_kernel(&c, n, mode, Some(threads), Kernel::Simd).unwrap();
    let d = scalar.obs_dim();
    let (mut a, mut b) = (Outputs::new(n, d), Outputs::new(n, d));
    scalar.reset(Some(11), None, &mut a.view()).unwrap();
    simd.reset(Some(11), None, &mut b.view()).unwrap();
    for k in 0..steps {
        let act: Vec<f64> = (0..n).flat_map(|i| action(i, k)).collect();
        let ra = scalar.step(&act, &mut a.view());
        let rb = simd.step(&act, &mut b.view());
        assert_eq!(format!("{ra:?}"), format!("{rb:?}"), "step {k}");
        assert_eq!(a.bits(), b.bits(), "{task:?} {mode:?} n={n} t={threads}: step {k}");
        seen.add(&b);
        if mode == AutoReset::Disabled {
            let mask: Vec<bool> = (0..n).map(|i| a.truncated[i]).collect();
            if mask.iter().any(|m| *m) {
                scalar.reset(None, Some(&mask), &mut a.view()).unwrap();
                simd.reset(None, Some(&mask), &mut b.view()).unwrap();
                assert_eq!(a.bits(), b.bits(), "masked reset after step {k}");
            }
        }
        if k % 17 == 16 {
            // a query in the middle brings the envs up to date from their lanes
            assert_eq!(env_states(&scalar), env_states(&simd), "states after step {k}");
        }
    }
    assert_eq!(env_states(&scalar), env_states(&simd));
    assert_eq!(scalar.lane_steps(), 0);
    let episode = time_limit.map_or(23, |m| m.min(23)) as u64;
    lane_steps(task, spec, simd.lane_steps(), (n * steps) as u64, episode);
    seen
}

/// The lanes took most env-steps of a task and plant on their path, and none of the others
/// (episodes of `episode` steps).
fn lane_steps(task: TaskKind, spec: &RandomizationSpec, taken: u64, env_steps: u64, episode: u64) {
    let on_path = task != TaskKind::Stabilization && spec.base_motion.kind == gimbal_gym::randomize::BaseKind::Nominal;
    if on_path {
        // (resets, 1 step in episode + 1, step in the scalar code: at least 80 % of the rest)
        assert!(
            taken * 10 * (episode + 1) >= env_steps * 8 * episode,
            "{task:?}: {taken} of {env_steps} env-steps in lanes (episodes of {episode})"
        );
    } else {
        assert_eq!(taken, 0, "{task:?}");
    }
}

#[test]
fn the_simd_kernel_gives_the_scalar_bits_for_every_task_mode_and_plant() {
    let covered: Vec<&str> = Outputs::new(1, 1).bits().into_iter().map(|(name, _)| name).collect();
    for name in COVERED {
        assert!(covered.contains(&name), "`{name}` is not compared");
    }
    let mut lanes = Seen::default();
    for (name, spec) in specs() {
        for task in TaskKind::ALL {
            for mode in MODES {
                eprintln!("{name} {task:?} {mode:?}");
                let seen = compare_sync(task, &spec, mode, 70, 2, 60, None);
                if task != TaskKind::Stabilization && spec.base_motion.kind == gimbal_gym::randomize::BaseKind::Nominal
                {
                    lanes.saturated += seen.saturated;
                    lanes.episodes += seen.episodes;
                }
            }
        }
    }
    // the lanes' rows had saturated drives and ended episodes to compare
    assert!(lanes.saturated > 0 && lanes.episodes > 0, "{lanes:?}");
}

/// A time limit (`max_episode_steps`) truncates an episode that goes on: both kernels give the
/// next step's baseline and observation there, bit for bit.
#[test]
fn a_time_limit_gives_the_scalar_bits() {
    for task in TaskKind::ALL {
        for mode in MODES {
            let seen = compare_sync(task, &RandomizationSpec::paper(), mode, 13, 2, 40, Some(9));
            assert!(seen.episodes > 0, "{task:?} {mode:?}: no episode ended");
        }
    }
}

#[test]
fn a_batch_reports_its_kernel() {
    let c = cfg(TaskKind::Compensation, &RandomizationSpec::paper(), 10);
    let scalar = Batch::with_kernel(&c, 4, AutoReset::NextStep, Some(1), Kernel::Scalar).unwrap();
    assert_eq!(scalar.kernel(), Kernel::Scalar);
    let simd = Batch::with_kernel(&c, 4, AutoReset::NextStep, Some(1), Kernel::Simd).unwrap();
    assert_eq!(simd.kernel(), Kernel::Simd);
    let auto = Batch::new(&c, 4, AutoReset::NextStep, Some(1)).unwrap();
    assert_eq!(auto.kernel(), Kernel::Auto.resolved());
    // Stabilization's base always moves: no env of it can use a lane
    let stab = cfg(TaskKind::Stabilization, &RandomizationSpec::paper(), 10);
    let b = Batch::with_kernel(&stab, 4, AutoReset::NextStep, Some(1), Kernel::Simd).unwrap();
    assert_eq!(b.kernel(), Kernel::Scalar);
    assert!(Kernel::parse("vector").unwrap_err().to_string().contains("kernel"));
}

/// The asynchronous pool with the SIMD kernel's lanes released to its workers: send/recv after
/// synchronous steps, and synchronous steps after send/recv, as the scalar pool.
#[test]
fn send_and_recv_between_simd_steps_give_the_scalar_bits() {
    for task in [TaskKind::Compensation, TaskKind::Tracking] {
        let c = cfg(task, &RandomizationSpec::paper(), 31);
        let n = 37;
        let mut pools = [Kernel::Scalar, Kernel::Simd]
            .map(|k| Pool::with_kernel(&c, n, 8, AutoReset::SameStep, Some(2), k).unwrap());
        let d = pools[0].obs_dim();
        let mut outs = [Outputs::new(n, d), Outputs::new(n, d)];
        for (p, o) in pools.iter_mut().zip(&mut outs) {
            p.reset(Some(3), None, &mut o.view()).unwrap();
        }
        for round in 0..6 {
            for k in 0..7 {
                let act: Vec<f64> = (0..n).flat_map(|i| action(i, 10 * round + k)).collect();
                for (p, o) in pools.iter_mut().zip(&mut outs) {
                    p.step(&act, &mut o.view()).unwrap();
                }
                assert_eq!(outs[0].bits(), outs[1].bits(), "round {round} step {k}");
            }
            // every env sent once, received by id (so the rows come back in one order)
            let ids: Vec<usize> = (0..n).collect();
            let act: Vec<f64> = (0..n).flat_map(|i| action(i, 10 * round + 8)).collect();
            for (p, o) in pools.iter_mut().zip(&mut outs) {
                p.send(&ids, &act).unwrap();
                p.recv_ids(&ids, &mut o.view()).unwrap();
            }
            assert_eq!(outs[0].bits(), outs[1].bits(), "round {round} send/recv");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    /// Random batch sizes (ragged last blocks), thread counts, tasks, modes and plants.
    #[test]
    fn random_batches_step_alike_in_both_kernels(
        n in 1usize..150,
        threads in 1usize..4,
        task in 0usize..3,
        mode in 0usize..3,
        spec in 0usize..5,
        time_limit in proptest::option::of(1usize..30),
    ) {
        let (_, s) = specs().swap_remove(spec);
        compare_sync(TaskKind::ALL[task], &s, MODES[mode], n, threads, 50, time_limit);
    }
}

/// Every env's rows, in order, as bits.
type Streams = Vec<Vec<Vec<u64>>>;

/// Row `j` of `out` as bits, field by field (`final_obs` where `has_final`).
fn row_bits(out: &Outputs, j: usize) -> Vec<u64> {
    let n = out.reward.len();
    out.bits()
        .into_iter()
        .filter(|(name, _)| *name != "final_obs" || out.has_final[j])
        .flat_map(|(_, bits)| {
            let w = bits.len() / n;
            bits[j * w..(j + 1) * w].to_vec()
        })
        .collect()
}

/// An asynchronous rollout, EnvPool-style: every env sent its next action as soon as it comes
/// back, `recv` taking the first 8 that finished (completion order), until each took `steps`.
fn async_streams(task: TaskKind, spec: &RandomizationSpec, mode: AutoReset, kernel: Kernel) -> (Streams, u64) {
    let (n, steps) = (45, 40);
    let mut p = Pool::with_kernel(&cfg(task, spec, 17), n, 8, mode, Some(2), kernel).unwrap();
    let mut out = Outputs::new(n, p.obs_dim());
    let mut streams: Streams = vec![Vec::new(); n];
    let seeds: Vec<Option<u64>> = (0..n as u64).map(|i| Some(9 + i)).collect();
    let ended = |o: &Outputs, j: usize| o.truncated[j];
    let sent = common::drive_async(&mut p, &mut out, mode, &seeds, steps, 8, action, ended, |o, j, i| {
        streams[i].push(row_bits(o, j))
    });
    assert!(sent.iter().all(|k| *k == steps));
    (streams, p.lane_steps())
}

#[test]
fn asynchronous_rollouts_give_the_scalar_bits_env_by_env() {
    let specs = specs();
    for (name, spec) in [&specs[1], &specs[3]] {
        for task in [TaskKind::Compensation, TaskKind::Tracking] {
            for mode in MODES {
                let (a, _) = async_streams(task, spec, mode, Kernel::Scalar);
                let (b, lanes) = async_streams(task, spec, mode, Kernel::Simd);
                assert!(a == b, "{name} {task:?} {mode:?}");
                assert!(lanes > 0, "{name} {task:?} {mode:?}: no env-step in lanes");
            }
        }
    }
}
