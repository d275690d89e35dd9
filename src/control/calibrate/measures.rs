//! The calibration targets of the reproduction protocol (docs/PROTOCOL.md), measured on a PID
//! configuration: the experiments that measure them, how each is read, and the Inverse Model's
//! peak-error decrease under every candidate peak metric (the figure that picks the metric).
//!
//! | id | experiment (both axes driven) | read |
//! |---|---|---|
//! | `fig17a_gain` | the chirp: 1° azimuth sine chirp 0→20 Hz in 10 s, 1° elevation chirp of the protocol's waveform, 4 s | the azimuth gain at 5 Hz (one-cycle sine fits, [`crate::metrics::frequency_response`], interpolated linearly) |
//! | `fig17a_bw` | the same run | its lowest −3 dB frequency, Hz ([`crate::metrics::bandwidth`]) |
//! | `fig17b_pid` | 1°@5 Hz, azimuth sine, 3 s | max \|azimuth\| over t ≥ 1 s, deg |
//! | `table2_inverse_mean` | Reference Set 1 (5°@1 Hz), 3 s, PID and Inverse Model | the percent decrease of the azimuth's mean \|error\| over the run |
//! | `fig16_pid` | Reference Set 1, PID | max \|azimuth\| over t ≥ 1 s, deg; beside it the first peak from rest (zero state, t < 0.5 s) |
//!
//! Every run starts on the reference (but the first peak from rest) on the problem's plant with
//! noise seed 0.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::control::closed_loop::{run, run_from, Trace};
use crate::control::tune::TuningProblem;
use crate::control::{ControllerConfig, InverseCompConfig, PidConfig};
use crate::error::{GimbalError, Result};
use crate::math::State;
use crate::metrics::{bandwidth, frequency_response, percent_decrease, tracking, PeakMetric};
use crate::plant::Plant;
use crate::reference::{AxisReferences, Reference};
use crate::seed::{key, Stream};

/// The elevation reference that goes with an azimuth sine (the protocol fixes `cosine`; the
/// others measure its sensitivity).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ElevationWaveform {
    /// In quadrature with the azimuth (the paper's Reference Sets and examples).
    #[default]
    Cosine,
    /// In phase with the azimuth.
    Sine,
    /// The elevation held at zero.
    Zero,
}

impl ElevationWaveform {
    /// Every waveform, the protocol's first.
    pub const ALL: [ElevationWaveform; 3] = [Self::Cosine, Self::Sine, Self::Zero];

    /// `cosine`, `sine` or `zero`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cosine => "cosine",
            Self::Sine => "sine",
            Self::Zero => "zero",
        }
    }

    /// Parse a name, naming the field `elevation` otherwise.
    pub fn parse(s: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|w| w.name() == s).ok_or_else(|| {
            GimbalError::config(
                "elevation",
                format!("unknown elevation waveform {s:?}; expected cosine, sine or zero"),
            )
        })
    }

    /// `amplitude` (rad) at `freq_hz` on the azimuth (a sine) and this waveform on the elevation.
    pub fn sinusoid(self, amplitude: f64, freq_hz: f64) -> AxisReferences {
        AxisReferences {
            azimuth: Reference::sine(amplitude, freq_hz),
            elevation: match self {
                Self::Cosine => Reference::cosine(amplitude, freq_hz),
                Self::Sine => Reference::sine(amplitude, freq_hz),
                Self::Zero => Reference::sine(0.0, freq_hz),
            },
        }
    }

    /// The protocol's chirp: `amplitude` (rad), 0 → 20 Hz in 10 s, an azimuth sine chirp and the
    /// elevation of this waveform.
    pub fn chirp(self, amplitude: f64) -> AxisReferences {
        let c = |amplitude: f64, cosine: bool| Reference::Chirp {
            amplitude,
            f0: 0.0,
            f1: 20.0,
            duration: 10.0,
            cosine,
        };
        AxisReferences {
            azimuth: c(amplitude, false),
            elevation: match self {
                Self::Cosine => c(amplitude, true),
                Self::Sine => c(amplitude, false),
                Self::Zero => c(0.0, false),
            },
        }
    }
}

/// Seconds after which a run is in steady state (one period of Reference Set 1).
pub const STEADY_FROM_S: f64 = 1.0;
/// Duration of the chirp runs, s (past 5 Hz and the −3 dB points the targets read).
pub const CHIRP_RUN_S: f64 = 4.0;
/// Duration of the sine runs, s.
pub const SINE_RUN_S: f64 = 3.0;
/// Window of the first peak from rest, s (Reference Set 1's first peak is at 0.25 s).
pub const FIRST_PEAK_S: f64 = 0.5;

/// The calibration targets and the peak-metric evidence of one PID configuration.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// Azimuth chirp gain at 5 Hz.
    pub fig17a_gain: Option<f64>,
    /// Lowest −3 dB frequency of the azimuth chirp response, Hz.
    pub fig17a_bw: Option<f64>,
    /// Max |azimuth| over t ≥ 1 s on 1°@5 Hz, deg.
    pub fig17b_pid: Option<f64>,
    /// The Inverse Model's mean-error decrease on Set 1, %.
    pub table2_inverse_mean: Option<f64>,
    /// Max |azimuth| over t ≥ 1 s on Set 1, deg.
    pub fig16_pid: Option<f64>,
    /// The first peak from rest on Set 1, deg.
    pub fig16_first_peak_from_rest: Option<f64>,
    /// The PID's Set 1 azimuth mean |error|, deg.
    pub pid_set1_mean_deg: Option<f64>,
    /// Per peak-metric candidate: the PID's Set 1 azimuth peak error, deg.
    pub pid_set1_peak_deg: BTreeMap<String, f64>,
    /// Per peak-metric candidate: the Inverse Model's percent decrease of it.
    pub inverse_set1_peak_pct: BTreeMap<String, f64>,
}

