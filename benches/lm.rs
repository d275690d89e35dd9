//! Levenberg–Marquardt at the paper's size (not a timed test): the main job's data set (the CLI's
//! default recipe: 8000 samples x 6 inputs, measured residual) and network (6-20-20-2, 602
//! parameters), the blocked normal equations (`train_lm`) against the old accumulation
//! (`train_lm_reference`) in the same run: seconds per iteration (the median of `--reps` runs of
//! `--iters` iterations each), the agreement of their loss histories, and the new one's result
//! under 1 and 2 threads (bitwise).
//!
//! Run: `cargo bench --bench lm [-- --iters 5 --reps 3 --full --only blocked|reference]`.
//! `--full` also trains both to the main job's end (100 iterations, early stopping) and compares
//! the best validation losses and weights. `--only` runs one variant once (for
//! `valgrind --tool=callgrind --toggle-collect='*train_lm_with*'`, whose instruction counts are
//! steady on a noisy machine).

use std::ops::ControlFlow;
use std::time::Instant;

use gimbal_gym::control::mlp::Mlp;
use gimbal_gym::learn::dataset::{generate, DatasetConfig, ResidualKind};
use gimbal_gym::learn::lm::{train_lm, train_lm_reference, LmOptions};
use gimbal_gym::learn::{Dataset, TrainReport};

type Train =
    fn(&mut Mlp, &Dataset, &LmOptions, fn(usize, f64, f64) -> ControlFlow<()>) -> gimbal_gym::Result<TrainReport>;

fn go(_: usize, _: f64, _: f64) -> ControlFlow<()> {
    ControlFlow::Continue(())
}

fn run(f: Train, data: &Dataset, opts: &LmOptions) -> (Mlp, TrainReport, f64) {
    let mut mlp = Mlp::new(&[6, 20, 20, 2], 0).unwrap();
    let t0 = Instant::now();
    let rep = f(&mut mlp, data, opts, go).unwrap();
    (mlp, rep, t0.elapsed().as_secs_f64())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The largest relative difference of the train and validation losses, iteration by iteration,
/// over the iterations both ran.
fn history_gap(a: &TrainReport, b: &TrainReport) -> f64 {
    a.history
        .iter()
        .zip(&b.history)
        .flat_map(|(x, y)| {
            [
                (x.train_loss - y.train_loss).abs() / y.train_loss.abs(),
                (x.val_loss - y.val_loss).abs() / y.val_loss.abs(),
            ]
        })
        .fold(0.0, f64::max)
}

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let iters: usize = arg(&args, "--iters", 5);
    let reps: usize = arg(&args, "--reps", 3);
    let only: String = arg(&args, "--only", String::new());
    let t0 = Instant::now();
    let data = generate(&DatasetConfig {
        decimate: 10,
        residual: ResidualKind::Measured,
        ..DatasetConfig::default()
    })
    .unwrap();
    println!(
        "data: {} samples x {} inputs ({:.2} s); network 6-20-20-2, {} parameters; {} threads",
        data.len(),
        data.n_in,
        t0.elapsed().as_secs_f64(),
        Mlp::new(&[6, 20, 20, 2], 0).unwrap().n_params(),
        std::env::var("RAYON_NUM_THREADS")
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
    );
    let opts = LmOptions {
        max_iter: iters,
        patience: usize::MAX,
        ..LmOptions::default()
    };
    let variants: [(&str, Train); 2] = [("reference", train_lm_reference), ("blocked", train_lm)];
    if !only.is_empty() {
        let Some((name, f)) = variants.iter().find(|(n, _)| *n == only) else {
            panic!("--only: expected reference or blocked, got {only}");
        };
        let (_, rep, s) = run(*f, &data, &opts);
        println!("{name}: {} iterations in {s:.3} s", rep.history.len());
        return;
    }
    let mut per_iter = Vec::new();
    let mut reports = Vec::new();
    for (name, f) in variants {
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..reps {
            let (mlp, rep, s) = run(f, &data, &opts);
            times.push(s / rep.history.len().max(1) as f64);
            last = Some((mlp, rep));
        }
        let t = median(times.clone());
        println!(
            "{name:<10} {t:.4} s per LM iteration (median of {reps} runs of {iters}: {:?})",
            times.iter().map(|t| format!("{t:.4}")).collect::<Vec<_>>()
        );
        per_iter.push(t);
        reports.extend(last);
    }
    println!("speed-up: {:.2}x", per_iter[0] / per_iter[1]);
    let (old, new) = (&reports[0].1, &reports[1].1);
    println!(
        "loss histories over {} iterations: largest relative difference {:.3e}; mu sequences equal: {}",
        old.history.len().min(new.history.len()),
        history_gap(new, old),
        old.history.iter().map(|e| e.mu).eq(new.history.iter().map(|e| e.mu))
    );
    // the blocked sums under 1 and 2 threads, to the bit
    let in_pool = |threads: usize| {
        let opts = LmOptions {
            num_threads: Some(threads),
            ..opts
        };
        run(train_lm, &data, &opts)
    };
    let (m1, r1, s1) = in_pool(1);
    let (m2, r2, s2) = in_pool(2);
    let bits = |m: &Mlp| m.params().iter().map(|p| p.to_bits()).collect::<Vec<_>>();
    println!(
        "blocked, 1 thread: {:.4} s/iter, 2 threads: {:.4} s/iter; weights and histories bitwise equal: {}",
        s1 / r1.history.len().max(1) as f64,
        s2 / r2.history.len().max(1) as f64,
        bits(&m1) == bits(&m2) && r1 == r2
    );
    if args.iter().any(|a| a == "--full") {
        let full = LmOptions::default();
        let (mo, ro, so) = run(train_lm_reference, &data, &full);
        let (mn, rn, sn) = run(train_lm, &data, &full);
        let w_gap = mo
            .params()
            .iter()
            .zip(mn.params())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let w_max = mo.params().iter().map(|a| a.abs()).fold(0.0, f64::max);
        for (name, r, s) in [("reference", &ro, so), ("blocked", &rn, sn)] {
            println!(
                "full, {name:<9}: {} iterations ({}), {s:.2} s, best validation loss {:.6e}",
                r.history.len(),
                r.stop_reason,
                r.best_val_loss
            );
        }
        let first_gap = |tol: f64| {
            rn.history
                .iter()
                .zip(&ro.history)
                .position(|(a, b)| {
                    (a.train_loss - b.train_loss).abs() > tol * b.train_loss
                        || (a.val_loss - b.val_loss).abs() > tol * b.val_loss
                })
                .map_or("never".to_string(), |i| format!("iteration {}", i + 1))
        };
        println!(
            "full: best validation losses differ by {:.3e} (relative); weights by {w_gap:.3e} (largest |w| {w_max:.3}); \
             histories first differ by > 1e-9 at {}, by > 1e-6 at {}",
            (rn.best_val_loss - ro.best_val_loss).abs() / ro.best_val_loss,
            first_gap(1e-9),
            first_gap(1e-6)
        );
    }
}
