//! The inverse models of the controller side and the inverse–forward–inverse residual of
//! Figs. 10 and 13 (ARCHITECTURE.md §3). This is the one place where the residual is computed.
//!
//! `delta_u = u'_d - u_applied`: `u_applied` is the torque command the plant received and
//! `u'_d` the inverse dynamics, by the *ideal* model (or the *simple* one, Fig. 29), of the
//! motion the plant really made. It is the effective disturbance torque (Eqns 14/17), and a
//! compensator cancels it with `u = u_d - delta_u_hat`.

use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
use crate::math::{SinCos, State, Vec2};
use crate::model::closed_form::ClosedForm;
use crate::model::reduced::Reduced;
use crate::model::{Formulation, Model, Params};

/// Which inverse model turns motion into torque for the residual.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InverseModelKind {
    /// The full rigid-body inverse of the ideal parameters (Sec. III-B) — the default. It is
    /// evaluated in closed form ([`crate::model::closed_form`]), which equals the Newton–Euler
    /// reduced form to a few ulps (`tests/closed_form.rs`).
    #[default]
    Ideal,
    /// Decoupled rotating inertias `T_a = J_azz psi_dd`, `T_e = J_myy theta_dd` (Fig. 29).
    Simple,
}

/// The controller's inverse dynamics: the ideal model (Table values with the inertia
/// off-diagonals zeroed, CoGs as tabulated, consistent formulation, no friction, static level
/// base) or the simple one.
#[derive(Clone, Debug, PartialEq)]
pub struct InverseModel {
    kind: InverseModelKind,
    /// The ideal model's reduced form in closed form (a static level base, no friction): what
    /// the ideal kind evaluates (ARCHITECTURE.md §6).
    closed: ClosedForm,
    j_azz: f64,
    j_myy: f64,
}

impl InverseModel {
    /// The inverse model of `kind` for the nominal parameters `nominal` (usually the paper's).
    pub fn new(nominal: &Params, kind: InverseModelKind) -> Result<Self> {
        let ideal = Model::new(&nominal.ideal(), Formulation::Consistent)?;
        let closed = ClosedForm::new(&ideal).ok_or_else(|| GimbalError::config("model", "no closed form"))?;
        Ok(Self {
            closed,
            kind,
            j_azz: nominal.J_a[2][2],
            j_myy: nominal.J_m[1][1],
        })
    }

    /// [`InverseModel::new`] for the paper's nominal parameters (what every plant's residual and
    /// every PID use), built once per process and cloned.
    pub fn paper(kind: InverseModelKind) -> Result<Self> {
        Self::paper_shared(kind).cloned()
    }

    /// [`InverseModel::paper`], the process's one copy: the plants and PIDs of a batch refer to
    /// it instead of holding 144 bytes each, and it stays in the caches (ARCHITECTURE.md §6).
    pub fn paper_shared(kind: InverseModelKind) -> Result<&'static Self> {
        static MODELS: std::sync::OnceLock<std::result::Result<[InverseModel; 2], String>> = std::sync::OnceLock::new();
        let built = MODELS.get_or_init(|| {
            let p = Params::paper();
            Ok([
                Self::new(&p, InverseModelKind::Ideal).map_err(|e| e.to_string())?,
                Self::new(&p, InverseModelKind::Simple).map_err(|e| e.to_string())?,
            ])
        });
        match built {
            Ok([ideal, simple]) => Ok(match kind {
                InverseModelKind::Ideal => ideal,
                InverseModelKind::Simple => simple,
            }),
            Err(e) => Err(crate::error::GimbalError::config("params", e.clone())),
        }
    }

    /// Which model this is.
    pub fn kind(&self) -> InverseModelKind {
        self.kind
    }

    /// The reduced form of the ideal model at `x` (static base, no friction), from which
    /// [`InverseModel::torques`] and [`InverseModel::accelerations`] follow; `None` for the
    /// simple model.
    pub fn reduced_at(&self, x: &State) -> Result<Option<Reduced>> {
        self.reduced_at_with(x, SinCos::of(x.theta))
    }

    /// [`InverseModel::reduced_at`] with the sine and cosine of `x.theta` given (`sc`).
    #[inline]
    pub fn reduced_at_with(&self, x: &State, sc: SinCos) -> Result<Option<Reduced>> {
        match self.kind {
            InverseModelKind::Ideal => Ok(Some(self.closed.reduced_with(x, sc)?)),
            InverseModelKind::Simple => Ok(None),
        }
    }

    /// The torques `[T_a, T_e]` (N m) that produce `qdd` (rad/s^2) at `x`.
    pub fn torques(&self, x: &State, qdd: &Vec2) -> Result<Vec2> {
        match self.kind {
            InverseModelKind::Ideal => Ok(self.closed.reduced(x)?.torques(qdd)),
            InverseModelKind::Simple => Ok(self.simple_torques(qdd)),
        }
    }

    /// The accelerations (rad/s^2) that the torques `torque` (N m) produce at `x` by this model.
    pub fn accelerations(&self, x: &State, torque: &Vec2) -> Result<Vec2> {
        match self.kind {
            InverseModelKind::Ideal => self.closed.reduced(x)?.accelerations(torque),
            InverseModelKind::Simple => Ok(Vec2::new(torque.x / self.j_azz, torque.y / self.j_myy)),
        }
    }

    /// The residual `delta_u = u'_d - u_applied` for the motion `(x, qdd)`.
    pub fn residual(&self, x: &State, qdd: &Vec2, u_applied: &Vec2) -> Result<Vec2> {
        Ok(self.torques(x, qdd)? - u_applied)
    }

    /// [`InverseModel::residual`] with the sine and cosine of `x.theta` given (`sc`).
    #[inline]
    pub fn residual_with(&self, x: &State, sc: SinCos, qdd: &Vec2, u_applied: &Vec2) -> Result<Vec2> {
        let torques = match self.reduced_at_with(x, sc)? {
            Some(red) => red.torques(qdd),
            None => self.simple_torques(qdd),
        };
        Ok(torques - u_applied)
    }

    /// The simple model's torques for `qdd` (N m).
    fn simple_torques(&self, qdd: &Vec2) -> Vec2 {
        Vec2::new(self.j_azz * qdd.x, self.j_myy * qdd.y)
    }
}
