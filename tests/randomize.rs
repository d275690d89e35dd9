//! Domain randomization: counter-based determinism, sample statistics, physical inertias, spec
//! validation and JSON round trips (ARCHITECTURE.md §5).

use gimbal_gym::model::inertia::validate_inertia;
use gimbal_gym::plant::PlantConfig;
use gimbal_gym::randomize::{Dist, RandomizationSpec};
use gimbal_gym::GimbalError;

#[test]
fn same_key_same_sample_other_key_other_sample() {
    let spec = RandomizationSpec::preset("wide").unwrap();
    let a = spec.sample(3, 5, 7).unwrap();
    assert_eq!(a, spec.sample(3, 5, 7).unwrap());
    for (s, e, ep) in [(4, 5, 7), (3, 6, 7), (3, 5, 8)] {
        assert_ne!(a, spec.sample(s, e, ep).unwrap(), "key ({s}, {e}, {ep})");
    }
    // the order of sampling does not matter (counter-based)
    let later: Vec<PlantConfig> = (0..4).rev().map(|e| spec.sample(1, e, 0).unwrap()).collect();
    for (i, e) in (0..4).rev().enumerate() {
        assert_eq!(later[i], spec.sample(1, e, 0).unwrap());
    }
}

#[test]
fn presets_none_and_paper() {
    let none = RandomizationSpec::preset("none").unwrap().sample(0, 0, 0).unwrap();
    assert_eq!(none, PlantConfig::nominal());
    assert!(none.disturbance.is_none());
    let paper = RandomizationSpec::preset("paper").unwrap().sample(9, 2, 1).unwrap();
    assert_eq!(paper.disturbance.paper_scale, 1.0);
    assert_eq!(paper.params, gimbal_gym::Params::paper());
    match RandomizationSpec::preset("narrow") {
        Err(GimbalError::InvalidConfig { field, .. }) => assert_eq!(field, "randomization"),
        other => panic!("{other:?}"),
    }
}

fn moments(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var)
}

#[test]
fn sample_statistics_match_the_spec() {
    let spec = RandomizationSpec::from_json(
        r#"{"params": {"mass_scale": {"dist": "uniform", "low": 0.8, "high": 1.2}},
            "sensors": {"gyro_bias": {"dist": "normal", "mean": 0.001, "std": 0.002}},
            "disturbance": {"paper_scale": {"dist": "log_uniform", "low": 0.1, "high": 10.0}}}"#,
    )
    .unwrap();
    let n = 4000;
    let (mut m, mut b, mut lp) = (Vec::new(), Vec::new(), Vec::new());
    for ep in 0..n {
        let p = spec.sample(11, 0, ep).unwrap();
        m.push(p.params.m_a / 0.555);
        b.push(p.sensors.gyro_bias[0]);
        lp.push(p.disturbance.paper_scale.ln());
    }
    let (mean, var) = moments(&m);
    assert!(
        (mean - 1.0).abs() < 4.0 * (0.4f64.powi(2) / 12.0 / n as f64).sqrt(),
        "uniform mean {mean}"
    );
    assert!(
        (var / (0.4f64.powi(2) / 12.0) - 1.0).abs() < 0.1,
        "uniform variance {var}"
    );
    assert!(m.iter().all(|x| (0.8..=1.2).contains(x)));
    let (mean, var) = moments(&b);
    assert!(
        (mean - 0.001).abs() < 4.0 * 0.002 / (n as f64).sqrt(),
        "normal mean {mean}"
    );
    assert!((var.sqrt() / 0.002 - 1.0).abs() < 0.06, "normal std {}", var.sqrt());
    let (mean, _) = moments(&lp);
    assert!((mean - 0.0).abs() < 0.1, "log-uniform mean of ln {mean}");
}

#[test]
fn truncated_normal_stays_in_bounds_and_per_env_lists_are_exact() {
    let spec = RandomizationSpec::from_json(
        r#"{"params": {"cog_offset": {"dist": "truncated_normal", "mean": 0.0, "std": 0.002, "low": -0.001, "high": 0.003},
                       "mass_scale": [1.0, 1.1, 1.2]}}"#,
    )
    .unwrap();
    for e in 0..9u64 {
        let p = spec.sample(0, e, 0).unwrap();
        assert!((p.params.m_a - 0.555 * [1.0, 1.1, 1.2][(e % 3) as usize]).abs() < 1e-15);
        for (got, nominal) in p.params.r_Ga_a.iter().zip([0.0, 0.0, 0.0575]) {
            let off = got - nominal;
            assert!((-0.001..=0.003).contains(&off), "{off}");
        }
    }
}

