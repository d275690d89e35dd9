//! The output buffers of a batch, derived from the field table ([`super::fields`]): owned
//! ([`Outputs`]) or borrowed ([`OutputsMut`], e.g. numpy arrays from Python), their size check,
//! how one env's step fills its rows, a buffer by name ([`Outputs::column`]) and the queries'
//! rows ([`query_row`]).

use super::fields::{batch_fields, Element, Field, FieldMask, Role, Width};
use crate::error::{GimbalError, Result};
use crate::math::Vec2;
use crate::task::{Env, EpisodeStats, StepInfo, N_TERMS};

/// A [`crate::task::StepInfo`] field as one env's row of its buffer.
trait AsRow<T> {
    fn as_row(&self) -> &[T];
}
impl AsRow<f64> for f64 {
    fn as_row(&self) -> &[f64] {
        std::slice::from_ref(self)
    }
}
impl AsRow<bool> for bool {
    fn as_row(&self) -> &[bool] {
        std::slice::from_ref(self)
    }
}
impl AsRow<i64> for i64 {
    fn as_row(&self) -> &[i64] {
        std::slice::from_ref(self)
    }
}
impl<const N: usize> AsRow<bool> for [bool; N] {
    fn as_row(&self) -> &[bool] {
        self
    }
}
impl<const N: usize> AsRow<f64> for [f64; N] {
    fn as_row(&self) -> &[f64] {
        self
    }
}
impl AsRow<f64> for Vec2 {
    fn as_row(&self) -> &[f64] {
        self.as_slice()
    }
}

/// The env's episode key as its `episode_key` row: `[seed, episode]` as int64, the bits of the
/// u64s (a seed of 2^63 or more reads as negative; numpy's `view(np.uint64)` gives it back), so
/// that clients whose tensors have no uint64 (torch) can hold it.
#[allow(clippy::cast_possible_wrap)]
pub(crate) fn episode_key_row(env: &Env) -> [i64; 2] {
    let (seed, episode) = env.episode_key();
    [seed as i64, episode as i64]
}

/// Env `$i`'s rows of the episode statistics' field `$name` (sources `episode` and `clock`) from
/// `$ep`, the statistics of the episode the step ended (`Some`), or zero (`None`); nothing for
/// the other sources.
macro_rules! gather_episode {
    (episode, $o:ident, $name:ident, $ep:ident, $rows:expr) => {
        match $ep {
            Some(e) => $o.$name[$rows].copy_from_slice(AsRow::as_row(&e.$name)),
            None => $o.$name[$rows].fill(Default::default()),
        }
    };
    (clock, $o:ident, $name:ident, $ep:ident, $rows:expr) => {
        gather_episode!(episode, $o, $name, $ep, $rows)
    };
    ($src:ident, $o:ident, $name:ident, $ep:ident, $rows:expr) => {};
}

/// Env `$i`'s rows of field `$name` after a step (`$stepped`) or a reset, by the field's source
/// (the episode statistics' fields: [`gather_episode`]).
macro_rules! gather_field {
    (own, $o:ident, $name:ident, $env:ident, $info:ident, $rows:expr, stepped_info) => {};
    (episode, $o:ident, $name:ident, $env:ident, $info:ident, $rows:expr, stepped_info) => {};
    (clock, $o:ident, $name:ident, $env:ident, $info:ident, $rows:expr, stepped_info) => {};
    (info, $o:ident, $name:ident, $key:ident, $info:ident, $rows:expr, stepped_info) => {
        $o.$name[$rows].copy_from_slice(AsRow::as_row(&$info.$name));
    };
    (key, $o:ident, $name:ident, $key:ident, $info:ident, $rows:expr, stepped_info) => {
        $o.$name[$rows].copy_from_slice(&$key);
    };
    (state, $o:ident, $name:ident, $key:ident, $info:ident, $rows:expr, stepped_info) => {
        $o.$name[$rows].copy_from_slice(AsRow::as_row(&$info.$name));
    };
    (own, $o:ident, $name:ident, $env:ident, $info:ident, $rows:expr, $stepped:expr) => {};
    (episode, $o:ident, $name:ident, $env:ident, $info:ident, $rows:expr, $stepped:expr) => {};
    (clock, $o:ident, $name:ident, $env:ident, $info:ident, $rows:expr, $stepped:expr) => {};
    (info, $o:ident, $name:ident, $env:ident, $info:ident, $rows:expr, $stepped:expr) => {
        if $stepped {
            $o.$name[$rows].copy_from_slice(AsRow::as_row(&$info.$name));
        } else {
            $o.$name[$rows].fill(Default::default());
        }
    };
    (key, $o:ident, $name:ident, $env:ident, $info:ident, $rows:expr, $stepped:expr) => {
        $o.$name[$rows].copy_from_slice(&episode_key_row($env));
    };
    (state, $o:ident, $name:ident, $env:ident, $info:ident, $rows:expr, $stepped:expr) => {
        if $stepped {
            $o.$name[$rows].copy_from_slice(AsRow::as_row(&$info.$name));
        } else if let Some(p) = $env.plant() {
            $o.$name[$rows].copy_from_slice(&p.signals().state.to_array());
        } else {
            // before its first reset (every row is written: Python's lent arrays rely on it)
            $o.$name[$rows].fill(Default::default());
        }
    };
}

