//! Regression tests, each named after the bug it pins (the Rust side of
//! tests/python/test_regressions.py; CHANGELOG.md, "Fixed").

use gimbal_gym::batch::{AutoReset, Batch, Outputs, MAX_ENVS, MAX_THREADS};
use gimbal_gym::randomize::RandomizationSpec;
use gimbal_gym::task::TaskConfig;
use gimbal_gym::GimbalError;

fn batch(cfg: &TaskConfig, n: usize, threads: usize, seed: u64) -> (Batch, Outputs) {
    let mut b = Batch::new(cfg, n, AutoReset::NextStep, Some(threads)).unwrap();
    let mut out = Outputs::new(n, b.obs_dim());
    b.reset(Some(seed), None, &mut out.view()).unwrap();
    (b, out)
}

/// A NaN action in one env of a step was found only when that env stepped, after the envs
/// before it (and the NEXT_STEP resets) had changed: the step is refused before any env
/// changes, so the next valid step equals that of a twin that never saw the bad one.
#[test]
fn a_failed_batch_step_leaves_every_env_as_it_was() {
    let cfg = TaskConfig {
        episode_steps: 5,
        ..TaskConfig::default()
    };
    let n = 70; // above the parallel threshold
    let (mut a, mut oa) = batch(&cfg, n, 2, 3);
    let (mut b, mut ob) = batch(&cfg, n, 2, 3);
    let good = vec![0.05; 2 * n];
    let mut bad = good.clone();
    bad[2 * 40 + 1] = f64::NAN;
    for _ in 0..4 {
        // through an autoreset (episodes of 5 steps)
        let e = a.step(&bad, &mut oa.view()).unwrap_err();
        assert!(matches!(e, GimbalError::NonFinite { .. }), "{e}");
        assert!(e.to_string().contains("actions[40, 1]"), "{e}");
        a.step(&good, &mut oa.view()).unwrap();
        b.step(&good, &mut ob.view()).unwrap();
        assert_eq!(oa.obs, ob.obs);
        assert_eq!(oa.reward, ob.reward);
        assert_eq!(oa.state, ob.state);
    }
}

