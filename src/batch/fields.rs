//! The batch's output fields, listed once. [`batch_fields!`] hands the table to a macro, which
//! derives from it the Rust buffers ([`super::Outputs`], [`super::OutputsMut`], their allocation,
//! views, size checks and gathering), the Python arrays and getters of `gimbal_gym._core.Batch`
//! and the keys of Python's step infos ([`info_keys`], `_core.INFO_KEYS`).
//!
//! A row: `name: element type, per-env width, info, source, "doc";` where
//! - the width is a [`Width`];
//! - info says how the field reaches Python's step info dicts ([`Info`]);
//! - the source says how a step fills the row: `info` (the [`crate::task::StepInfo`] field of
//!   the same name; zero for an env that did not step), `state` (likewise, but an env that did not
//!   step reports its plant's state, zero before its first reset), `key` (the env's episode key,
//!   after a step or a reset) or `own` (written by the batch itself).
//!
//! Every reset and step writes every row of every field but `final_obs` (valid where
//! `has_final`): the Python batch lends the arrays a step wrote as its results and gives the next
//! write new, uninitialized arrays (`python/slot.rs`).

use crate::task::reward::{N_TERMS, TERM_NAMES};

/// A field's entries per env.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Width {
    /// One value per env: a 1-D array `(num_envs,)`.
    One,
    /// A row of this many values per env: `(num_envs, k)`.
    Cols(usize),
    /// An observation per env: `(num_envs, obs_dim)`.
    Obs,
}

impl Width {
    /// Entries per env.
    pub const fn per_env(self, obs_dim: usize) -> usize {
        match self {
            Self::One => 1,
            Self::Cols(k) => k,
            Self::Obs => obs_dim,
        }
    }

    /// The array's shape for `n` envs.
    pub fn shape(self, n: usize, obs_dim: usize) -> Vec<usize> {
        match self {
            Self::One => vec![n],
            _ => vec![n, self.per_env(obs_dim)],
        }
    }

    /// The shape as the Python docs write it.
    pub const fn python_shape(self) -> &'static str {
        match self {
            Self::One => "(num_envs,)",
            Self::Cols(2) => "(num_envs, 2)",
            Self::Cols(3) => "(num_envs, 3)",
            Self::Cols(4) => "(num_envs, 4)",
            Self::Cols(_) => "(num_envs, k)",
            Self::Obs => "(num_envs, obs_dim)",
        }
    }
}

/// How a field reaches Python's step infos.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Info {
    /// Not at all (the step's own return values, or the autoreset's bookkeeping).
    No,
    /// Under its own name.
    Key,
    /// One key per reward term, `reward_<term>`, each a column of the field.
    Terms,
}

/// A field, as data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// The name (of the buffer, of the Python attribute).
    pub name: &'static str,
    /// numpy's name of the element type.
    pub dtype: &'static str,
    /// Entries per env.
    pub width: Width,
    /// How it reaches Python's step infos.
    pub info: Info,
    /// What it holds.
    pub doc: &'static str,
}

/// An element type of an output buffer.
pub trait Element: Copy + Default + Send + Sync + 'static {
    /// numpy's name of the type.
    const DTYPE: &'static str;
    /// The value's bits (a bool as 0 or 1), for bitwise comparisons.
    fn bits(self) -> u64;
    /// One of two distinct values that no write leaves by chance (a NaN with a payload, `true`,
    /// an extreme integer), for checks that a write covers every element.
    fn marker(second: bool) -> Self;
}
impl Element for f32 {
    const DTYPE: &'static str = "float32";
    fn bits(self) -> u64 {
        u64::from(self.to_bits())
    }
    fn marker(second: bool) -> Self {
        f32::from_bits(if second { 0x7fc0_1234 } else { 0xffc0_4321 })
    }
}
impl Element for f64 {
    const DTYPE: &'static str = "float64";
    fn bits(self) -> u64 {
        self.to_bits()
    }
    fn marker(second: bool) -> Self {
        f64::from_bits(if second {
            0x7ff8_0000_0000_1234
        } else {
            0xfff8_0000_0000_4321
        })
    }
}
impl Element for bool {
    const DTYPE: &'static str = "bool";
    fn bits(self) -> u64 {
        u64::from(self)
    }
    fn marker(second: bool) -> Self {
        second
    }
}
impl Element for i64 {
    const DTYPE: &'static str = "int64";
    fn bits(self) -> u64 {
        self.cast_unsigned()
    }
    fn marker(second: bool) -> Self {
        if second {
            i64::MAX
        } else {
            i64::MIN
        }
    }
}

