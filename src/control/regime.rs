//! Controller regimes: which preset each built-in controller starts from.
//!
//! - `tuned` (the default): the configurations' `Default`s, tuned by
//!   `gimbal-gym tune --controller pid|adrc` on the paper's tuning pulse — far tighter loops than
//!   the paper's.
//! - `paper`: presets that behave like the paper's controllers, shipped as JSON in
//!   `src/control/presets/paper.json` (each entry says the command that reproduces it): the PID
//!   fitted to the responses the paper reports ([`crate::control::calibrate`]), the ADRC tuned on
//!   the tuning pulse with the setpoint law, and the inverse-model compensation and PID + MLP on
//!   that PID.
//!
//! A preset's `config` is merged over the tuned defaults ([`crate::config::deep_merge`]), so it
//! lists only what differs; a user's configuration is merged over the preset in the same way.

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::pid::PidConfig;
use super::ControllerConfig;
use crate::config::deep_merge;
use crate::error::{GimbalError, Result};

/// The paper regime's presets (see the module docs).
pub const PAPER_PRESETS_JSON: &str = include_str!("presets/paper.json");

/// A controller regime.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Regime {
    /// The tuned defaults.
    #[default]
    Tuned,
    /// The presets that behave like the paper's controllers.
    Paper,
}

impl Regime {
    /// Every regime.
    pub const ALL: [Regime; 2] = [Regime::Tuned, Regime::Paper];

    /// `"tuned"` or `"paper"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Tuned => "tuned",
            Self::Paper => "paper",
        }
    }

    /// Parse `"tuned"` or `"paper"`, naming the field `regime` otherwise.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "tuned" => Ok(Self::Tuned),
            "paper" => Ok(Self::Paper),
            other => Err(GimbalError::config(
                "regime",
                format!("unknown regime {other:?}; expected tuned or paper"),
            )),
        }
    }
}

fn paper_presets() -> &'static Value {
    static PRESETS: OnceLock<Value> = OnceLock::new();
    PRESETS.get_or_init(|| serde_json::from_str(PAPER_PRESETS_JSON).unwrap_or(Value::Null))
}

/// The built-in controllers that have presets.
pub const CONTROLLERS: [&str; 4] = ["pid", "adrc", "inverse", "pid_mlp"];

/// The preset of `name` ("pid", "adrc", "inverse"; "pid_mlp" gives the PID part, `{"pid": ...}`)
/// under `regime`, as the JSON of its configuration without the `kind` tag. Under `tuned` this is
/// the `Default`; under `paper` the shipped preset merged over it.
pub fn preset_value(name: &str, regime: Regime) -> Result<Value> {
    let unknown = || {
        GimbalError::config(
            "controller",
            format!("unknown controller {name:?}; expected {}", CONTROLLERS.join(", ")),
        )
    };
    let tuned = |n: &str| -> Result<Value> {
        let mut v = serde_json::to_value(ControllerConfig::default_for(n)?)
            .map_err(|e| GimbalError::config("controller", e.to_string()))?;
        if let Value::Object(m) = &mut v {
            m.remove("kind");
        }
        Ok(v)
    };
    if name == "pid_mlp" {
        return Ok(serde_json::json!({ "pid": preset_value("pid", regime)? }));
    }
    if !CONTROLLERS.contains(&name) {
        return Err(unknown());
    }
    let mut v = tuned(name)?;
    if regime == Regime::Paper {
        let presets = paper_presets();
        let entry = presets
            .get(name)
            .and_then(|e| e.get("config"))
            .ok_or_else(|| GimbalError::config("regime", format!("no paper preset for {name:?}")))?;
        if name == "inverse" {
            deep_merge(&mut v, &serde_json::json!({ "pid": preset_value("pid", regime)? }));
        }
        deep_merge(&mut v, entry);
    }
    Ok(v)
}

/// The preset of `name` ("pid", "adrc" or "inverse") under `regime`.
pub fn preset(name: &str, regime: Regime) -> Result<ControllerConfig> {
    let mut v = preset_value(name, regime)?;
    v["kind"] = Value::String(name.to_string());
    serde_json::from_value(v)
        .map_err(|e| GimbalError::config(format!("presets.{}.{name}", regime.name()), e.to_string()))
}

/// The command and procedure that reproduce the paper preset of `name`, as shipped.
pub fn provenance(name: &str) -> Option<(String, String)> {
    let e = paper_presets().get(name)?;
    Some((
        e.get("command")?.as_str()?.to_string(),
        e.get("procedure")?.as_str()?.to_string(),
    ))
}

/// The PID of `regime` with the partial configuration `controller` (JSON) merged over its preset.
pub fn regime_pid(regime: Regime, controller: Option<&serde_json::Value>) -> Result<PidConfig> {
    if regime == Regime::Tuned && controller.is_none() {
        return Ok(PidConfig::default());
    }
    let mut v = preset_value("pid", regime)?;
    if let Some(user) = controller {
        if !user.is_object() {
            return Err(GimbalError::config(
                "controller",
                "must be a JSON object (a partial PID configuration)",
            ));
        }
        crate::config::deep_merge(&mut v, user);
    }
    let pid: PidConfig = crate::config::from_json_named(&v.to_string()).map_err(|e| match e {
        GimbalError::InvalidConfig { field, reason } => GimbalError::config(format!("controller.{field}"), reason),
        other => other,
    })?;
    pid.validate().map_err(|e| match e {
        GimbalError::InvalidConfig { field, reason } => GimbalError::config(format!("controller.{field}"), reason),
        other => other,
    })?;
    Ok(pid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{AdrcConfig, PidConfig};

    #[test]
    fn tuned_presets_are_the_defaults() {
        assert_eq!(
            preset("pid", Regime::Tuned).unwrap(),
            ControllerConfig::Pid(PidConfig::default())
        );
        assert_eq!(
            preset("adrc", Regime::Tuned).unwrap(),
            ControllerConfig::Adrc(AdrcConfig::default())
        );
    }

    #[test]
    fn paper_presets_parse_and_share_the_pid() {
        let ControllerConfig::Pid(pid) = preset("pid", Regime::Paper).unwrap() else {
            panic!("pid")
        };
        assert!(!pid.feedforward, "the fit chose the feedback-only cascade");
        assert_ne!(pid, PidConfig::default());
        let ControllerConfig::Inverse(inv) = preset("inverse", Regime::Paper).unwrap() else {
            panic!("inverse")
        };
        assert_eq!(
            inv.pid, pid,
            "the inverse-model compensation runs on the paper regime's PID"
        );
        let ControllerConfig::Adrc(adrc) = preset("adrc", Regime::Paper).unwrap() else {
            panic!("adrc")
        };
        assert!(!adrc.feedforward, "the paper regime's ADRC is the setpoint law");
        assert_eq!(
            preset_value("pid_mlp", Regime::Paper).unwrap()["pid"],
            serde_json::to_value(&pid).unwrap()
        );
        for name in ["pid", "adrc", "inverse"] {
            assert!(provenance(name).is_some(), "{name} has a command");
        }
    }

    #[test]
    fn unknown_regime_and_controller_are_named() {
        assert!(Regime::parse("papr").unwrap_err().to_string().contains("papr"));
        assert!(preset("lqr", Regime::Paper).unwrap_err().to_string().contains("lqr"));
    }
}
