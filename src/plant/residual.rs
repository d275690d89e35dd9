//! The inverse models of the controller side and the inverse–forward–inverse residual of
//! Figs. 10 and 13 (ARCHITECTURE.md §3). This is the one place where the residual is computed.
//!
//! `delta_u = u'_d - u_applied`: `u_applied` is the torque command the plant received and
//! `u'_d` the inverse dynamics, by the *ideal* model (or the *simple* or the *detailed* one,
//! Fig. 29), of the motion the plant really made. It is the effective disturbance torque (Eqns 14/17), and a
//! compensator cancels it with `u = u_d - delta_u_hat`.

use serde::{Deserialize, Serialize};

use crate::error::{GimbalError, Result};
use crate::math::{SinCos, State, Vec2};
use crate::model::closed_form::ClosedForm;
use crate::model::reduced::Reduced;
use crate::model::{Formulation, Model, Params};
use crate::plant::disturbance::Friction;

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
    /// Sec. IV-D's detailed model: the plant's own rigid bodies (CoG offsets, axis misalignment,
    /// full inertia tensors: the dynamic mass unbalance) and its joint friction in steady motion,
    /// static level base. Built from a plant's parameters ([`InverseModel::detailed`]), so there
    /// is no process-wide copy of it.
    Detailed,
}

/// The controller's inverse dynamics: the ideal model (Table values with the inertia
/// off-diagonals zeroed, CoGs as tabulated, consistent formulation, no friction, static level
/// base) or the simple one.
#[derive(Clone, Debug, PartialEq)]
pub struct InverseModel {
    kind: InverseModelKind,
    /// The ideal model's reduced form in closed form (a static level base, no friction): what
    /// the ideal kind evaluates (ARCHITECTURE.md §6).
    pub(crate) closed: ClosedForm,
    j_azz: f64,
    j_myy: f64,
    /// The joint friction the detailed model adds (`[yaw, pitch]`; none for the other kinds).
    friction: [Friction; 2],
}

impl InverseModel {
    /// The inverse model of `kind` for the nominal parameters `nominal` (usually the paper's):
    /// the ideal and the simple model idealize them; the detailed one takes them as they are, with
    /// no friction ([`InverseModel::detailed`] adds it).
    pub fn new(nominal: &Params, kind: InverseModelKind) -> Result<Self> {
        let params = if kind == InverseModelKind::Detailed {
            nominal.clone()
        } else {
            nominal.ideal()
        };
        let model = Model::new(&params, Formulation::Consistent)?;
        let closed = ClosedForm::new(&model).ok_or_else(|| GimbalError::config("model", "no closed form"))?;
        Ok(Self {
            closed,
            kind,
            j_azz: nominal.J_a[2][2],
            j_myy: nominal.J_m[1][1],
            friction: [Friction::None; 2],
        })
    }

    /// Sec. IV-D's detailed model of a plant with parameters `params` and joint friction
    /// `friction` (`[yaw, pitch]`).
    pub fn detailed(params: &Params, friction: [Friction; 2]) -> Result<Self> {
        Ok(Self {
            friction,
            ..Self::new(params, InverseModelKind::Detailed)?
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
        match (built, kind) {
            (Ok([ideal, _]), InverseModelKind::Ideal) => Ok(ideal),
            (Ok([_, simple]), InverseModelKind::Simple) => Ok(simple),
            (Ok(_), InverseModelKind::Detailed) => Err(GimbalError::config(
                "inverse_model",
                "the detailed model is a plant's own (InverseModel::detailed): there is no shared copy",
            )),
            (Err(e), _) => Err(crate::error::GimbalError::config("params", e.clone())),
        }
    }

    /// Which model this is.
    pub fn kind(&self) -> InverseModelKind {
        self.kind
    }

    /// The reduced form of the ideal model at `x` (static base, no friction), from which
    /// [`InverseModel::torques`] and [`InverseModel::accelerations`] follow; `None` for the
    /// simple and the detailed model (whose friction the reduced form does not hold).
    pub fn reduced_at(&self, x: &State) -> Result<Option<Reduced>> {
        self.reduced_at_with(x, SinCos::of(x.theta))
    }

    /// [`InverseModel::reduced_at`] with the sine and cosine of `x.theta` given (`sc`).
    #[inline]
    pub fn reduced_at_with(&self, x: &State, sc: SinCos) -> Result<Option<Reduced>> {
        match self.kind {
            InverseModelKind::Ideal => Ok(Some(self.closed.reduced_with(x, sc)?)),
            InverseModelKind::Simple | InverseModelKind::Detailed => Ok(None),
        }
    }

    /// The detailed model's friction torques at the rates of `x`, N m.
    fn friction_torques(&self, x: &State) -> Vec2 {
        Vec2::new(
            self.friction[0].steady_torque(x.psi_dot),
            self.friction[1].steady_torque(x.theta_dot),
        )
    }

    /// The torques `[T_a, T_e]` (N m) that produce `qdd` (rad/s^2) at `x`.
    pub fn torques(&self, x: &State, qdd: &Vec2) -> Result<Vec2> {
        match self.kind {
            InverseModelKind::Ideal => Ok(self.closed.reduced(x)?.torques(qdd)),
            InverseModelKind::Simple => Ok(self.simple_torques(qdd)),
            InverseModelKind::Detailed => Ok(self.closed.reduced(x)?.torques(qdd) + self.friction_torques(x)),
        }
    }

    /// The accelerations (rad/s^2) that the torques `torque` (N m) produce at `x` by this model.
    pub fn accelerations(&self, x: &State, torque: &Vec2) -> Result<Vec2> {
        match self.kind {
            InverseModelKind::Ideal => self.closed.reduced(x)?.accelerations(torque),
            InverseModelKind::Simple => Ok(Vec2::new(torque.x / self.j_azz, torque.y / self.j_myy)),
            InverseModelKind::Detailed => self
                .closed
                .reduced(x)?
                .accelerations(&(torque - self.friction_torques(x))),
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
            None => self.torques(x, qdd)?,
        };
        Ok(torques - u_applied)
    }

    /// The simple model's torques for `qdd` (N m).
    fn simple_torques(&self, qdd: &Vec2) -> Vec2 {
        Vec2::new(self.j_azz * qdd.x, self.j_myy * qdd.y)
    }
}

/// An inverse model a plant or a controller refers to: the process's shared copy of the paper's
/// (ideal or simple; ARCHITECTURE.md §6), or an owned detailed one.
#[derive(Clone, Debug, PartialEq)]
pub enum InverseRef {
    /// [`InverseModel::paper_shared`].
    Shared(&'static InverseModel),
    /// A detailed model of one plant.
    Owned(Box<InverseModel>),
}

impl InverseRef {
    /// The model of `kind`: the shared one for ideal and simple, the detailed one of `params` and
    /// `friction` otherwise.
    pub fn new(kind: InverseModelKind, params: &Params, friction: [Friction; 2]) -> Result<Self> {
        match kind {
            InverseModelKind::Detailed => Ok(Self::Owned(Box::new(InverseModel::detailed(params, friction)?))),
            other => Ok(Self::Shared(InverseModel::paper_shared(other)?)),
        }
    }
}

impl std::ops::Deref for InverseRef {
    type Target = InverseModel;
    #[inline]
    fn deref(&self) -> &InverseModel {
        match self {
            Self::Shared(m) => m,
            Self::Owned(m) => m,
        }
    }
}
