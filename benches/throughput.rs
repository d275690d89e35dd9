//! Raw Rust throughput of the native batch (no Python): env-steps/s of Compensation-v0 with
//! `randomization="paper"` for several batch sizes and thread counts (not a timed test).
//! Run: `cargo bench --bench throughput [-- --kernel simd|scalar]` (JSON lines on stdout).
//!
//! `--full-reset N,THREADS,PAIRS`: the time of a step in which every env resets against a plain
//! step (medians of interleaved pairs).
//!
//! Profiling: `--only N,THREADS,STEPS[,EPISODE_STEPS]` runs one configuration for STEPS batch
//! steps after a 200-step warm-up (EPISODE_STEPS: shorter episodes, for the cost of autoresets), e.g. under callgrind (see docs/PERFORMANCE.md):
//! `valgrind --tool=callgrind target/release/deps/throughput-* --only 256,1,200`.

use std::time::{Duration, Instant};

use gimbal_gym::batch::Pool;

use gimbal_gym::batch::{AutoReset, Batch, Kernel, Outputs};
use gimbal_gym::task::{TaskConfig, TaskKind};

/// The comma-separated numbers after the argument `name` (`what` says which), if it is given.
fn list_arg(args: &[String], name: &str, what: &str) -> Option<Vec<usize>> {
    let v = args.iter().position(|a| a == name).and_then(|i| args.get(i + 1))?;
    Some(
        v.split(',')
            .map(|x| x.parse().unwrap_or_else(|_| panic!("{name} {what}")))
            .collect(),
    )
}