/// The bits of field `$name` for [`Outputs::bits`], unless its source is a clock.
macro_rules! field_bits {
    (clock, $v:ident, $self:ident, $name:ident) => {};
    ($src:ident, $v:ident, $self:ident, $name:ident) => {
        $v.push((
            stringify!($name),
            $self.$name.iter().map(|x| Element::bits(*x)).collect(),
        ))
    };
}

/// A buffer's elements, whatever their type ([`Outputs::column`]).
#[derive(Clone, Copy, Debug)]
pub enum Column<'a> {
    /// float32.
    F32(&'a [f32]),
    /// float64.
    F64(&'a [f64]),
    /// bool.
    Bool(&'a [bool]),
    /// int64.
    I64(&'a [i64]),
}

/// A buffer's elements as a [`Column`].
trait AsColumn: Sized {
    fn column(v: &[Self]) -> Column<'_>;
}
impl AsColumn for f32 {
    fn column(v: &[Self]) -> Column<'_> {
        Column::F32(v)
    }
}
impl AsColumn for f64 {
    fn column(v: &[Self]) -> Column<'_> {
        Column::F64(v)
    }
}
impl AsColumn for bool {
    fn column(v: &[Self]) -> Column<'_> {
        Column::Bool(v)
    }
}
impl AsColumn for i64 {
    fn column(v: &[Self]) -> Column<'_> {
        Column::I64(v)
    }
}

