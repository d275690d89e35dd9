//! Run the reproduction protocol's calibration (docs/PROTOCOL.md) and print the paper regime's
//! preset file it makes: `cargo run --release --example calibrate > src/control/presets/paper.json`
//! (`gimbal-gym tune --regime paper --out src/control/presets/paper.json` does the same).
use gimbal_gym::control::calibrate::{calibrate, presets_value, ElevationWaveform};
use gimbal_gym::control::tune::TuningProblem;

fn main() {
    let waveform = std::env::args()
        .nth(1)
        .map(|s| ElevationWaveform::parse(&s).expect("elevation: cosine, sine or zero"))
        .unwrap_or_default();
    let problem = TuningProblem::default();
    let t0 = std::time::Instant::now();
    let cal = calibrate(&problem, waveform, |n, total| {
        if n % 500 == 0 || n == total {
            eprintln!("{n:>5} / {total} evaluations, {:.1} s", t0.elapsed().as_secs_f64());
        }
        std::ops::ControlFlow::Continue(())
    })
    .expect("calibrate");
    println!("{}", serde_json::to_string_pretty(&presets_value(&cal)).unwrap());
}
