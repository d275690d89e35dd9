//! Raw Rust throughput of the native batch (no Python): env-steps/s of Compensation-v0 with
//! `randomization="paper"` for several batch sizes and thread counts (not a timed test).
//! Run: `cargo bench --bench throughput [-- --kernel simd|scalar]` (JSON lines on stdout).
//!
//! Profiling: `--only N,THREADS,STEPS[,EPISODE_STEPS]` runs one configuration for STEPS batch
//! steps after a 200-step warm-up (EPISODE_STEPS: shorter episodes, for the cost of autoresets), e.g. under callgrind (see docs/PERFORMANCE.md):
//! `valgrind --tool=callgrind target/release/deps/throughput-* --only 256,1,200`.

use std::time::Instant;

use gimbal_gym::batch::{AutoReset, Batch, Kernel, Outputs};
use gimbal_gym::task::{TaskConfig, TaskKind};

fn main() {
    let cfg = TaskConfig::for_task(TaskKind::Compensation);
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let kernel = args
        .iter()
        .position(|a| a == "--kernel")
        .and_then(|i| args.get(i + 1))
        .map_or(Kernel::Auto, |k| Kernel::parse(k).expect("--kernel simd|scalar|auto"));
    let only: Option<Vec<usize>> = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.split(',')
                .map(|x| x.parse().expect("--only N,THREADS,STEPS"))
                .collect()
        });
    if let Some(o) = only {
        let (n, threads, steps) = (o[0], o[1], o[2]);
        let mut cfg = cfg.clone();
        if let Some(e) = o.get(3) {
            cfg.episode_steps = *e;
        }
        let mut b = Batch::with_kernel(&cfg, n, AutoReset::NextStep, Some(threads), kernel).unwrap();
        let mut out = Outputs::new(n, b.obs_dim());
        b.reset(Some(0), None, &mut out.view()).unwrap();
        let actions = vec![0.0; 2 * n];
        for _ in 0..200 {
            b.step(&actions, &mut out.view()).unwrap();
        }
        let t0 = Instant::now();
        for _ in 0..steps {
            b.step(&actions, &mut out.view()).unwrap();
        }
        let sps = (steps * n) as f64 / t0.elapsed().as_secs_f64();
        let k = b.kernel().name();
        println!(
            "{{\"impl\": \"rust\", \"kernel\": \"{k}\", \"num_envs\": {n}, \"threads\": {threads}, \"env_steps_per_s\": {sps:.0}}}"
        );
        return;
    }
    for &threads in &[1usize, 2] {
        for &n in &[1usize, 16, 256, 4096] {
            let mut b = Batch::with_kernel(&cfg, n, AutoReset::NextStep, Some(threads), kernel).unwrap();
            let mut out = Outputs::new(n, b.obs_dim());
            b.reset(Some(0), None, &mut out.view()).unwrap();
            let actions = vec![0.0; 2 * n];
            let target_steps = if quick { 200_000 } else { 2_000_000 };
            let iters = (target_steps / n).max(50);
            for _ in 0..iters.min(200) {
                b.step(&actions, &mut out.view()).unwrap();
            }
            let t0 = Instant::now();
            for _ in 0..iters {
                b.step(&actions, &mut out.view()).unwrap();
            }
            let sps = (iters * n) as f64 / t0.elapsed().as_secs_f64();
            println!(
                "{{\"impl\": \"rust\", \"num_envs\": {n}, \"threads\": {threads}, \"env_steps_per_s\": {sps:.0}}}"
            );
        }
    }
}
