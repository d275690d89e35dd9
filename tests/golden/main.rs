//! Golden rollouts of the engine: seeded rollouts of the three tasks in the three autoreset modes,
//! stepped synchronously (`Batch::step`) and asynchronously (`Pool::send`/`recv` in batches of 16,
//! so that the rows come back in completion order), long enough to cross several episode ends and
//! their resets. Every output field of every env's rows is hashed, env by env (so the completion
//! order does not matter), and compared with the hashes pinned in `tests/golden/batch.json`, for
//! both kernels (the SIMD kernel's lanes give the scalar kernel's bits).
//!
//! A refactor of the engine must leave every hash as it is. A change of behaviour that is meant
//! re-pins them: `GOLDEN_UPDATE=1 cargo test --test golden` rewrites the file (say why in the
//! commit). On a mismatch the test names each case and field that changed.

#[path = "../common/mod.rs"]
mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;

use gimbal_gym::batch::fields::FIELDS;
use gimbal_gym::batch::{AutoReset, Batch, Kernel, Outputs, Pool};
use gimbal_gym::randomize::RandomizationSpec;
use gimbal_gym::task::{TaskConfig, TaskKind};

/// Envs per rollout: above the batch's parallel threshold (64), so that two threads step it.
const N: usize = 70;
/// Steps per env (episodes of [`EPISODE`] steps: three episode ends and their resets).
const STEPS: usize = 120;
const EPISODE: usize = 37;
const SEED: u64 = 5;
const THREADS: usize = 2;
/// Envs per `recv` of the asynchronous rollouts.
const RECV: usize = 16;

/// The fields hashed, by name: every field of the table as it was pinned (a new field does not
/// move the hashes; a field gone fails). `final_obs` is hashed only where `has_final`.
const PINNED: [&str; 17] = [
    "obs",
    "reward",
    "terminated",
    "truncated",
    "stepped",
    "terms",
    "delta_u_true",
    "delta_u_measured",
    "u_d",
    "torque",
    "error",
    "state",
    "qdd",
    "diverged",
    "episode_key",
    "final_obs",
    "has_final",
];

fn golden_file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/batch.json")
}

fn cfg(task: TaskKind) -> TaskConfig {
    TaskConfig {
        episode_steps: EPISODE,
        randomization: RandomizationSpec::preset("wide").unwrap(),
        ..TaskConfig::for_task(task)
    }
}

/// Env `i`'s action at its `k`-th step.
fn action(i: usize, k: usize) -> [f64; 2] {
    [
        (0.9 * ((k * 7 + i * 13) as f64).sin()).clamp(-1.0, 1.0),
        0.9 * ((k * 5 + i * 3) as f64).cos(),
    ]
}