#[test]
fn sampled_inertias_are_physical() {
    let spec = RandomizationSpec::from_json(r#"{"params": {"inertia_scale": {"dist": "uniform", "low": 0.2, "high": 3.0}, "inertia_tilt": {"dist": "uniform", "low": -1.0, "high": 1.0}}}"#).unwrap();
    let mut changed = 0;
    for ep in 0..500 {
        let p = spec.sample(5, 1, ep).unwrap();
        validate_inertia("J_a", &p.params.J_a).unwrap();
        validate_inertia("J_m", &p.params.J_m).unwrap();
        if p.params.J_a != gimbal_gym::Params::paper().J_a {
            changed += 1;
        }
    }
    assert_eq!(changed, 500);
}

#[test]
fn invalid_specs_name_the_field() {
    let cases = [
        (
            r#"{"params": {"mass_scale": {"dist": "normal", "mean": 1, "std": -1}}}"#,
            "params.mass_scale.std",
        ),
        (
            r#"{"params": {"cog_offset": {"dist": "uniform", "low": 1, "high": 0}}}"#,
            "params.cog_offset.low",
        ),
        (
            r#"{"params": {"cog_offset": {"dist": "gamma", "k": 1}}}"#,
            "params.cog_offset.dist",
        ),
        (
            r#"{"params": {"cog_offset": {"dist": "uniform", "low": 0, "high": 1, "mode": 2}}}"#,
            "params.cog_offset.mode",
        ),
        (r#"{"params": {"mas_scale": 1.0}}"#, "params.mas_scale"),
        (r#"{"bogus": {}}"#, "bogus"),
        (
            r#"{"disturbance": {"paper_scale": {"dist": "log_uniform", "low": 0, "high": 1}}}"#,
            "disturbance.paper_scale.low",
        ),
        (r#"{"params": {"mass_scale": []}}"#, "params.mass_scale"),
        (r#"{"overrides": {"2": {"m_a": -1}}}"#, "overrides.2.m_a"),
        (r#"{"params": [1, 2]}"#, "params"),
        (r#"{"params": "#, "json"),
    ];
    for (json, field) in cases {
        match RandomizationSpec::from_json(json) {
            Err(GimbalError::InvalidConfig { field: f, reason }) => assert_eq!(f, field, "{json}: ({reason})"),
            other => panic!("{json}: {other:?}"),
        }
    }
}

#[test]
fn json_round_trip_keeps_the_samples() {
    for name in ["none", "paper", "wide"] {
        let spec = RandomizationSpec::preset(name).unwrap();
        let back = RandomizationSpec::from_json(&spec.to_json()).unwrap();
        assert_eq!(spec, back);
        for e in 0..5 {
            let a = spec.sample(42, e, 3).unwrap();
            assert_eq!(a, back.sample(42, e, 3).unwrap());
            // and the sampled plant itself round-trips through its flat JSON
            assert_eq!(PlantConfig::from_json(&a.to_json()).unwrap(), a);
        }
    }
}

#[test]
fn overrides_are_exact_per_env() {
    let spec = RandomizationSpec::from_json(r#"{"params": {"mass_scale": {"dist": "uniform", "low": 0.5, "high": 1.5}}, "overrides": {"3": {"m_a": 0.7, "disturbance": {"paper_scale": 2.0}}}}"#).unwrap();
    let p = spec.sample(0, 3, 0).unwrap();
    assert_eq!(p.params.m_a, 0.7);
    assert_eq!(p.disturbance.paper_scale, 2.0);
    assert_ne!(spec.sample(0, 2, 0).unwrap().params.m_a, 0.7);
}

#[test]
fn dist_values_round_trip() {
    for d in [
        Dist::Fixed(2.0),
        Dist::Uniform { low: 0.0, high: 1.0 },
        Dist::PerEnv(vec![1.0, 2.0]),
    ] {
        assert_eq!(Dist::from_value(&d.to_value(), "x").unwrap(), d);
    }
}

/// Regression: a spec whose scale factor can be drawn <= 0 (`mass_scale` uniform(-0.1, 2)) was
/// accepted and then failed at some later reset, after part of a batch had stepped; it is
/// refused when the spec is loaded, naming the field.
#[test]
fn scale_distributions_that_can_draw_invalid_values_are_refused_at_load() {
    for (json, field) in [
        (
            r#"{"params": {"mass_scale": {"dist": "uniform", "low": -0.1, "high": 2.0}}}"#,
            "params.mass_scale",
        ),
        (
            r#"{"params": {"motor_scale": {"dist": "normal", "mean": 1.0, "std": 0.05}}}"#,
            "params.motor_scale",
        ),
        (r#"{"params": {"inertia_scale": [1.0, 0.0]}}"#, "params.inertia_scale"),
    ] {
        match RandomizationSpec::from_json(json) {
            Err(GimbalError::InvalidConfig { field: f, reason }) => assert_eq!(f, field, "{reason}"),
            other => panic!("{json}: expected an error naming {field}, got {other:?}"),
        }
    }
    // positive supports stay accepted
    RandomizationSpec::from_json(
        r#"{"params": {"mass_scale": {"dist": "truncated_normal", "mean": 1.0, "std": 0.1, "low": 0.5, "high": 1.5}}}"#,
    )
    .unwrap();
}

#[test]
fn the_paper_constructor_is_the_paper_preset() {
    assert_eq!(RandomizationSpec::paper(), RandomizationSpec::preset("paper").unwrap());
}
