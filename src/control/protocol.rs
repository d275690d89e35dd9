//! The reproduction protocol (docs/PROTOCOL.md) as data: `presets/protocol.json`, written by hand
//! and committed before any prediction ran. This module reads the parts the calibration
//! ([`crate::control::calibrate`]) executes: the search grids, the targets and their tolerances,
//! the peak-metric candidates and the ADRC's grid. The bands of the predictions are read by the
//! reproduction (Python, `gimbal_agents.experiments.protocol`) from the same file.

use std::sync::OnceLock;

use serde::Deserialize;

use crate::error::{GimbalError, Result};
use crate::metrics::PeakMetric;

/// The ids of the protocol's targets, in its order (the calibration measures each: `calibrate::measures`).
pub const TARGET_IDS: [&str; 5] = [
    "fig17a_gain",
    "fig17a_bw",
    "fig17b_pid",
    "table2_inverse_mean",
    "fig16_pid",
];

/// The protocol file, as shipped.
pub const PROTOCOL_JSON: &str = include_str!("presets/protocol.json");

/// A log-spaced axis of a grid: `[first, last, points]`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Geomspace {
    /// `[first, last, points]`.
    pub geomspace: (f64, f64, usize),
}

impl Geomspace {
    /// The grid's values, first to last.
    pub fn values(&self) -> Vec<f64> {
        let (a, b, n) = self.geomspace;
        geomspace(a, b, n)
    }
}

/// `n` log-spaced values from `a` to `b` (both included; `[a]` for `n = 1`).
pub fn geomspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![a],
        _ => {
            let (la, lb) = (a.ln(), b.ln());
            (0..n)
                .map(|k| (la + (lb - la) * k as f64 / (n - 1) as f64).exp())
                .collect()
        }
    }
}

/// Stage 1 of the PID search: a coarse grid.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Stage1 {
    /// Position-loop gain, 1/s.
    pub kp: Geomspace,
    /// Rate-loop gain, 1/s.
    pub kv: Geomspace,
    /// Rate-loop integral gains, 1/s^2.
    pub ki: Vec<f64>,
}

/// Stage 2: a fine grid around the stage-1 point with the least miss.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Stage2 {
    /// Half-width of the box, in stage-1 grid steps of `kp` and `kv`.
    pub steps: usize,
    /// Points per axis (`kp`, `kv`) in the box.
    pub points: usize,
    /// Rate-loop integral gains, 1/s^2.
    pub ki: Vec<f64>,
}

/// The PID fit.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct FitSpec {
    /// `feedback` and/or `feedforward`.
    pub structures: Vec<String>,
    /// The coarse grid.
    pub stage1: Stage1,
    /// The fine grid.
    pub stage2: Stage2,
}

/// How a target enters the admissibility test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetRole {
    /// Every admissible point meets it.
    Admissibility,
    /// It joins the test only if some point meets it together with the others.
    AdmissibilityIfCompatible,
}

/// A calibration target.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct TargetSpec {
    /// `fig17a_gain`, `fig17a_bw`, `fig17b_pid`, `table2_inverse_mean`, `fig16_pid`.
    pub id: String,
    /// Where the paper gives it.
    pub source: String,
    /// What is measured.
    pub what: String,
    /// The paper's figure.
    pub paper: f64,
    /// Half-width of the accepted interval, in `unit`.
    pub tolerance: f64,
    /// `gain`, `Hz`, `deg` or `%`.
    pub unit: String,
    /// How it enters admissibility.
    pub role: TargetRole,
}

impl TargetSpec {
    /// `(ours - paper) / tolerance`.
    pub fn normalized_miss(&self, ours: f64) -> f64 {
        (ours - self.paper) / self.tolerance
    }
    /// Whether `ours` lies within the tolerance.
    pub fn met(&self, ours: Option<f64>) -> bool {
        ours.is_some_and(|v| v.is_finite() && (v - self.paper).abs() <= self.tolerance)
    }
}

/// The figure that picks the peak metric.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct PeakChooser {
    /// The paper's figure (Table II's Inverse Model peak decrease, %).
    pub paper: f64,
}