macro_rules! outputs {
    ($($name:ident: $ty:ty, $width:expr, $role:expr, $src:ident, $wire:expr, $doc:literal;)*) => {
        /// The outputs of the last `reset`/`step`, one row per env.
        #[derive(Clone, Debug, Default)]
        pub struct Outputs {
            $(#[doc = $doc] pub $name: Vec<$ty>,)*
        }

        /// Mutable views of the output buffers (numpy arrays from Python, or an [`Outputs`]).
        pub struct OutputsMut<'a> {
            $(#[doc = $doc] pub $name: &'a mut [$ty],)*
        }

        impl Outputs {
            /// Buffers for `n` envs with `obs_dim` observations.
            pub fn new(n: usize, obs_dim: usize) -> Self {
                Self {
                    $($name: vec![<$ty>::default(); n * $width.per_env(obs_dim)],)*
                }
            }
            /// The mutable view.
            pub fn view(&mut self) -> OutputsMut<'_> {
                OutputsMut {
                    $($name: &mut self.$name,)*
                }
            }

            /// Every element set to its type's [`Element::marker`] (`second`: the other one):
            /// a buffer that a write has to overwrite whole.
            pub fn fill_markers(&mut self, second: bool) {
                $(self.$name.fill(<$ty as Element>::marker(second));)*
            }

            /// Every field's name and the bits of its elements ([`Element::bits`]), in the
            /// table's order, but the wall times (source `clock`), which differ from run to run.
            #[allow(clippy::vec_init_then_push, reason = "one push per field of the table, none for a wall time")]
            pub fn bits(&self) -> Vec<(&'static str, Vec<u64>)> {
                let mut v = Vec::new();
                $(field_bits!($src, v, self, $name);)*
                v
            }

            /// The buffer of the field named `name`.
            pub fn column(&self, name: &str) -> Option<Column<'_>> {
                match name {
                    $(stringify!($name) => Some(AsColumn::column(&self.$name)),)*
                    _ => None,
                }
            }
        }

        impl<'a> OutputsMut<'a> {
            /// The same views, borrowed for a shorter time.
            pub(super) fn reborrow(&mut self) -> OutputsMut<'_> {
                OutputsMut {
                    $($name: &mut *self.$name,)*
                }
            }

            /// The rows of envs `..k` and of envs `k..` (`d` observations per env), as two views.
            pub(super) fn split_at(self, k: usize, d: usize) -> (OutputsMut<'a>, OutputsMut<'a>) {
                $(let $name = self.$name.split_at_mut(k * $width.per_env(d));)*
                (OutputsMut { $($name: $name.0,)* }, OutputsMut { $($name: $name.1,)* })
            }
        }

        /// Raw pointers to the buffers of an [`Outputs`] (whose buffers never reallocate), for
        /// writers of disjoint rows on several threads (the engine's staging rows).
        pub(super) struct OutputsPtr {
            $($name: *mut $ty,)*
        }

        impl Outputs {
            /// The pointers to the buffers (valid while `self` lives and is not resized).
            pub(super) fn ptr(&mut self) -> OutputsPtr {
                OutputsPtr {
                    $($name: self.$name.as_mut_ptr(),)*
                }
            }
        }

        impl OutputsPtr {
            /// Rows `i..i + k` (`d` observations each) as a view of `k` rows (row 0 is row
            /// `i`).
            ///
            /// SAFETY (callers): the buffers hold those rows and live for `'a`, and no other
            /// view of them is used while this one lives.
            #[allow(unsafe_code)]
            pub(super) unsafe fn rows<'a>(&self, i: usize, k: usize, d: usize) -> OutputsMut<'a> {
                // SAFETY: the caller's
                unsafe {
                    OutputsMut {
                        $($name: std::slice::from_raw_parts_mut(
                            self.$name.add(i * $width.per_env(d)),
                            k * $width.per_env(d),
                        ),)*
                    }
                }
            }

            /// Row `i` (`d` observations) as a one-row view ([`OutputsPtr::rows`]).
            ///
            /// SAFETY (callers): as [`OutputsPtr::rows`]'s, for row `i`.
            #[allow(unsafe_code)]
            pub(super) unsafe fn row<'a>(&self, i: usize, d: usize) -> OutputsMut<'a> {
                // SAFETY: the caller's
                unsafe { self.rows(i, 1, d) }
            }

            /// The rows of envs `ids` into rows `0..ids.len()` of `out` (`d` observations per
            /// env), field by field: one pass over each buffer (a copy of the rows env by env, each
            /// field of the table in turn, made `recv` cost about a third of the stepping of its
            /// envs; ARCHITECTURE.md §6, "Async that overlaps"), one copy per run of consecutive
            /// envs (the workers finish their shares in env order, so a `recv` of 2048 envs is a
            /// few dozen runs: row by row, the one-value fields were a copy of a byte or eight).
            ///
            /// SAFETY (callers): the buffers hold the rows of `ids`, and no other view of those
            /// rows is used meanwhile.
            /// Only the buffers of `fields` are copied; the others' rows are left as they were.
            #[allow(unsafe_code)]
            pub(super) unsafe fn gather_into(&self, ids: &[usize], out: &mut OutputsMut<'_>, d: usize, fields: FieldMask) {
                let runs = consecutive_runs(ids);
                let mut index = 0;
                $(
                    if fields.contains(index) {
                        let w = $width.per_env(d);
                        let dst = &mut out.$name[..ids.len() * w];
                        for &(i, j, len) in &runs {
                            // SAFETY: the caller's
                            let src = unsafe { std::slice::from_raw_parts(self.$name.add(i * w), len * w) };
                            dst[j * w..(j + len) * w].copy_from_slice(src);
                        }
                    }
                    index += 1;
                )*
                let _ = index;
            }
        }

        impl OutputsMut<'_> {
            /// Whether every buffer of `fields` holds at least `k` rows (a `recv` of `k` envs
            /// writes rows `0..k` of those only; the others may be empty).
            pub(super) fn check_rows(&self, k: usize, d: usize, fields: FieldMask) -> Result<()> {
                let mut index = 0;
                let mut fits = true;
                $(
                    fits &= !fields.contains(index) || self.$name.len() >= k * $width.per_env(d);
                    index += 1;
                )*
                let _ = index;
                if fits {
                    Ok(())
                } else {
                    Err(GimbalError::Shape {
                        what: "output buffers".into(),
                        expected: format!("at least {k} rows x {d} observations in the buffers received"),
                        got: "fewer".into(),
                    })
                }
            }

            pub(super) fn check(&self, n: usize, d: usize) -> Result<()> {
                if $(self.$name.len() == n * $width.per_env(d))&&* {
                    Ok(())
                } else {
                    Err(GimbalError::Shape {
                        what: "output buffers".into(),
                        expected: format!("{n} envs x {d} observations"),
                        got: "other sizes".into(),
                    })
                }
            }

            /// Env `i`'s rows after a step (`stepped`) or a reset: its observation, `stepped`,
            /// `terminated` (always false) and the fields of [`OutputsMut::gather_step`].
            pub(super) fn gather_env(&mut self, i: usize, d: usize, env: &Env, stepped: bool) {
                if stepped {
                    let info = env.info();
                    let episode = info.truncated.then(|| env.episode_stats());
                    return self.gather_stepped(i, d, env.obs(), info, episode_key_row(env), episode.as_ref());
                }
                self.obs[i * d..(i + 1) * d].copy_from_slice(env.obs());
                self.stepped[i] = stepped;
                self.gather_step(i, d, env, stepped);
                self.terminated[i] = false;
            }

            /// Row `i` of a step: the observation `obs`, the step's `info`, the episode key `key`
            /// and the statistics of the episode the step ended (`episode`; `None`: it goes on,
            /// zero rows), what [`OutputsMut::gather_env`] writes for an env that stepped, from
            /// values the caller holds (the SIMD kernel's lanes).
            pub(super) fn gather_stepped(
                &mut self,
                i: usize,
                d: usize,
                obs: &[f32],
                info: &StepInfo,
                key: [i64; 2],
                episode: Option<&EpisodeStats>,
            ) {
                self.obs[i * d..(i + 1) * d].copy_from_slice(obs);
                self.stepped[i] = true;
                $(gather_field!(
                    $src,
                    self,
                    $name,
                    key,
                    info,
                    i * $width.per_env(d)..(i + 1) * $width.per_env(d),
                    stepped_info
                );)*
                $(gather_episode!($src, self, $name, episode, i * $width.per_env(d)..(i + 1) * $width.per_env(d));)*
                self.terminated[i] = false;
            }

            /// Env `i`'s rows of the fields its step info fills: the step's values if it
            /// `stepped`, else those of a reset (zero; the state of its plant); the episode's
            /// statistics if the step ended it (else zero).
            pub(super) fn gather_step(&mut self, i: usize, d: usize, env: &Env, stepped: bool) {
                let info = env.info();
                $(gather_field!(
                    $src,
                    self,
                    $name,
                    env,
                    info,
                    i * $width.per_env(d)..(i + 1) * $width.per_env(d),
                    stepped
                );)*
                // the statistics' rows under one test of whether the step ended the episode
                if stepped && info.truncated {
                    let episode = Some(env.episode_stats());
                    $(gather_episode!($src, self, $name, episode, i * $width.per_env(d)..(i + 1) * $width.per_env(d));)*
                } else {
                    let episode: Option<crate::task::EpisodeStats> = None;
                    $(gather_episode!($src, self, $name, episode, i * $width.per_env(d)..(i + 1) * $width.per_env(d));)*
                }
            }
        }
    };
}
batch_fields!(outputs);