/// The table (see the module docs): `batch_fields!(m)` expands to `m! { rows }`. Its order is the
/// order of Python's step info keys.
macro_rules! batch_fields {
    ($m:ident) => {
        $m! {
            obs: f32, Width::Obs, Info::No, own, "Observations, `n x obs_dim`.";
            reward: f64, Width::One, Info::No, info, "Rewards.";
            terminated: bool, Width::One, Info::No, own, "Always false (the tasks only truncate).";
            truncated: bool, Width::One, Info::No, info, "Episode length reached or diverged.";
            stepped: bool, Width::One, Info::No, own, "The env stepped (false: it was reset by this call under NEXT_STEP).";
            terms: f64, Width::Cols(N_TERMS), Info::Terms, info, "Reward terms, `n x 3`.";
            delta_u_true: f64, Width::Cols(2), Info::Key, info, "True residual, `n x 2`, N m.";
            delta_u_measured: f64, Width::Cols(2), Info::Key, info, "Measured residual, `n x 2`, N m.";
            u_d: f64, Width::Cols(2), Info::Key, info, "Baseline torque u_d, `n x 2`, N m.";
            torque: f64, Width::Cols(2), Info::Key, info, "Torque sent to the plant, `n x 2`, N m.";
            error: f64, Width::Cols(2), Info::Key, info, "Tracking (or LOS) error, `n x 2`, rad.";
            state: f64, Width::Cols(4), Info::Key, state, "True state, `n x 4`.";
            qdd: f64, Width::Cols(2), Info::Key, info, "True acceleration, `n x 2`, rad/s^2.";
            diverged: bool, Width::One, Info::Key, info, "Diverged.";
            episode_key: i64, Width::Cols(2), Info::Key, key, "`(seed, episode)` of the episode the row belongs to (SAME_STEP: the one that ended), `n x 2`; int64 with the seed's bits (a seed >= 2^63 reads as seed - 2^64).";
            final_obs: f32, Width::Obs, Info::No, own, "SAME_STEP: the final observation of envs that ended in this step, `n x obs_dim`.";
            has_final: bool, Width::One, Info::No, own, "SAME_STEP: which rows of `final_obs` are valid.";
        }
    };
}
pub(crate) use batch_fields;

macro_rules! field_table {
    ($($name:ident: $ty:ty, $width:expr, $info:expr, $src:ident, $doc:literal;)*) => {
        /// Every output field, in the table's order.
        pub const FIELDS: &[Field] = &[$(Field {
            name: stringify!($name),
            dtype: <$ty as Element>::DTYPE,
            width: $width,
            info: $info,
            doc: $doc,
        }),*];
    };
}
batch_fields!(field_table);

/// The keys of Python's step infos, in order: `(key, field, column)`, the key's value being
/// column `column` of the field's row (or the whole row, `None`).
pub fn info_keys() -> Vec<(String, &'static str, Option<usize>)> {
    let mut keys = Vec::new();
    for f in FIELDS {
        match f.info {
            Info::No => {}
            Info::Key => keys.push((f.name.to_string(), f.name, None)),
            Info::Terms => {
                for (k, t) in TERM_NAMES.iter().enumerate() {
                    keys.push((format!("reward_{t}"), f.name, Some(k)));
                }
            }
        }
    }
    keys
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_info_keys_are_gymnasiums_in_their_order() {
        let keys: Vec<String> = info_keys().into_iter().map(|k| k.0).collect();
        assert_eq!(
            keys,
            [
                "reward_tracking",
                "reward_action",
                "reward_smoothness",
                "delta_u_true",
                "delta_u_measured",
                "u_d",
                "torque",
                "error",
                "state",
                "qdd",
                "diverged",
                "episode_key"
            ]
        );
        assert_eq!(FIELDS.len(), 17);
    }
}
