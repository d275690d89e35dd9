//! The PID fit of the reproduction protocol (docs/PROTOCOL.md, "Fitted, and to what"): a
//! deterministic two-stage grid per structure, the admissible set, its three members and the
//! peak metric that the Inverse Model's Table II figure picks.

use std::collections::BTreeMap;
use std::ops::ControlFlow;

use serde::{Deserialize, Serialize};

use super::measures::{measure, ElevationWaveform, Measured};
use crate::control::protocol::{geomspace, Protocol, TargetRole};
use crate::control::tune::TuningProblem;
use crate::control::PidConfig;
use crate::error::{GimbalError, Result};

/// The miss of a target that could not be measured (a failed run, a chirp that never fell to
/// −3 dB): far beyond any tolerance.
pub const UNMEASURED_MISS: f64 = 1e6;

/// One evaluated point of the search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridPoint {
    /// Position-loop gain, 1/s (both axes).
    pub kp: f64,
    /// Rate-loop gain, 1/s (both axes).
    pub kv: f64,
    /// Rate-loop integral gain, 1/s^2 (both axes).
    pub ki: f64,
    /// Reference feedforward (the structure).
    pub feedforward: bool,
    /// The targets measured on it.
    pub measured: Measured,
    /// `sum ((ours - paper) / tolerance)^2` over the targets of role `admissibility`.
    pub miss: f64,
}

impl GridPoint {
    /// Its PID configuration.
    pub fn config(&self) -> PidConfig {
        pid_config(self.kp, self.kv, self.ki, self.feedforward)
    }
}

/// The PID with gains `kp, kv, ki` on both axes (`kd = 0`; the elevation loop is the azimuth
/// loop per unit inertia) and the default limits.
pub fn pid_config(kp: f64, kv: f64, ki: f64, feedforward: bool) -> PidConfig {
    let g = crate::control::pid::PidAxis { kp, kv, ki, kd: 0.0 };
    PidConfig {
        azimuth: g,
        elevation: g,
        feedforward,
        ..PidConfig::default()
    }
}

fn miss(protocol: &Protocol, m: &Measured) -> f64 {
    protocol
        .targets
        .iter()
        .filter(|t| t.role == TargetRole::Admissibility)
        .map(|t| match m.target(&t.id) {
            Some(v) if v.is_finite() => t.normalized_miss(v).powi(2),
            _ => UNMEASURED_MISS,
        })
        .sum()
}

/// Whether `m` meets every target of role `admissibility`, and the `admissibility_if_compatible`
/// ones too when `with_compatible`.
pub fn admissible(protocol: &Protocol, m: &Measured, with_compatible: bool) -> bool {
    protocol
        .targets
        .iter()
        .filter(|t| t.role == TargetRole::Admissibility || with_compatible)
        .all(|t| t.met(m.target(&t.id)))
}

/// Evaluate the points `(kp, kv, ki)` of one structure; `progress(done)` after each.
fn evaluate(
    problem: &TuningProblem,
    protocol: &Protocol,
    waveform: ElevationWaveform,
    feedforward: bool,
    points: &[(f64, f64, f64)],
    progress: &mut dyn FnMut() -> ControlFlow<()>,
) -> Result<Vec<GridPoint>> {
    let mut out = Vec::with_capacity(points.len());
    for &(kp, kv, ki) in points {
        let measured = measure(problem, &pid_config(kp, kv, ki, feedforward), waveform)?;
        out.push(GridPoint {
            kp,
            kv,
            ki,
            feedforward,
            miss: miss(protocol, &measured),
            measured,
        });
        if progress().is_break() {
            return Err(GimbalError::config("progress", "the calibration was stopped"));
        }
    }
    Ok(out)
}

fn grid(kp: &[f64], kv: &[f64], ki: &[f64]) -> Vec<(f64, f64, f64)> {
    let mut v = Vec::with_capacity(kp.len() * kv.len() * ki.len());
    for &p in kp {
        for &d in kv {
            for &i in ki {
                v.push((p, d, i));
            }
        }
    }
    v
}

/// The fit of one structure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StructureFit {
    /// `feedback` or `feedforward`.
    pub structure: String,
    /// Points evaluated (both stages).
    pub evaluations: usize,
    /// The point of least miss (both stages).
    pub best: GridPoint,
    /// The admissible points (both stages), in the order evaluated.
    pub admissible: Vec<GridPoint>,
}