fn main() {
    let cfg = TaskConfig::for_task(TaskKind::Compensation);
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let kernel = args
        .iter()
        .position(|a| a == "--kernel")
        .and_then(|i| args.get(i + 1))
        .map_or(Kernel::Auto, |k| Kernel::parse(k).expect("--kernel simd|scalar|auto"));
    let only = list_arg(&args, "--only", "N,THREADS,STEPS");
    let full_reset = list_arg(&args, "--full-reset", "N,THREADS,PAIRS");
    let overlap = list_arg(&args, "--overlap", "N,THREADS,MILLIS");
    let halves = list_arg(&args, "--halves", "N,THREADS,CALLS");
    if let Some(o) = halves {
        halves_alone(&cfg, o[0], o[1], o[2], kernel);
        return;
    }
    if let Some(o) = overlap {
        async_overlap(&cfg, o[0], o[1], o[2], kernel);
        return;
    }
    if let Some(o) = full_reset {
        full_reset_cost(&cfg, o[0], o[1], o[2], kernel);
        return;
    }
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

/// The time of a step in which every env resets against a plain step, interleaved: a batch with
/// episodes of one step under NEXT_STEP makes every other step one in which all `n` envs reset
/// (their actions ignored); a second batch with the default episodes steps plainly between them.
/// Prints the medians over `pairs` rounds: the plain step, the step after the resets (the lanes
/// take the new episodes then) and the full-reset step, and the reset's ratio to the plain step.
fn full_reset_cost(cfg: &TaskConfig, n: usize, threads: usize, pairs: usize, kernel: Kernel) {
    let short = TaskConfig {
        episode_steps: 1,
        ..cfg.clone()
    };
    let mut plain_b = Batch::with_kernel(cfg, n, AutoReset::NextStep, Some(threads), kernel).unwrap();
    let mut b = Batch::with_kernel(&short, n, AutoReset::NextStep, Some(threads), kernel).unwrap();
    let mut out = Outputs::new(n, b.obs_dim());
    let mut plain_out = Outputs::new(n, b.obs_dim());
    b.reset(Some(0), None, &mut out.view()).unwrap();
    plain_b.reset(Some(0), None, &mut plain_out.view()).unwrap();
    let actions = vec![0.0; 2 * n];
    let (mut plain, mut after, mut reset) = (Vec::new(), Vec::new(), Vec::new());
    let timed = |b: &mut Batch, out: &mut Outputs| {
        let t0 = Instant::now();
        b.step(&actions, &mut out.view()).unwrap();
        t0.elapsed().as_secs_f64()
    };
    for k in 0..pairs + 20 {
        let p = timed(&mut plain_b, &mut plain_out);
        let a = timed(&mut b, &mut out);
        let r = timed(&mut b, &mut out);
        assert!(
            out.stepped.iter().all(|s| !s),
            "every env resets in the second step of a pair"
        );
        if k >= 20 {
            plain.push(p);
            after.push(a);
            reset.push(r);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (p, a, r) = (median(&mut plain), median(&mut after), median(&mut reset));
    let k = b.kernel().name();
    println!(
        "{{\"impl\": \"full_reset\", \"kernel\": \"{k}\", \"num_envs\": {n}, \"threads\": {threads}, \"plain_s\": {p:.3e}, \"after_reset_s\": {a:.3e}, \"reset_s\": {r:.3e}, \"ratio\": {:.2}}}",
        r / p
    );
}

/// A wait of about `d` that frees the CPU: a sleep of `d` less the median overshoot of sleeps here.
fn sleeper(d: Duration) -> Duration {
    let mut over: Vec<f64> = (0..50)
        .map(|_| {
            let t0 = Instant::now();
            std::thread::sleep(d);
            t0.elapsed().as_secs_f64() - d.as_secs_f64()
        })
        .collect();
    over.sort_by(f64::total_cmp);
    d.saturating_sub(Duration::from_secs_f64(over[over.len() / 2].max(0.0)))
}

/// The seeds of `Batch::reset(Some(0), ..)` (env `i`: seed `i`), for a pool's `send_reset`, so
/// that both step the same envs.
fn seeds(n: usize) -> Vec<Option<u64>> {
    (0..n as u64).map(Some).collect()
}

/// `n` envs stepped in two halves without a policy (`batch_size = n / 2`): `calls` pairs of a
/// `recv` of `n / 2` envs and their `send`, after 20 to warm up (`scripts/kernel_counts.py
/// --async` counts the engine's instructions per env-step so, against the synchronous step's).
fn halves_alone(cfg: &TaskConfig, n: usize, threads: usize, calls: usize, kernel: Kernel) {
    let mut p = Pool::with_kernel(cfg, n, n / 2, AutoReset::NextStep, Some(threads), kernel).unwrap();
    let mut out = Outputs::new(n, p.obs_dim());
    let actions = vec![0.0; n];
    let all: Vec<usize> = (0..n).collect();
    p.send_reset(&all, &seeds(n)).unwrap();
    let mut ids = Vec::new();
    let mut t0 = Instant::now();
    for k in 0..20 + calls {
        if k == 20 {
            t0 = Instant::now(); // (the rate of the `calls` after the warm-up)
        }
        p.recv(n / 2, &mut out.view(), &mut ids).unwrap();
        p.send(&ids, &actions[..ids.len() * 2]).unwrap();
    }
    let sps = (calls * (n / 2)) as f64 / t0.elapsed().as_secs_f64();
    while p.in_flight() > 0 {
        p.recv(p.in_flight().min(n / 2), &mut out.view(), &mut ids).unwrap();
    }
    println!(
        "{{\"impl\": \"rust_halves\", \"kernel\": \"{}\", \"num_envs\": {n}, \"threads\": {threads}, \"env_steps_per_s\": {sps:.0}}}",
        p.kernel().name()
    );
}

/// The engine's own overlap, without Python: `n` envs stepped synchronously with a policy that
/// sleeps half a step's time per full batch, against the same envs in two halves
/// (`batch_size = n / 2`, the policy of one half sleeping while the workers step the other),
/// `millis` ms each, alternating three times (medians).
fn async_overlap(cfg: &TaskConfig, n: usize, threads: usize, millis: usize, kernel: Kernel) {
    let mut b = Batch::with_kernel(cfg, n, AutoReset::NextStep, Some(threads), kernel).unwrap();
    let mut p = Pool::with_kernel(cfg, n, n / 2, AutoReset::NextStep, Some(threads), kernel).unwrap();
    let d = b.obs_dim();
    let (mut out, mut pout) = (Outputs::new(n, d), Outputs::new(n, d));
    b.reset(Some(0), None, &mut out.view()).unwrap();
    let actions = vec![0.1; 2 * n];
    let mut steps: Vec<f64> = (0..50)
        .map(|_| {
            let t0 = Instant::now();
            b.step(&actions, &mut out.view()).unwrap();
            t0.elapsed().as_secs_f64()
        })
        .collect();
    steps.sort_by(f64::total_cmp);
    let step_s = steps[steps.len() / 2];
    let full = sleeper(Duration::from_secs_f64(0.5 * step_s));
    let half = sleeper(Duration::from_secs_f64(0.25 * step_s));
    let span = Duration::from_millis(millis as u64);
    let all: Vec<usize> = (0..n).collect();
    p.send_reset(&all, &seeds(n)).unwrap();
    let mut ids = Vec::new();
    let (mut sync, mut halves) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        let (t0, mut k) = (Instant::now(), 0);
        while t0.elapsed() < span {
            std::thread::sleep(full);
            b.step(&actions, &mut out.view()).unwrap();
            k += n;
        }
        sync.push(k as f64 / t0.elapsed().as_secs_f64());
        let (t0, mut k) = (Instant::now(), 0);
        while t0.elapsed() < span {
            p.recv(n / 2, &mut pout.view(), &mut ids).unwrap();
            std::thread::sleep(half);
            p.send(&ids, &actions[..ids.len() * 2]).unwrap();
            k += ids.len();
        }
        halves.push(k as f64 / t0.elapsed().as_secs_f64());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (s, h) = (median(&mut sync), median(&mut halves));
    println!(
        "{{\"impl\": \"async_overlap_rust\", \"kernel\": \"{}\", \"num_envs\": {n}, \"threads\": {threads}, \"step_s\": {step_s:.3e}, \"sync\": {s:.0}, \"halves\": {h:.0}, \"gain\": {:.2}}}",
        b.kernel().name(),
        h / s
    );
}
