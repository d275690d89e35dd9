//! Helpers shared by the integration tests: random states, base motion, perturbed but
//! physically valid parameter sets, a two-axis sinusoidal reference, and the EnvPool-style
//! asynchronous driving of a pool.
#![allow(dead_code)]

use gimbal_gym::batch::{AutoReset, Outputs, Pool};
use gimbal_gym::math::{rot1, rot2, rot3, Mat3, Vec2, Vec3};
use gimbal_gym::{BaseMotion, Params, State};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn uniform(r: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * r.random::<f64>()
}

pub fn vec3(r: &mut ChaCha8Rng, scale: f64) -> Vec3 {
    Vec3::new(
        uniform(r, -scale, scale),
        uniform(r, -scale, scale),
        uniform(r, -scale, scale),
    )
}

pub fn state(r: &mut ChaCha8Rng) -> State {
    State {
        psi: uniform(r, -1.5, 1.5),
        psi_dot: uniform(r, -5.0, 5.0),
        theta: uniform(r, -1.0, 1.0),
        theta_dot: uniform(r, -5.0, 5.0),
    }
}

/// At `t` s, a sine of amplitude `amp` rad at `freq` Hz in azimuth and the cosine in elevation:
/// the reference state and its joint accelerations `[psi_dd, theta_dd]` (rad/s^2).
pub fn sine_cosine_reference(amp: f64, freq: f64, t: f64) -> (State, Vec2) {
    let w = std::f64::consts::TAU * freq;
    let (s, c) = (w * t).sin_cos();
    (
        State {
            psi: amp * s,
            psi_dot: amp * w * c,
            theta: amp * c,
            theta_dot: -amp * w * s,
        },
        Vec2::new(-amp * w * w * s, -amp * w * w * c),
    )
}

pub fn base(r: &mut ChaCha8Rng) -> BaseMotion {
    BaseMotion {
        euler321: Vec3::new(uniform(r, -3.0, 3.0), uniform(r, -1.0, 1.0), uniform(r, -3.0, 3.0)),
        omega: vec3(r, 2.0),
        alpha: vec3(r, 10.0),
        acc: vec3(r, 5.0),
    }
}

/// A physically valid inertia tensor: principal moments from a random body, rotated.
pub fn inertia(r: &mut ChaCha8Rng, base_diag: [f64; 3]) -> [[f64; 3]; 3] {
    // principal moments from second moments of a mass distribution: I1 = b + c, ... (always
    // satisfy the triangle inequality)
    let s = [0, 1, 2].map(|k| base_diag[k] * 0.5 * uniform(r, 0.7, 1.3));
    let principal = Mat3::from_diagonal(&Vec3::new(s[1] + s[2], s[0] + s[2], s[0] + s[1]));
    let q = rot3(uniform(r, -0.3, 0.3)) * rot2(uniform(r, -0.3, 0.3)) * rot1(uniform(r, -0.3, 0.3));
    let j = q * principal * q.transpose();
    let mut out = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            out[a][b] = 0.5 * (j[(a, b)] + j[(b, a)]);
        }
    }
    out
}

/// The paper's gimbal with CoG offsets (up to `cog` m), axis offsets and rotated inertias.
pub fn perturbed_params(r: &mut ChaCha8Rng, cog: f64) -> Params {
    let mut p = Params::paper();
    let add = |v: &mut [f64; 3], d: Vec3| {
        for k in 0..3 {
            v[k] += d[k];
        }
    };
    add(&mut p.r_Ga_a, vec3(r, cog));
    add(&mut p.r_Gm_m, vec3(r, cog));
    add(&mut p.r_m_a, vec3(r, cog));
    add(&mut p.r_a_b, vec3(r, cog));
    p.J_a = inertia(r, [0.002, 0.004, 0.002]);
    p.J_m = inertia(r, [0.004, 0.003, 0.004]);
    p.m_a *= uniform(r, 0.8, 1.2);
    p.m_m *= uniform(r, 0.8, 1.2);
    p.validate().expect("perturbed params are valid");
    p
}

/// A random dynamics case: parameters with CoG offsets up to 5 mm, a state, a moving base, joint
/// friction (N m) and drive torques (N m), in that order of draws.
pub fn dynamics_case(
    r: &mut ChaCha8Rng,
) -> (
    Params,
    State,
    BaseMotion,
    gimbal_gym::math::Vec2,
    gimbal_gym::math::Vec2,
) {
    let params = perturbed_params(r, 5e-3);
    let x = state(r);
    let base = base(r);
    let friction = gimbal_gym::math::Vec2::new(uniform(r, -0.1, 0.1), uniform(r, -0.1, 0.1));
    let torque = gimbal_gym::math::Vec2::new(uniform(r, -0.5, 0.5), uniform(r, -0.5, 0.5));
    (params, x, base, friction, torque)
}

/// Drive `p` asynchronously, EnvPool-style: every env reset with `seeds[i]`, then sent its next
/// action (`action(i, k)`, its `k`-th) as soon as it comes back, each `recv` taking the first
/// `batch` that finished (completion order), until every env took `steps` actions; under
/// DISABLED an env whose step `ended` is reset (unseeded) instead. `record(out, j, i)` sees row
/// `j` (env `i`) of every `recv`. Returns the actions each env took.
#[allow(clippy::too_many_arguments)]
pub fn drive_async(
    p: &mut Pool,
    out: &mut Outputs,
    mode: AutoReset,
    seeds: &[Option<u64>],
    steps: usize,
    batch: usize,
    action: impl Fn(usize, usize) -> [f64; 2],
    ended: impl Fn(&Outputs, usize) -> bool,
    mut record: impl FnMut(&Outputs, usize, usize),
) -> Vec<usize> {
    let all: Vec<usize> = (0..seeds.len()).collect();
    p.send_reset(&all, seeds).unwrap();
    let mut sent = vec![0usize; seeds.len()];
    let mut ids = Vec::new();
    while p.in_flight() > 0 {
        p.recv(batch.min(p.in_flight()), &mut out.view(), &mut ids).unwrap();
        let (mut step, mut actions, mut reset) = (Vec::new(), Vec::new(), Vec::new());
        for (j, &i) in ids.iter().enumerate() {
            record(out, j, i);
            if mode == AutoReset::Disabled && out.stepped[j] && ended(out, j) {
                reset.push(i);
            } else if sent[i] < steps {
                step.push(i);
                actions.extend(action(i, sent[i]));
                sent[i] += 1;
            }
        }
        if !step.is_empty() {
            p.send(&step, &actions).unwrap();
        }
        if !reset.is_empty() {
            p.send_reset(&reset, &vec![None; reset.len()]).unwrap();
        }
    }
    sent
}