/// The points of both stages of one structure.
fn search_structure(
    problem: &TuningProblem,
    protocol: &Protocol,
    waveform: ElevationWaveform,
    feedforward: bool,
    progress: &mut dyn FnMut() -> ControlFlow<()>,
) -> Result<Vec<GridPoint>> {
    let s1 = &protocol.fit.stage1;
    let (kp1, kv1) = (s1.kp.values(), s1.kv.values());
    let mut points = evaluate(
        problem,
        protocol,
        waveform,
        feedforward,
        &grid(&kp1, &kv1, &s1.ki),
        progress,
    )?;
    let centre = least_miss(&points)?.clone();
    let s2 = &protocol.fit.stage2;
    let ratio = |g: &crate::control::protocol::Geomspace| {
        let (a, b, n) = g.geomspace;
        (b / a).powf(1.0 / (n.max(2) - 1) as f64)
    };
    let span = |x: f64, r: f64| {
        let f = r.powi(s2.steps as i32);
        geomspace(x / f, x * f, s2.points)
    };
    let stage2 = grid(&span(centre.kp, ratio(&s1.kp)), &span(centre.kv, ratio(&s1.kv)), &s2.ki);
    points.extend(evaluate(problem, protocol, waveform, feedforward, &stage2, progress)?);
    Ok(points)
}

fn least_miss(points: &[GridPoint]) -> Result<&GridPoint> {
    points
        .iter()
        .min_by(|a, b| a.miss.total_cmp(&b.miss))
        .ok_or_else(|| GimbalError::config("protocol.fit", "the grid is empty"))
}

/// The number of points [`fit_pid`] evaluates.
pub fn evaluations(protocol: &Protocol) -> usize {
    let (s1, s2) = (&protocol.fit.stage1, &protocol.fit.stage2);
    let per = s1.kp.geomspace.2 * s1.kv.geomspace.2 * s1.ki.len() + s2.points * s2.points * s2.ki.len();
    per * protocol.fit.structures.len()
}

/// A member of the admissible set that carries predictions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Member {
    /// `central`, `lowest_inverse_gain` or `highest_inverse_gain`.
    pub name: String,
    /// The point.
    pub point: GridPoint,
}

/// The peak metric the Inverse Model's Table II figure picked.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeakChoice {
    /// The chosen candidate's id.
    pub chosen: String,
    /// The paper's figure it was chosen by (%).
    pub paper: f64,
    /// Per candidate: the median over the admissible points of the Inverse Model's peak-error
    /// decrease on Set 1 (%).
    pub median_inverse_gain: BTreeMap<String, f64>,
}

/// The outcome of the PID fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PidFit {
    /// Per structure.
    pub structures: Vec<StructureFit>,
    /// The chosen structure (`feedback` or `feedforward`).
    pub structure: String,
    /// Whether any point met every target including Fig. 16 (then Fig. 16 is an admissibility
    /// target).
    pub fig16_compatible: bool,
    /// Whether the chosen structure has admissible points (otherwise the members are its point of
    /// least miss alone, which misses some tolerance).
    pub admissible: bool,
    /// The members carrying the predictions; the first is the central one.
    pub members: Vec<Member>,
    /// The peak metric.
    pub peak_metric: PeakChoice,
    /// Points evaluated.
    pub evaluations: usize,
}

impl PidFit {
    /// The central member's configuration (the paper regime's PID).
    pub fn central(&self) -> PidConfig {
        self.members[0].point.config()
    }
    /// The chosen structure's fit.
    pub fn chosen(&self) -> &StructureFit {
        let i = self.structures.iter().position(|s| s.structure == self.structure);
        &self.structures[i.unwrap_or(0)]
    }
}

