//! The models of a step in lanes ([`super::step`]): the reduced form (`Reduced`'s torques and
//! accelerations), the closed-form model (`ClosedForm::reduced_with`) and the disturbances of a
//! plant on the lanes' path (Eqns 18–19 and a constant torque), each the scalar code's expressions
//! in its order.

use super::block::{CfLanes, RedLanes};
use super::lanes::{finite, F64s, Lane};
use crate::plant::disturbance::polynomial::paper_torques_of;

/// A reduced form in lanes.
#[derive(Clone, Copy)]
pub(super) struct Red<V> {
    pub(super) m11: V,
    pub(super) m12: V,
    pub(super) m22: V,
    pub(super) b0: V,
    pub(super) b1: V,
}

impl<V: F64s> Red<V> {
    #[inline(always)]
    pub(super) fn load(r: &RedLanes) -> Self {
        Self {
            m11: V::load(&r.m11),
            m12: V::load(&r.m12),
            m22: V::load(&r.m22),
            b0: V::load(&r.bias[0]),
            b1: V::load(&r.bias[1]),
        }
    }

    #[inline(always)]
    pub(super) fn store(&self, r: &mut RedLanes, ok: V::M) {
        put(&mut r.m11, ok, self.m11);
        put(&mut r.m12, ok, self.m12);
        put(&mut r.m22, ok, self.m22);
        put(&mut r.bias[0], ok, self.b0);
        put(&mut r.bias[1], ok, self.b1);
    }

    /// `Reduced::torques`: `M qdd + h`.
    #[inline(always)]
    pub(super) fn torques(&self, q: [V; 2]) -> [V; 2] {
        [
            self.m11 * q[0] + self.m12 * q[1] + self.b0,
            self.m12 * q[0] + self.m22 * q[1] + self.b1,
        ]
    }

    /// `Reduced::accelerations` of the torques `t`, with the lanes where it succeeds.
    #[inline(always)]
    pub(super) fn accelerations(&self, t: [V; 2]) -> ([V; 2], V::M) {
        let rhs = [t[0] - self.b0, t[1] - self.b1];
        let det = self.m11 * self.m22 - self.m12 * self.m12;
        let ok = finite(det) & det.abs().gt(V::splat(1e-300));
        let a = [
            (self.m22 * rhs[0] - self.m12 * rhs[1]) / det,
            (self.m11 * rhs[1] - self.m12 * rhs[0]) / det,
        ];
        (a, ok & finite(a[0]) & finite(a[1]))
    }
}

/// `lane = ok ? v : lane`.
#[inline(always)]
pub(super) fn put<V: F64s>(lane: &mut Lane, ok: V::M, v: V) {
    V::select(ok, v, V::load(lane)).store(lane);
}

/// `ClosedForm::reduced_with` at the pitch angle's sine `s` and cosine `c` and the rates `wa`,
/// `wm`, with the lanes where it is finite.
#[inline(always)]
pub(super) fn closed<V: F64s>(cf: &CfLanes, s: V, c: V, wa: V, wm: V) -> (Red<V>, V::M) {
    let l = V::load;
    let k = V::splat;
    let (gx, gy, gz) = (l(&cf.gm[0]), l(&cf.gm[1]), l(&cf.gm[2]));
    let (jxx, jzz, jxy, jxz, jyz) = (l(&cf.jxx), l(&cf.jzz), l(&cf.jxy), l(&cf.jxz), l(&cf.jyz));
    let m = l(&cf.m);
    let qx = c * gx + s * gz;
    let qz = c * gz - s * gx;
    let px = l(&cf.rma[0]) + qx;
    let py = l(&cf.rma[1]) + gy;
    let m11 = l(&cf.yaw) + m * (px * px + py * py) + jxx * s * s + jzz * c * c - k(2.0) * jxz * s * c;
    let m12 = jyz * c - m * py * qz - jxy * s;
    let dm11 = k(2.0) * m * px * qz + k(2.0) * (jxx - jzz) * s * c - k(2.0) * jxz * (c * c - s * s);
    let dm12 = m * py * qx - jxy * c - jyz * s;
    let b0 = dm11 * wa * wm + dm12 * wm * wm;
    let b1 = k(-0.5) * dm11 * wa * wa - l(&cf.weight) * qx;
    let m22 = l(&cf.m22);
    let ok = finite(m11) & finite(m12) & finite(m22) & finite(b0) & finite(b1);
    (Red { m11, m12, m22, b0, b1 }, ok)
}

/// Eqns 18–19 (`disturbance::paper_torques`) at `x`.
#[inline(always)]
fn paper_torques<V: F64s>(x: &[V; 4]) -> [V; 2] {
    paper_torques_of(x[0], x[1], x[2], x[3], V::splat)
}

/// `DisturbanceConfig::torques` of a plant whose disturbances are Eqns 18–19 scaled by `scale`
/// and the constant `constant` (no friction, no cable): the components `[polynomial, friction,
/// cable, constant]` and their total.
#[inline(always)]
pub(super) fn disturbance<V: F64s>(x: &[V; 4], scale: V, constant: [V; 2]) -> ([[V; 2]; 4], [V; 2]) {
    let z = V::splat(0.0);
    let pt = paper_torques(x);
    let on = scale.ne(z);
    let poly = [V::select(on, z + pt[0] * scale, z), V::select(on, z + pt[1] * scale, z)];
    // `-Friction::None.torque(..)`, and no cable
    let fric = [V::splat(-0.0); 2];
    let cable = [z; 2];
    let total = [
        poly[0] + fric[0] + cable[0] + constant[0],
        poly[1] + fric[1] + cable[1] + constant[1],
    ];
    ([poly, fric, cable, constant], total)
}
