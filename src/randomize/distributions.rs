//! The distributions of one scalar ([`Dist`]): their JSON form (a number, a list of per-env
//! values, or a `{"dist": ...}` object), validation and sampling, with the truncated normal
//! sampled exactly by the inverse CDF (`normal_cdf`, `normal_quantile`).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::config::num;
use crate::error::{GimbalError, Result};

/// A distribution of one scalar.
#[derive(Clone, Debug, PartialEq)]
pub enum Dist {
    /// Always `value`.
    Fixed(f64),
    /// Uniform on `[low, high]`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Normal.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (>= 0).
        std: f64,
    },
    /// Normal restricted to `[low, high]`, sampled exactly by the inverse CDF.
    TruncatedNormal {
        /// Mean.
        mean: f64,
        /// Standard deviation (> 0).
        std: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// `exp(uniform(ln low, ln high))`, `0 < low <= high`.
    LogUniform {
        /// Lower bound (> 0).
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Exact per-env values: env `i` takes `values[i % len]`.
    PerEnv(Vec<f64>),
}

impl Default for Dist {
    fn default() -> Self {
        Dist::Fixed(0.0)
    }
}

impl Dist {
    /// The smallest value a sample can take (`-inf` for the normal).
    pub fn min_value(&self) -> f64 {
        match self {
            Dist::Fixed(v) => *v,
            Dist::Uniform { low, .. } | Dist::TruncatedNormal { low, .. } | Dist::LogUniform { low, .. } => *low,
            Dist::Normal { std, mean } if *std == 0.0 => *mean,
            Dist::Normal { .. } => f64::NEG_INFINITY,
            Dist::PerEnv(v) => v.iter().copied().fold(f64::INFINITY, f64::min),
        }
    }

    /// The largest value a sample can take (`inf` for the normal).
    pub fn max_value(&self) -> f64 {
        match self {
            Dist::Fixed(v) => *v,
            Dist::Uniform { high, .. } | Dist::TruncatedNormal { high, .. } | Dist::LogUniform { high, .. } => *high,
            Dist::Normal { .. } => f64::INFINITY,
            Dist::PerEnv(v) => v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

impl Dist {
    /// Parse from JSON, naming `field` in errors.
    pub fn from_value(v: &Value, field: &str) -> Result<Self> {
        let d = match v {
            Value::Number(n) => Dist::Fixed(n.as_f64().unwrap_or(f64::NAN)),
            Value::Array(items) => {
                let mut vals = Vec::with_capacity(items.len());
                for (i, it) in items.iter().enumerate() {
                    vals.push(
                        it.as_f64()
                            .ok_or_else(|| GimbalError::config(format!("{field}[{i}]"), "must be a number"))?,
                    );
                }
                Dist::PerEnv(vals)
            }
            Value::Object(m) => {
                let kind = m.get("dist").and_then(Value::as_str).ok_or_else(|| {
                    GimbalError::config(
                        format!("{field}.dist"),
                        "missing; one of fixed, uniform, normal, truncated_normal, log_uniform",
                    )
                })?;
                let allowed: &[&str] = match kind {
                    "fixed" => &["dist", "value"],
                    "uniform" | "log_uniform" => &["dist", "low", "high"],
                    "normal" => &["dist", "mean", "std"],
                    "truncated_normal" => &["dist", "mean", "std", "low", "high"],
                    other => {
                        return Err(GimbalError::config(
                            format!("{field}.dist"),
                            format!("unknown distribution {other:?}; expected fixed, uniform, normal, truncated_normal or log_uniform"),
                        ))
                    }
                };
                if let Some(k) = m.keys().find(|k| !allowed.contains(&k.as_str())) {
                    return Err(GimbalError::config(
                        format!("{field}.{k}"),
                        format!("unknown key for a {kind} distribution"),
                    ));
                }
                match kind {
                    "fixed" => Dist::Fixed(num(m, "value", field)?),
                    "uniform" => Dist::Uniform {
                        low: num(m, "low", field)?,
                        high: num(m, "high", field)?,
                    },
                    "log_uniform" => Dist::LogUniform {
                        low: num(m, "low", field)?,
                        high: num(m, "high", field)?,
                    },
                    "normal" => Dist::Normal {
                        mean: num(m, "mean", field)?,
                        std: num(m, "std", field)?,
                    },
                    _ => Dist::TruncatedNormal {
                        mean: num(m, "mean", field)?,
                        std: num(m, "std", field)?,
                        low: num(m, "low", field)?,
                        high: num(m, "high", field)?,
                    },
                }
            }
            _ => {
                return Err(GimbalError::config(
                    field,
                    "must be a number, a list of per-env values or a {\"dist\": ...} object",
                ))
            }
        };
        d.validate(field)?;
        Ok(d)
    }

    /// The JSON form.
    pub fn to_value(&self) -> Value {
        use serde_json::json;
        match self {
            Dist::Fixed(v) => json!(v),
            Dist::Uniform { low, high } => json!({"dist": "uniform", "low": low, "high": high}),
            Dist::Normal { mean, std } => json!({"dist": "normal", "mean": mean, "std": std}),
            Dist::TruncatedNormal { mean, std, low, high } => {
                json!({"dist": "truncated_normal", "mean": mean, "std": std, "low": low, "high": high})
            }
            Dist::LogUniform { low, high } => json!({"dist": "log_uniform", "low": low, "high": high}),
            Dist::PerEnv(v) => json!(v),
        }
    }

    /// Check the parameters.
    pub fn validate(&self, field: &str) -> Result<()> {
        let fin = |v: f64, k: &str| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(GimbalError::config(format!("{field}.{k}"), "must be finite"))
            }
        };
        let ordered = |low: f64, high: f64| {
            if low > high {
                Err(GimbalError::config(
                    format!("{field}.low"),
                    format!("low ({low}) > high ({high})"),
                ))
            } else {
                Ok(())
            }
        };
        match self {
            Dist::Fixed(v) => fin(*v, "value"),
            Dist::Uniform { low, high } => {
                fin(*low, "low")?;
                fin(*high, "high")?;
                ordered(*low, *high)
            }
            Dist::LogUniform { low, high } => {
                fin(*low, "low")?;
                fin(*high, "high")?;
                if *low <= 0.0 {
                    return Err(GimbalError::config(format!("{field}.low"), "log_uniform needs low > 0"));
                }
                ordered(*low, *high)
            }
            Dist::Normal { mean, std } => {
                fin(*mean, "mean")?;
                fin(*std, "std")?;
                if *std < 0.0 {
                    return Err(GimbalError::config(
                        format!("{field}.std"),
                        format!("must be >= 0, got {std}"),
                    ));
                }
                Ok(())
            }
            Dist::TruncatedNormal { mean, std, low, high } => {
                for (v, k) in [(mean, "mean"), (std, "std"), (low, "low"), (high, "high")] {
                    fin(*v, k)?;
                }
                if *std <= 0.0 {
                    return Err(GimbalError::config(
                        format!("{field}.std"),
                        format!("must be > 0, got {std}"),
                    ));
                }
                if low >= high {
                    return Err(GimbalError::config(
                        format!("{field}.low"),
                        format!("low ({low}) >= high ({high})"),
                    ));
                }
                // the normal CDF underflows about 37 std out; keep well inside
                if (*low - mean) / std > 30.0 || (mean - *high) / std > 30.0 {
                    return Err(GimbalError::config(
                        format!("{field}.mean"),
                        "the interval [low, high] lies more than 30 std from the mean",
                    ));
                }
                Ok(())
            }
            Dist::PerEnv(v) => {
                if v.is_empty() {
                    return Err(GimbalError::config(field, "a per-env list needs at least one value"));
                }
                if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                    return Err(GimbalError::config(format!("{field}[{i}]"), "must be finite"));
                }
                Ok(())
            }
        }
    }

    /// Draw one value for env `env_index`.
    pub fn sample(&self, rng: &mut ChaCha8Rng, env_index: u64) -> f64 {
        match self {
            Dist::Fixed(v) => *v,
            Dist::Uniform { low, high } => low + (high - low) * rng.random::<f64>(),
            Dist::LogUniform { low, high } => (low.ln() + (high.ln() - low.ln()) * rng.random::<f64>()).exp(),
            Dist::Normal { mean, std } => {
                let n: f64 = rng.sample(StandardNormal);
                mean + std * n
            }
            Dist::TruncatedNormal { mean, std, low, high } => {
                let u: f64 = rng.random();
                (mean + std * truncated_standard_normal((low - mean) / std, (high - mean) / std, u)).clamp(*low, *high)
            }
            Dist::PerEnv(v) => v[(env_index % v.len() as u64) as usize],
        }
    }

    /// True when it never varies.
    pub fn is_fixed_at(&self, x: f64) -> bool {
        matches!(self, Dist::Fixed(v) if *v == x)
    }
}

/// The standard normal CDF `Phi(x) = erfc(-x / sqrt 2) / 2`, accurate in the lower tail.
fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x * std::f64::consts::FRAC_1_SQRT_2)
}

