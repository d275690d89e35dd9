//! Train the paper-size compensator on the default sweep data set with Levenberg–Marquardt and
//! print the time and the losses (a benchmark of the 60 s target; not a timed test).
//! `cargo run --release --example train_compensator -- [decimate]`
use gimbal_gym::control::mlp::Mlp;
use gimbal_gym::learn::dataset::{generate, DatasetConfig};
use gimbal_gym::learn::lm::{train_lm, LmOptions};

fn main() {
    let decimate: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let t0 = std::time::Instant::now();
    let data = generate(&DatasetConfig {
        decimate,
        ..DatasetConfig::default()
    })
    .unwrap();
    let t_data = t0.elapsed().as_secs_f64();
    let mut mlp = Mlp::new(&[6, 20, 20, 2], 0).unwrap();
    let t1 = std::time::Instant::now();
    let rep = train_lm(&mut mlp, &data, &LmOptions::default(), |it, tl, vl| {
        eprintln!("iter {it:>3}: train {tl:.3e} val {vl:.3e}");
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    println!(
        "{{\"samples\": {}, \"data_s\": {t_data:.2}, \"train_s\": {:.2}, \"iterations\": {}, \"best_val_loss\": {:.4e}, \"stop\": \"{}\"}}",
        data.len(),
        t1.elapsed().as_secs_f64(),
        rep.history.len(),
        rep.best_val_loss,
        rep.stop_reason
    );
}