/// 64-bit FNV-1a, fed with the little-endian bytes of u64s.
#[derive(Clone, Copy)]
struct Fnv(u64);
impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn feed(&mut self, x: u64) {
        for b in x.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// Per field, per env, the hash of every row the env produced, in order.
struct Streams {
    fields: Vec<(&'static str, usize, Vec<Fnv>)>,
}

impl Streams {
    fn new(obs_dim: usize) -> Self {
        let fields = PINNED
            .iter()
            .map(|name| {
                let f = FIELDS
                    .iter()
                    .find(|f| f.name == *name)
                    .unwrap_or_else(|| panic!("the pinned field {name} is no longer in the table"));
                (f.name, f.width.per_env(obs_dim), vec![Fnv::new(); N])
            })
            .collect();
        Self { fields }
    }

    /// Row `j` of `out` as the next row of env `i`.
    fn record(&mut self, out: &Outputs, j: usize, i: usize) {
        let bits: BTreeMap<&str, Vec<u64>> = out.bits().into_iter().collect();
        let has_final = bits["has_final"][j] != 0;
        for (name, w, h) in &mut self.fields {
            if *name == "final_obs" && !has_final {
                continue;
            }
            for x in &bits[*name][j * *w..(j + 1) * *w] {
                h[i].feed(*x);
            }
        }
    }

    /// Per field, the hash of the envs' hashes in env order, as hex.
    fn digest(&self) -> BTreeMap<String, String> {
        self.fields
            .iter()
            .map(|(name, _, h)| {
                let mut all = Fnv::new();
                for e in h {
                    all.feed(e.0);
                }
                (name.to_string(), format!("{:016x}", all.0))
            })
            .collect()
    }
}

fn ended(out: &Outputs, j: usize) -> bool {
    out.truncated[j] || out.terminated[j]
}

/// The synchronous rollout: every env steps together; under DISABLED the envs that ended are
/// reset (a masked reset) before the next step.
fn sync_rollout(task: TaskKind, mode: AutoReset, kernel: Kernel) -> BTreeMap<String, String> {
    let mut b = Batch::with_kernel(&cfg(task), N, mode, Some(THREADS), kernel).unwrap();
    let d = b.obs_dim();
    let mut out = Outputs::new(N, d);
    let mut s = Streams::new(d);
    b.reset(Some(SEED), None, &mut out.view()).unwrap();
    (0..N).for_each(|i| s.record(&out, i, i));
    for k in 0..STEPS {
        let a: Vec<f64> = (0..N).flat_map(|i| action(i, k)).collect();
        b.step(&a, &mut out.view()).unwrap();
        (0..N).for_each(|i| s.record(&out, i, i));
        if mode == AutoReset::Disabled {
            let mask: Vec<bool> = (0..N).map(|i| ended(&out, i)).collect();
            if mask.iter().any(|m| *m) {
                b.reset(None, Some(&mask), &mut out.view()).unwrap();
                (0..N).filter(|i| mask[*i]).for_each(|i| s.record(&out, i, i));
            }
        }
    }
    s.digest()
}

/// The asynchronous rollout: every env is sent its next action as soon as it comes back (its
/// reset first, and under DISABLED after each episode end), `recv` taking the first 16 that
/// finished, until every env has taken [`STEPS`] actions.
fn async_rollout(task: TaskKind, mode: AutoReset, kernel: Kernel) -> BTreeMap<String, String> {
    let mut p = Pool::with_kernel(&cfg(task), N, RECV, mode, Some(THREADS), kernel).unwrap();
    let d = p.obs_dim();
    let mut out = Outputs::new(N, d);
    let mut s = Streams::new(d);
    let seeds: Vec<Option<u64>> = (0..N as u64).map(|i| Some(SEED + i)).collect();
    let sent = common::drive_async(&mut p, &mut out, mode, &seeds, STEPS, RECV, action, ended, |o, j, i| {
        s.record(o, j, i)
    });
    assert!(sent.iter().all(|k| *k == STEPS));
    s.digest()
}

fn mode_name(m: AutoReset) -> &'static str {
    match m {
        AutoReset::NextStep => "next_step",
        AutoReset::SameStep => "same_step",
        AutoReset::Disabled => "disabled",
    }
}

type Golden = BTreeMap<String, BTreeMap<String, String>>;

/// The rollouts stepped by `kernel` (both kernels must give the pinned hashes).
fn rollouts(kernel: Kernel) -> Golden {
    let mut cases = Golden::new();
    for task in [TaskKind::Compensation, TaskKind::Tracking, TaskKind::Stabilization] {
        for mode in [AutoReset::NextStep, AutoReset::SameStep, AutoReset::Disabled] {
            let key = |stepping: &str| format!("{}/{}/{stepping}", task.name(), mode_name(mode));
            cases.insert(key("sync"), sync_rollout(task, mode, kernel));
            cases.insert(key("async"), async_rollout(task, mode, kernel));
        }
    }
    cases
}

#[test]
fn rollouts_are_hash_identical_to_the_golden_ones() {
    for kernel in [Kernel::Scalar, Kernel::Simd] {
        check_rollouts(kernel);
    }
}

/// The rollouts of `kernel` against the pinned hashes (`GOLDEN_UPDATE`: the scalar kernel's are
/// pinned).
fn check_rollouts(kernel: Kernel) {
    let got = rollouts(kernel);
    let path = golden_file();
    if std::env::var_os("GOLDEN_UPDATE").is_some() && kernel == Kernel::Scalar {
        let text = serde_json::to_string_pretty(&got).unwrap();
        std::fs::write(&path, text + "\n").unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let want: Golden = serde_json::from_str(&text).unwrap();
    let mut diff = Vec::new();
    for (case, fields) in &want {
        match got.get(case) {
            None => diff.push(format!("{case}: no longer computed")),
            Some(g) => {
                let changed: Vec<&str> = fields
                    .iter()
                    .filter(|(f, h)| g.get(*f) != Some(*h))
                    .map(|(f, _)| f.as_str())
                    .collect();
                if !changed.is_empty() {
                    diff.push(format!("{case}: {}", changed.join(", ")));
                }
            }
        }
    }
    diff.extend(
        got.keys()
            .filter(|c| !want.contains_key(*c))
            .map(|c| format!("{c}: not pinned")),
    );
    assert!(
        diff.is_empty(),
        "the rollouts of the {} kernel changed (case: fields whose hashes differ from {}):\n  {}\n\
         If the change of behaviour is intended, re-pin with GOLDEN_UPDATE=1 cargo test --test golden",
        kernel.name(),
        path.display(),
        diff.join("\n  ")
    );
    // per env, the engine's two ways of stepping give the same rows
    for (case, fields) in &got {
        if let Some(sync) = case.strip_suffix("/async").and_then(|c| got.get(&format!("{c}/sync"))) {
            assert_eq!(fields, sync, "{case} differs from its synchronous rollout");
        }
    }
}