/// The inverse of [`normal_cdf`] for `p` in (0, 1): Acklam's rational approximation (relative
/// error 1.2e-9) refined by one Halley step on `normal_cdf`, which brings it to round-off.
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // Halley: e = Phi(x) - p, u = e sqrt(2 pi) exp(x^2 / 2)
    let e = normal_cdf(x) - p;
    let u = e * (std::f64::consts::TAU).sqrt() * (0.5 * x * x).exp();
    x - u / (1.0 + 0.5 * x * u)
}

/// A standard normal restricted to `[a, b]` (`a < b`), by the inverse CDF at `u` in [0, 1):
/// `Phi^-1(Phi(a) + u (Phi(b) - Phi(a)))`. An interval in the upper tail is mirrored into the
/// lower one, where `Phi` keeps its relative precision; an interval too narrow for the CDF to
/// resolve is sampled uniformly (the density is flat across it).
fn truncated_standard_normal(a: f64, b: f64, u: f64) -> f64 {
    if a > 0.0 {
        return -truncated_standard_normal(-b, -a, 1.0 - u);
    }
    let (pa, pb) = (normal_cdf(a), normal_cdf(b));
    let p = pa + u * (pb - pa);
    let x = if pb > pa && p > 0.0 && p < 1.0 {
        normal_quantile(p)
    } else {
        a + u * (b - a)
    };
    x.clamp(a, b)
}