/// One candidate's id.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct PeakCandidate {
    /// [`PeakMetric::id`].
    pub id: String,
}

/// The peak metric's candidates and chooser.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct PeakMetricSpec {
    /// The chooser.
    pub chooser: PeakChooser,
    /// The candidates.
    pub candidates: Vec<PeakCandidate>,
}

impl PeakMetricSpec {
    /// The candidates as metrics (an unknown id is an error naming it).
    pub fn metrics(&self) -> Result<Vec<PeakMetric>> {
        self.candidates
            .iter()
            .map(|c| {
                PeakMetric::parse(&c.id).ok_or_else(|| {
                    GimbalError::config("protocol.peak_metric.candidates", format!("unknown metric {:?}", c.id))
                })
            })
            .collect()
    }
}

/// The ADRC's grid.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct AdrcGrid {
    /// Controller bandwidth, rad/s.
    pub wc: Geomspace,
    /// Observer bandwidth over the controller's.
    pub wo_over_wc: Vec<f64>,
}

/// The ADRC's tuning.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct AdrcSpec {
    /// The grid.
    pub grid: AdrcGrid,
    /// Evaluations of the grid (its size).
    pub budget_evaluations: usize,
    /// Factors of the chosen observer bandwidth that the report sweeps.
    pub observer_sweep: Vec<f64>,
}

/// The parts of the protocol the calibration executes.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct Protocol {
    /// The PID fit.
    pub fit: FitSpec,
    /// The targets.
    pub targets: Vec<TargetSpec>,
    /// The peak metric.
    pub peak_metric: PeakMetricSpec,
    /// The ADRC.
    pub adrc: AdrcSpec,
}

impl Protocol {
    /// The target `id`.
    pub fn target(&self, id: &str) -> Result<&TargetSpec> {
        self.targets
            .iter()
            .find(|t| t.id == id)
            .ok_or_else(|| GimbalError::config("protocol.targets", format!("no target {id:?}")))
    }

    fn validate(&self) -> Result<()> {
        for t in &self.targets {
            if !(t.paper.is_finite() && t.tolerance.is_finite() && t.tolerance > 0.0) {
                return Err(GimbalError::config(
                    format!("protocol.targets.{}", t.id),
                    "paper and tolerance must be finite, tolerance > 0",
                ));
            }
        }
        for id in TARGET_IDS {
            self.target(id)?;
        }
        self.peak_metric.metrics()?;
        if self.adrc.budget_evaluations != self.adrc.grid.wc.geomspace.2 * self.adrc.grid.wo_over_wc.len() {
            return Err(GimbalError::config(
                "protocol.adrc.budget_evaluations",
                "must equal the grid's size",
            ));
        }
        Ok(())
    }
}

/// The shipped protocol, parsed and validated once.
pub fn protocol() -> Result<&'static Protocol> {
    static PROTOCOL: OnceLock<std::result::Result<Protocol, String>> = OnceLock::new();
    PROTOCOL
        .get_or_init(|| {
            let p: Protocol = serde_json::from_str(PROTOCOL_JSON).map_err(|e| e.to_string())?;
            p.validate().map_err(|e| e.to_string())?;
            Ok(p)
        })
        .as_ref()
        .map_err(|e| GimbalError::config("protocol", e.clone()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_protocol_parses_and_validates() {
        let p = protocol().unwrap();
        assert_eq!(p.targets.len(), 5);
        assert_eq!(p.peak_metric.metrics().unwrap(), PeakMetric::ALL.to_vec());
        assert_eq!(
            p.target("fig16_pid").unwrap().role,
            TargetRole::AdmissibilityIfCompatible
        );
        assert_eq!(p.fit.stage1.kp.values().len(), 20);
    }

    #[test]
    fn geomspace_ends_and_steps() {
        let v = geomspace(10.0, 1000.0, 3);
        assert!((v[0] - 10.0).abs() < 1e-12 && (v[1] - 100.0).abs() < 1e-9 && (v[2] - 1000.0).abs() < 1e-9);
        assert_eq!(geomspace(2.0, 5.0, 1), vec![2.0]);
        assert!(geomspace(2.0, 5.0, 0).is_empty());
    }
}