/// The median of `v` (`None` if empty).
fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Run the protocol's PID fit (`progress(done, total)` after each evaluation; `Break` stops it
/// with an error).
pub fn fit_pid(
    problem: &TuningProblem,
    protocol: &Protocol,
    waveform: ElevationWaveform,
    mut progress: impl FnMut(usize, usize) -> ControlFlow<()>,
) -> Result<PidFit> {
    let total = evaluations(protocol);
    let mut done = 0;
    let mut tick = || {
        done += 1;
        progress(done, total)
    };
    let mut runs = Vec::new();
    for s in &protocol.fit.structures {
        let feedforward = match s.as_str() {
            "feedback" => false,
            "feedforward" => true,
            other => {
                return Err(GimbalError::config(
                    "protocol.fit.structures",
                    format!("unknown structure {other:?}; expected feedback or feedforward"),
                ))
            }
        };
        runs.push((
            s.clone(),
            search_structure(problem, protocol, waveform, feedforward, &mut tick)?,
        ));
    }
    let fig16_compatible = runs
        .iter()
        .any(|(_, pts)| pts.iter().any(|p| admissible(protocol, &p.measured, true)));
    let structures: Vec<StructureFit> = runs
        .iter()
        .map(|(name, pts)| {
            Ok(StructureFit {
                structure: name.clone(),
                evaluations: pts.len(),
                best: least_miss(pts)?.clone(),
                admissible: pts
                    .iter()
                    .filter(|p| admissible(protocol, &p.measured, fig16_compatible))
                    .cloned()
                    .collect(),
            })
        })
        .collect::<Result<_>>()?;
    let central = |s: &StructureFit| least_miss(&s.admissible).ok().cloned();
    let chosen = structures
        .iter()
        .filter_map(|s| central(s).map(|c| (s, c)))
        .min_by(|a, b| a.1.miss.total_cmp(&b.1.miss))
        .map(|(s, _)| s)
        .or_else(|| structures.iter().min_by(|a, b| a.best.miss.total_cmp(&b.best.miss)))
        .ok_or_else(|| GimbalError::config("protocol.fit.structures", "no structure to fit"))?;
    let is_admissible = !chosen.admissible.is_empty();
    let members = if is_admissible {
        let gain = |p: &GridPoint| p.measured.table2_inverse_mean.unwrap_or(f64::NAN);
        let lowest = chosen.admissible.iter().min_by(|a, b| gain(a).total_cmp(&gain(b)));
        let highest = chosen.admissible.iter().max_by(|a, b| gain(a).total_cmp(&gain(b)));
        let mut m = vec![Member {
            name: "central".into(),
            point: least_miss(&chosen.admissible)?.clone(),
        }];
        for (name, p) in [("lowest_inverse_gain", lowest), ("highest_inverse_gain", highest)] {
            if let Some(p) = p {
                m.push(Member {
                    name: name.into(),
                    point: p.clone(),
                });
            }
        }
        m
    } else {
        vec![Member {
            name: "central".into(),
            point: chosen.best.clone(),
        }]
    };
    let peak_metric = choose_peak_metric(protocol, chosen, &members)?;
    Ok(PidFit {
        structure: chosen.structure.clone(),
        structures,
        fig16_compatible,
        admissible: is_admissible,
        members,
        peak_metric,
        evaluations: done,
    })
}

/// The candidate whose median Inverse Model gain over the admissible points (the members when
/// none is admissible) is nearest the paper's figure.
fn choose_peak_metric(protocol: &Protocol, fit: &StructureFit, members: &[Member]) -> Result<PeakChoice> {
    let pts: Vec<&GridPoint> = if fit.admissible.is_empty() {
        members.iter().map(|m| &m.point).collect()
    } else {
        fit.admissible.iter().collect()
    };
    let paper = protocol.peak_metric.chooser.paper;
    let mut median_inverse_gain = BTreeMap::new();
    for m in protocol.peak_metric.metrics()? {
        let v: Vec<f64> = pts
            .iter()
            .filter_map(|p| p.measured.inverse_set1_peak_pct.get(m.id()).copied())
            .collect();
        if let Some(med) = median(v) {
            median_inverse_gain.insert(m.id().to_string(), med);
        }
    }
    let chosen = median_inverse_gain
        .iter()
        .min_by(|a, b| (a.1 - paper).abs().total_cmp(&(b.1 - paper).abs()))
        .map(|(k, _)| k.clone())
        .ok_or_else(|| GimbalError::config("protocol.peak_metric", "no candidate could be measured"))?;
    Ok(PeakChoice {
        chosen,
        paper,
        median_inverse_gain,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_empty() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(vec![]), None);
    }

    #[test]
    fn the_grid_size_is_what_fit_pid_evaluates() {
        let p = crate::control::protocol::protocol().unwrap();
        assert_eq!(evaluations(p), 2 * (20 * 20 * 4 + 15 * 15 * 6));
    }
}