impl Serialize for Dist {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.to_value().serialize(s)
    }
}

impl<'de> Deserialize<'de> for Dist {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = Value::deserialize(d)?;
        Dist::from_value(&v, "").map_err(|e| match e {
            GimbalError::InvalidConfig { field, reason } => serde::de::Error::custom(if field.is_empty() {
                reason
            } else {
                // from_json_named turns this marker into the field's full path
                format!(
                    "{}{}: {reason}",
                    crate::config::SUBFIELD_MARKER,
                    field.trim_start_matches('.')
                )
            }),
            e => serde::de::Error::custom(e.to_string()),
        })
    }
}

/// [`Dist::Fixed`] at `v`.
pub(crate) fn fixed(v: f64) -> Dist {
    Dist::Fixed(v)
}
/// [`Dist::Uniform`] on `[low, high]`.
pub(crate) fn uniform(low: f64, high: f64) -> Dist {
    Dist::Uniform { low, high }
}

#[cfg(test)]
mod truncated_normal_tests {
    use super::*;
    use crate::seed::{stream, Stream};

    /// The quantile inverts the CDF to round-off: to 1e-12 in the lower tail (where the sampler
    /// works), and above the median to the resolution of `p` itself near 1 (`eps / phi(x)`).
    #[test]
    fn normal_quantile_inverts_the_cdf() {
        for k in -370..=80 {
            let x = k as f64 * 0.1;
            let back = normal_quantile(normal_cdf(x));
            let phi = (-0.5 * x * x).exp() / std::f64::consts::TAU.sqrt();
            let tol = 1e-12 * x.abs().max(1.0) + if x > 0.0 { 4.0 * f64::EPSILON / phi } else { 0.0 };
            assert!((back - x).abs() < tol, "x {x}: quantile(cdf(x)) = {back}");
        }
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-16 && (normal_cdf(-1.0) - 0.15865525393145707).abs() < 1e-16);
    }

    /// Regression (rejection sampling took ~0.1 s a sample on a narrow interval far from the
    /// mean, then returned the bound): the inverse CDF samples any interval at once, inside it,
    /// and spread over it.
    #[test]
    fn truncated_normal_on_narrow_far_intervals_is_exact_and_fast() {
        let d = Dist::TruncatedNormal {
            mean: 0.0,
            std: 1.0,
            low: 7.99,
            high: 7.9900001,
        };
        d.validate("x").unwrap();
        let mut rng = stream(1, 0, 0, Stream::Params);
        let v: Vec<f64> = (0..1000).map(|_| d.sample(&mut rng, 0)).collect();
        assert!(v.iter().all(|x| (7.99..=7.9900001).contains(x)));
        let (lo, hi) = v.iter().fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
        assert!(hi - lo > 0.8e-7, "samples spread over the interval: {lo}..{hi}");
        // in the far tail the density falls by exp(-8 * 1e-7) across it: nearly uniform
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        assert!((mean - 7.99000005).abs() < 5e-9, "{mean}");
    }

    /// The sample mean matches the truncated normal's analytic mean
    /// `mu + sigma (phi(a) - phi(b)) / (Phi(b) - Phi(a))`.
    #[test]
    fn truncated_normal_mean_matches_the_analytic_one() {
        let phi = |x: f64| (-0.5 * x * x).exp() / std::f64::consts::TAU.sqrt();
        for (mean, std, low, high) in [(0.0, 1.0, -1.0, 2.0), (1.0, 0.5, 1.2, 3.0), (0.0, 2.0, -9.0, -5.0)] {
            let d = Dist::TruncatedNormal { mean, std, low, high };
            let (a, b) = ((low - mean) / std, (high - mean) / std);
            let z = normal_cdf(b) - normal_cdf(a);
            let expected = mean + std * (phi(a) - phi(b)) / z;
            let mut rng = stream(7, 0, 0, Stream::Params);
            let n = 40_000;
            let got = (0..n).map(|_| d.sample(&mut rng, 0)).sum::<f64>() / n as f64;
            // the standard error of the mean is below std / sqrt(n) = 0.01 std
            assert!(
                (got - expected).abs() < 0.03 * std,
                "{mean} {std} [{low}, {high}]: mean {got} vs {expected}"
            );
        }
    }
}
