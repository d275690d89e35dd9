//! A fixed workload for profilers (e.g. `valgrind --tool=callgrind`): 2000 batch steps of 16
//! Compensation-v0 envs (randomization "paper") on one thread.
use gimbal_gym::batch::{AutoReset, Batch, Outputs};
use gimbal_gym::task::{TaskConfig, TaskKind};

fn main() {
    let cfg = TaskConfig::for_task(TaskKind::Compensation);
    let n = 16;
    let mut b = Batch::new(&cfg, n, AutoReset::NextStep, Some(1)).unwrap();
    let mut out = Outputs::new(n, b.obs_dim());
    b.reset(Some(0), None, &mut out.view()).unwrap();
    let a = vec![0.0; 2 * n];
    for _ in 0..2000 {
        b.step(&a, &mut out.view()).unwrap();
    }
    println!("{}", out.reward.iter().sum::<f64>());
}
