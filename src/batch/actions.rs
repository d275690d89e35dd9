//! A step's actions, checked: every value finite, except in the rows of the envs that the step
//! resets instead of stepping (NEXT_STEP's autoreset). Their actions are ignored whatever they
//! are, as gymnasium's `SyncVectorEnv` ignores them (it resets such a sub-env without passing
//! its action), so a NaN there is no error (docs/ARCHITECTURE.md §4, its entry on actions).

use std::borrow::Cow;

use crate::{GimbalError, Result};

/// `actions` (`rows x 2`, row-major) for a step in which the env of row `r` is reset instead of
/// stepped where `resets(r)`: as they are when every value is finite (one branch-free pass,
/// which vectorises); else, when each non-finite value is in such a row, a copy in which they
/// are 0 (never read: the rows reset); else the error naming the first non-finite value of a
/// row that steps.
pub(crate) fn step_actions(actions: &[f64], mut resets: impl FnMut(usize) -> bool) -> Result<Cow<'_, [f64]>> {
    if actions.iter().fold(true, |ok, a| ok & a.is_finite()) {
        return Ok(Cow::Borrowed(actions));
    }
    if let Some(k) = (0..actions.len()).find(|&k| !actions[k].is_finite() && !resets(k / 2)) {
        return Err(GimbalError::non_finite(format!("actions[{}, {}]", k / 2, k % 2)));
    }
    Ok(Cow::Owned(
        actions.iter().map(|&a| if a.is_finite() { a } else { 0.0 }).collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finite_actions_are_taken_as_they_are() {
        let a = [0.5, -1.0, 0.0, 2.0];
        assert!(matches!(step_actions(&a, |_| false), Ok(Cow::Borrowed(b)) if b == a));
    }

    #[test]
    fn a_non_finite_action_is_refused_in_a_row_that_steps_and_ignored_in_one_that_resets() {
        let a = [0.5, f64::NAN, f64::INFINITY, 0.25, 1.0, f64::NEG_INFINITY];
        let named = |r: Result<Cow<'_, [f64]>>| r.err().map(|e| e.to_string());
        assert!(named(step_actions(&a, |_| false)).is_some_and(|e| e.contains("actions[0, 1]")));
        assert!(named(step_actions(&a, |r| r == 0)).is_some_and(|e| e.contains("actions[1, 0]")));
        assert!(named(step_actions(&a, |r| r != 2)).is_some_and(|e| e.contains("actions[2, 1]")));
        let taken = step_actions(&a, |r| r != 1 || a[2].is_finite());
        assert!(taken.is_err()); // (row 1 steps: its inf is refused)
        let all = [f64::NAN, 1.0, 0.5, -0.5, f64::NAN, f64::NAN];
        let kept = step_actions(&all, |r| r != 1).map(Cow::into_owned);
        assert_eq!(kept.ok(), Some(vec![0.0, 1.0, 0.5, -0.5, 0.0, 0.0]));
    }
}