impl Measured {
    /// The value of target `id` (`None` if it could not be measured or `id` is unknown).
    pub fn target(&self, id: &str) -> Option<f64> {
        match id {
            "fig17a_gain" => self.fig17a_gain,
            "fig17a_bw" => self.fig17a_bw,
            "fig17b_pid" => self.fig17b_pid,
            "table2_inverse_mean" => self.table2_inverse_mean,
            "fig16_pid" => self.fig16_pid,
            _ => None,
        }
    }
}

fn closed_loop(problem: &TuningProblem, cfg: &ControllerConfig, refs: &AxisReferences, duration: f64) -> Result<Trace> {
    let mut c = cfg.build()?;
    let mut plant = Plant::new(problem.plant.clone(), key(0, 0, 0, Stream::Noise))?;
    run(&mut plant, c.as_mut(), refs, duration)
}

/// The gain of the chirp response `y` to `reference` at `freq_hz`, interpolated linearly between
/// the one-cycle points around it (`None` outside them).
pub fn chirp_gain_at(t: &[f64], y: &[f64], reference: &Reference, freq_hz: f64) -> Option<f64> {
    let pts = frequency_response(t, y, reference, 1.0);
    pts.windows(2)
        .find(|w| w[0].freq_hz <= freq_hz && w[1].freq_hz >= freq_hz)
        .map(|w| {
            let s = if w[1].freq_hz > w[0].freq_hz {
                (freq_hz - w[0].freq_hz) / (w[1].freq_hz - w[0].freq_hz)
            } else {
                0.0
            };
            w[0].gain + s * (w[1].gain - w[0].gain)
        })
}

/// Max |y| over `t >= from`, degrees (`None` without samples there).
pub fn reached_deg(t: &[f64], y: &[f64], from: f64) -> Option<f64> {
    t.iter()
        .zip(y)
        .filter(|(ti, _)| **ti >= from)
        .map(|(_, v)| v.abs())
        .reduce(f64::max)
        .map(f64::to_degrees)
}

fn peak_deg(m: PeakMetric, tr: &Trace, amplitude: f64, freq_hz: f64) -> Option<f64> {
    let r: Vec<f64> = tr.reference.iter().map(|r| r[0].pos).collect();
    m.value(&tr.t, &r, &tr.angle(0), amplitude, freq_hz, STEADY_FROM_S)
        .map(f64::to_degrees)
}

fn mean_abs_deg(tr: &Trace, axis: usize) -> f64 {
    tracking(&tr.error(axis)).mean_abs.to_degrees()
}

/// Measure every target of `pid` on `problem`'s plant, the elevation reference of `waveform`.
pub fn measure(problem: &TuningProblem, pid: &PidConfig, waveform: ElevationWaveform) -> Result<Measured> {
    let p = ControllerConfig::Pid(pid.clone());
    let inverse = ControllerConfig::Inverse(InverseCompConfig {
        pid: pid.clone(),
        ..InverseCompConfig::default()
    });
    let deg = f64::to_radians;
    let mut out = Measured::default();
    let chirp = waveform.chirp(deg(1.0));
    if let Ok(tr) = closed_loop(problem, &p, &chirp, CHIRP_RUN_S) {
        let y = tr.angle(0);
        out.fig17a_gain = chirp_gain_at(&tr.t, &y, &chirp.azimuth, 5.0);
        out.fig17a_bw = bandwidth(&frequency_response(&tr.t, &y, &chirp.azimuth, 1.0));
    }
    if let Ok(tr) = closed_loop(problem, &p, &waveform.sinusoid(deg(1.0), 5.0), SINE_RUN_S) {
        out.fig17b_pid = reached_deg(&tr.t, &tr.angle(0), STEADY_FROM_S);
    }
    let set1 = waveform.sinusoid(deg(5.0), 1.0);
    let pid_run = closed_loop(problem, &p, &set1, SINE_RUN_S).ok();
    let inv_run = closed_loop(problem, &inverse, &set1, SINE_RUN_S).ok();
    if let Some(tr) = &pid_run {
        out.fig16_pid = reached_deg(&tr.t, &tr.angle(0), STEADY_FROM_S);
        out.pid_set1_mean_deg = Some(mean_abs_deg(tr, 0));
    }
    if let (Some(pr), Some(ir)) = (&pid_run, &inv_run) {
        out.table2_inverse_mean = Some(percent_decrease(mean_abs_deg(pr, 0), mean_abs_deg(ir, 0)));
        for m in PeakMetric::ALL {
            if let (Some(b), Some(v)) = (peak_deg(m, pr, deg(5.0), 1.0), peak_deg(m, ir, deg(5.0), 1.0)) {
                out.pid_set1_peak_deg.insert(m.id().into(), b);
                let pct = percent_decrease(b, v);
                if pct.is_finite() {
                    out.inverse_set1_peak_pct.insert(m.id().into(), pct);
                }
            }
        }
    }
    let mut c = p.build()?;
    let mut plant = Plant::new(problem.plant.clone(), key(0, 0, 0, Stream::Noise))?;
    if let Ok(tr) = run_from(&mut plant, c.as_mut(), &set1, FIRST_PEAK_S, State::default()) {
        out.fig16_first_peak_from_rest = reached_deg(&tr.t, &tr.angle(0), 0.0);
    }
    for v in [
        &mut out.fig17a_gain,
        &mut out.fig17a_bw,
        &mut out.fig17b_pid,
        &mut out.table2_inverse_mean,
    ] {
        if v.is_some_and(|x| !x.is_finite()) {
            *v = None;
        }
    }
    Ok(out)
}
