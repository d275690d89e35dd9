//! Tune the PID or ADRC defaults on the paper's tuning pulse and print the JSON result.
//! `cargo run --release --example tune -- pid 400` (the Python CLI `gimbal-gym tune` does the same).
use gimbal_gym::control::tune::{start_for, tune, TuningProblem, DEFAULT_EVALUATIONS};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(String::as_str).unwrap_or("pid");
    let evals: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(DEFAULT_EVALUATIONS);
    let problem = TuningProblem::default();
    let start = start_for(name).expect("controller");
    let r = tune(&problem, &start, evals, |n, c| {
        if n % 50 < 8 {
            eprintln!("{n:>5} evaluations, cost {c:.5}")
        }
        std::ops::ControlFlow::Continue(())
    })
    .expect("tune");
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
}