/// A PID whose output is non-finite (kv = kd = 1e308) made `step` fail after the plant had
/// advanced; it ends that env's episode as diverged instead, the same for any thread count,
/// with finite observations.
#[test]
fn a_non_finite_pid_output_truncates_with_diverged() {
    let cfg =
        TaskConfig::from_json(r#"{"controller": {"azimuth": {"kv": 1e308, "kd": 1e308}}, "randomization": "wide"}"#)
            .unwrap();
    let n = 80;
    let mut traces = Vec::new();
    for threads in [1, 2] {
        let (mut b, mut out) = batch(&cfg, n, threads, 1);
        let mut trace = vec![out.obs.clone()];
        let mut diverged = false;
        for _ in 0..30 {
            b.step(&vec![0.0; 2 * n], &mut out.view()).unwrap();
            assert!(out.obs.iter().all(|v| v.is_finite()));
            for i in 0..n {
                if out.diverged[i] {
                    assert!(out.truncated[i], "env {i} diverged without truncating");
                    diverged = true;
                }
            }
            trace.push(out.obs.clone());
        }
        assert!(diverged, "no env diverged: the test does not reach the bug");
        traces.push(trace);
    }
    assert_eq!(traces[0], traces[1]);
}

/// `control_dt = 1e-300` panicked with "capacity overflow" (buffers sized by duration / dt): the
/// period is bounded and refused, naming it, when the configuration is parsed.
#[test]
fn an_extreme_control_dt_is_refused_not_a_capacity_overflow_panic() {
    let spec = serde_json::to_value(gimbal_gym::randomize::RandomizationSpec::preset("paper").unwrap()).unwrap();
    for dt in [1e-300, 1e-9, 10.0] {
        let mut bad = spec.clone();
        bad["nominal"]["options"]["control_dt"] = serde_json::json!(dt);
        let task = serde_json::json!({ "randomization": bad }).to_string();
        let e = TaskConfig::from_json(&task).unwrap_err();
        assert!(matches!(e, GimbalError::InvalidConfig { .. }), "{dt}: {e}");
        assert!(e.to_string().contains("control_dt"), "{dt}: {e}");
    }
}

/// `num_threads = 0` and absurd env counts reached rayon and the allocator (an indexing panic for
/// zero envs, an abort for too many): both are refused, naming the argument.
#[test]
fn env_and_thread_counts_out_of_range_are_refused_naming_the_argument() {
    let cfg = TaskConfig::default();
    for (n, threads, field) in [
        (0, Some(1), "num_envs"),
        (MAX_ENVS + 1, Some(1), "num_envs"),
        (1, Some(0), "num_threads"),
        (1, Some(MAX_THREADS + 1), "num_threads"),
    ] {
        let e = Batch::new(&cfg, n, AutoReset::NextStep, threads).unwrap_err();
        assert!(e.to_string().contains(field), "{n} envs, {threads:?} threads: {e}");
    }
}

/// Each of `specs` is refused at load with an error that names every one of `names`.
fn assert_refused_at_load(specs: &[&str], names: &[&str]) {
    for spec in specs {
        let err = RandomizationSpec::from_json(spec).unwrap_err().to_string();
        assert!(names.iter().all(|n| err.contains(n)), "{spec}: {err}");
    }
}

/// Found by the fuzz suite: a spec whose gyro bias can only exceed the plant's 100 rad/s limit
/// (`{"sensors": {"gyro_bias": 101}}`) loaded, and every plant sampled from it was then invalid.
/// It is refused at load, naming the field; one that can exceed the limit is clamped to it.
#[test]
fn a_gyro_bias_beyond_the_sensor_limit_is_refused_at_load_not_at_sampling() {
    assert_refused_at_load(
        &[
            r#"{"sensors": {"gyro_bias": 101}}"#,
            r#"{"sensors": {"gyro_bias": {"dist": "uniform", "low": -300, "high": -101}}}"#,
            r#"{"sensors": {"gyro_noise": 150}}"#,
        ],
        &["sensors.gyro_"],
    );
    let wide =
        RandomizationSpec::from_json(r#"{"sensors": {"gyro_bias": {"dist": "uniform", "low": 90, "high": 500}}}"#)
            .unwrap();
    for e in 0..20 {
        let plant = wide.sample(3, e, 0).unwrap();
        assert!(plant.sensors.gyro_bias.iter().all(|b| (90.0..=100.0).contains(b)));
    }
}

/// Found by the fuzz suite: `inertia_scale` of 3e156 loaded and then every plant's reduced mass
/// matrix overflowed (SingularSystemError at the first reset). Scale factors must stay within
/// [MIN_SCALE, MAX_SCALE] over their whole support, checked at load.
#[test]
fn an_absurd_scale_factor_is_refused_at_load_not_singular_at_reset() {
    use gimbal_gym::randomize::{MAX_SCALE, MIN_SCALE};
    assert_refused_at_load(
        &[
            r#"{"params": {"inertia_scale": 3.16e156}}"#,
            r#"{"params": {"mass_scale": {"dist": "uniform", "low": 0.5, "high": 5000}}}"#,
            r#"{"params": {"motor_scale": 1e-9}}"#,
        ],
        &["params.", "must be in"],
    );
    let edge = format!(r#"{{"params": {{"mass_scale": {MAX_SCALE}, "inertia_scale": {MIN_SCALE}}}}}"#);
    assert!(RandomizationSpec::from_json(&edge).is_ok());
}

/// Found by the fuzz suite: a nominal constant disturbance of 1e306 N m loaded, and the first
/// acceleration of every plant overflowed (NonFiniteError when the plant was made).
#[test]
fn an_absurd_constant_disturbance_is_refused_at_load() {
    assert_refused_at_load(
        &[r#"{"nominal": {"disturbance": {"constant": [1.08e306, 0.0]}}}"#],
        &["disturbance.constant[0]"],
    );
}

/// Found by the fuzz suite: a CoG offset of 1.26e154 m was a valid parameter, and the mass
/// matrix of every plant built from it overflowed. Parameters now have documented bounds.
#[test]
fn an_absurd_parameter_magnitude_is_refused_naming_it() {
    use gimbal_gym::Params;
    let mut p = Params::paper();
    p.r_Gm_m[0] = 1.26e154;
    assert!(p.validate().unwrap_err().to_string().contains("r_Gm_m"));
    let mut p = Params::paper();
    p.m_a = 1e307;
    assert!(p.validate().unwrap_err().to_string().contains("m_a"));
}

/// Found by the fuzz suite: a nominal CoG offset of -1000 m (valid) with the `cog_offset`
/// distribution on top loaded, and then sampled plants beyond the 1000 m bound.
#[test]
fn offsets_that_can_leave_the_parameter_bounds_are_refused_at_load() {
    assert_refused_at_load(
        &[
            r#"{"nominal": {"r_Gm_m": [0.0, -1000.0, 0.0]}, "params": {"cog_offset": {"dist": "uniform", "low": -0.003, "high": 0.003}}}"#,
        ],
        &["params.cog_offset"],
    );
    assert_refused_at_load(
        &[r#"{"params": {"axis_offset": {"dist": "normal", "mean": 0.0, "std": 0.001}}}"#],
        &["params.axis_offset"],
    );
}

/// Found by a physics review: `rate_rms`, `acc_rms` and `gyro_noise` folded a negative draw
/// (`abs`), so `uniform(-0.1, 0.05)` gave values up to 0.1, twice the spec's upper bound, while
/// the other magnitudes (`coulomb`, ...) are clamped at 0, as the sampling code says of all.
/// Every magnitude is now clamped: a draw below 0 is 0, and none exceeds the spec's bound.
#[test]
fn a_magnitude_drawn_below_zero_is_clamped_at_zero_not_folded() {
    use gimbal_gym::plant::base_motion::Signal3;
    use gimbal_gym::plant::disturbance::friction::Friction;
    let d = r#"{"dist": "uniform", "low": -0.1, "high": 0.05}"#;
    let spec = RandomizationSpec::from_json(&format!(
        r#"{{"base_motion": {{"kind": "band_limited", "rate_rms": {d}, "acc_rms": {d}}},
            "sensors": {{"gyro_noise": {d}}}, "disturbance": {{"friction": "static", "coulomb": {d}}}}}"#
    ))
    .unwrap();
    let (mut values, mut zeros) = (Vec::new(), [0usize; 4]);
    for e in 0..200 {
        let plant = spec.sample(5, e, 0).unwrap();
        let (Signal3::BandLimited { rms: rate, .. }, Signal3::BandLimited { rms: acc, .. }) =
            (&plant.base_motion.rate, &plant.base_motion.acc)
        else {
            panic!("not band-limited: {:?}", plant.base_motion.rate);
        };
        let Friction::Static { curve, .. } = &plant.disturbance.friction.yaw else {
            panic!("not static friction: {:?}", plant.disturbance.friction.yaw);
        };
        let coulomb = curve.coulomb;
        let noise = plant.sensors.gyro_noise - spec.nominal.sensors.gyro_noise;
        for (k, v) in [rate[0], acc[0], noise, coulomb].into_iter().enumerate() {
            zeros[k] += usize::from(v == 0.0);
            values.push(v);
        }
    }
    assert!(
        values.iter().all(|v| (0.0..=0.05).contains(v)),
        "a value outside [0, 0.05]"
    );
    // P(draw < 0) = 2/3: each magnitude is 0 in about 133 of 200 draws
    assert!(zeros.iter().all(|&z| (105..=160).contains(&z)), "{zeros:?}");
}
