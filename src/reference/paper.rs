//! The paper's named references (its Reference Sets, the tuning pulse, the bandwidth chirp of
//! Fig. 17, the input of Fig. 17(b) and the training sweep of Sec. IV-A), and what its Tables
//! II–III report on Reference Sets 1 and 5. Python reads both from here
//! (`gimbal_gym.reference`).

use super::{AxisReferences, Reference};
use crate::error::{GimbalError, Result};

/// The duration of the paper's training sweep, s (Sec. IV-A).
pub const TRAINING_SWEEP_S: f64 = 20.0;

/// The names [`paper_reference`] knows.
pub const PAPER_REFERENCES: [&str; 5] = ["set", "tuning_pulse", "chirp", "fig17b", "training_sweep"];

impl AxisReferences {
    /// Reference Set `k` of the paper (k = 1..5): 5° azimuth sine and 5° elevation cosine at k Hz.
    pub fn paper_set(k: u32) -> Self {
        let a = 5f64.to_radians();
        Self {
            azimuth: Reference::sine(a, k as f64),
            elevation: Reference::cosine(a, k as f64),
        }
    }

    /// The paper's tuning input on both axes: ±3°, 2 s period, 50% duty.
    pub fn tuning_pulse() -> Self {
        Self {
            azimuth: Reference::tuning_pulse(),
            elevation: Reference::tuning_pulse(),
        }
    }

    /// The bandwidth chirp of Fig. 17 on both axes: 1°, 0 -> 20 Hz in 10 s (a sine on both).
    pub fn paper_chirp() -> Self {
        let c = Reference::Chirp {
            amplitude: 1f64.to_radians(),
            f0: 0.0,
            f1: 20.0,
            duration: 10.0,
            cosine: false,
        };
        Self {
            azimuth: c.clone(),
            elevation: c,
        }
    }

    /// The input of Fig. 17(b) on both axes: 1° at 5 Hz, an azimuth sine and an elevation cosine
    /// (as the Reference Sets pair them; the paper shows the azimuth only).
    pub fn paper_fig17b() -> Self {
        let a = 1f64.to_radians();
        Self {
            azimuth: Reference::sine(a, 5.0),
            elevation: Reference::cosine(a, 5.0),
        }
    }

    /// The paper's training sweep: 30°→1° azimuth (sine), 15°→1° elevation (cosine, as the
    /// reference sets), 0.5→5 Hz over `duration` s.
    pub fn training_sweep(duration: f64) -> Self {
        let sweep = |deg: f64, cosine| Reference::Sweep {
            amp_start: deg.to_radians(),
            amp_end: 1f64.to_radians(),
            f0: 0.5,
            f1: 5.0,
            duration,
            cosine,
        };
        Self {
            azimuth: sweep(30.0, false),
            elevation: sweep(15.0, true),
        }
    }
}

/// The paper's reference `name` (one of [`PAPER_REFERENCES`]): `"set"` takes the set's number
/// `arg` (1 to 5), `"training_sweep"` its duration `arg` in s (default [`TRAINING_SWEEP_S`]); the
/// others take none.
pub fn paper_reference(name: &str, arg: Option<f64>) -> Result<AxisReferences> {
    let none = |r: AxisReferences| match arg {
        None => Ok(r),
        Some(_) => Err(GimbalError::config(name, "takes no argument")),
    };
    match name {
        "set" => match arg {
            Some(k) if [1.0, 2.0, 3.0, 4.0, 5.0].contains(&k) => Ok(AxisReferences::paper_set(k as u32)),
            _ => Err(GimbalError::config(
                "set",
                format!(
                    "reference set must be 1..5, got {}",
                    arg.map_or("none".into(), |k| k.to_string())
                ),
            )),
        },
        "tuning_pulse" => none(AxisReferences::tuning_pulse()),
        "chirp" => none(AxisReferences::paper_chirp()),
        "fig17b" => none(AxisReferences::paper_fig17b()),
        "training_sweep" => {
            let d = arg.unwrap_or(TRAINING_SWEEP_S);
            if !(d.is_finite() && d > 0.0) {
                return Err(GimbalError::config(
                    "duration",
                    format!("must be finite and > 0 s, got {d}"),
                ));
            }
            Ok(AxisReferences::training_sweep(d))
        }
        other => Err(GimbalError::config(
            "reference",
            format!(
                "unknown paper reference {other:?}; expected one of {}",
                PAPER_REFERENCES.join(", ")
            ),
        )),
    }
}

/// One cell pair of the paper's Tables II–III: a controller's percent decrease of the azimuth's
/// mean tracking error and peak error with respect to the PID on a Reference Set (positive =
/// better than the PID).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperDecrease {
    /// The table: "II" (Reference Set 1) or "III" (Reference Set 5).
    pub table: &'static str,
    /// The Reference Set.
    pub set: u32,
    /// The controller, by its name in the benchmark's tables: "pid+mlp", "adrc" or "inverse".
    pub controller: &'static str,
    /// Percent decrease of the mean absolute tracking error, %.
    pub mean_pct: f64,
    /// Percent decrease of the peak error, %.
    pub peak_pct: f64,
}

const fn decrease(
    table: &'static str,
    set: u32,
    controller: &'static str,
    mean_pct: f64,
    peak_pct: f64,
) -> PaperDecrease {
    PaperDecrease {
        table,
        set,
        controller,
        mean_pct,
        peak_pct,
    }
}

/// The paper's Tables II (Reference Set 1) and III (Reference Set 5), as printed. (Table III's
/// Inverse Model row repeats Table II's digit for digit.)
pub const PAPER_TABLES: [PaperDecrease; 6] = [
    decrease("II", 1, "pid+mlp", 44.3, 97.65),
    decrease("II", 1, "adrc", 44.2, 88.13),
    decrease("II", 1, "inverse", 31.54, 60.57),
    decrease("III", 5, "pid+mlp", 14.25, 54.5),
    decrease("III", 5, "adrc", -246.48, 15.8),
    decrease("III", 5, "inverse", 31.54, 60.57),
];