/// A query's row for `env` ([`super::fields::QUERIES`]).
#[derive(Clone, Debug, PartialEq)]
pub enum QueryRow {
    /// int64 values.
    I64(Vec<i64>),
    /// float64 values.
    F64(Vec<f64>),
}

/// The row of query `q` for `env`'s current episode (`None`: `q` is not a query).
pub fn query_row(q: &Field, env: &Env) -> Option<QueryRow> {
    debug_assert!(q.query && q.role == Role::Reset);
    match q.name {
        "episode_key" => Some(QueryRow::I64(episode_key_row(env).to_vec())),
        "plant_params" => {
            let mut row = vec![0.0; q.width.per_env(0)];
            env.plant_params(&mut row);
            Some(QueryRow::F64(row))
        }
        _ => None,
    }
}

/// `ids` as runs of consecutive envs: `(first env, first position in ids, length)`, in order.
fn consecutive_runs(ids: &[usize]) -> Vec<(usize, usize, usize)> {
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    for (j, &i) in ids.iter().enumerate() {
        match runs.last_mut() {
            Some((first, _, len)) if *first + *len == i => *len += 1,
            _ => runs.push((i, j, 1)),
        }
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::consecutive_runs;

    #[test]
    fn runs_of_consecutive_envs() {
        assert_eq!(consecutive_runs(&[]), vec![]);
        assert_eq!(consecutive_runs(&[3]), vec![(3, 0, 1)]);
        assert_eq!(
            consecutive_runs(&[4, 5, 6, 0, 1, 9, 8, 10]),
            vec![(4, 0, 3), (0, 3, 2), (9, 5, 1), (8, 6, 1), (10, 7, 1)]
        );
    }
}
