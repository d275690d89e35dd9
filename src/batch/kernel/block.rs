//! The SIMD kernel's storage (ARCHITECTURE.md §6, "Kernels"): the hot state of four envs as
//! struct-of-arrays ([`Block`], one [`Lane`] per quantity), what is the same for every env of the
//! batch ([`Consts`]), and the two transfers between an env and its lane: [`Block::load`] (the
//! env's episode into the lane, once after each reset or scalar step) and [`Block::sync`] (the lane
//! back into the env, where the scalar code or a query needs the env).
//!
//! An env's lane covers what a step on the usual path reads and writes: a static, level base with
//! the closed-form reduced model, no reactions, a noise-free gyro, torque actuation with the exact
//! current, Eqns 18–19 and a constant torque as the only disturbances, the paper's ideal inverse
//! model for the residual and (Compensation) the PID, one window and one substep count for the
//! batch. [`Block::load`] refuses an env off that path; it steps in the scalar code.

use super::lanes::{Lane, LANES};
use crate::control::pid::Pid;
use crate::math::{State, Vec2};
use crate::model::closed_form::ClosedForm;
use crate::model::reduced::Reduced;
use crate::model::BaseMotion;
use crate::plant::actuator::{Actuation, DriveOutput};
use crate::plant::disturbance::{DisturbanceTorques, Friction};
use crate::plant::integrator::CurrentModel;
use crate::plant::residual::{InverseModel, InverseModelKind, InverseRef};
use crate::plant::sensors::Measurement;
use crate::plant::Plant;
use crate::task::observation::PRIVILEGED_DIM;
use crate::task::{Env, StepInfo, TaskConfig, TaskKind};

/// The closed-form coefficients of one model per lane ([`ClosedForm`]'s fields).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct CfLanes {
    pub(crate) yaw: Lane,
    pub(crate) m: Lane,
    pub(crate) rma: [Lane; 2],
    pub(crate) gm: [Lane; 3],
    pub(crate) jxx: Lane,
    pub(crate) jzz: Lane,
    pub(crate) jxy: Lane,
    pub(crate) jxz: Lane,
    pub(crate) jyz: Lane,
    pub(crate) m22: Lane,
    pub(crate) weight: Lane,
}

impl CfLanes {
    fn set(&mut self, l: usize, c: &ClosedForm) {
        self.yaw.0[l] = c.yaw_inertia;
        self.m.0[l] = c.m_m;
        (self.rma[0].0[l], self.rma[1].0[l]) = (c.rma[0], c.rma[1]);
        for k in 0..3 {
            self.gm[k].0[l] = c.gm[k];
        }
        let [jxx, _, jzz, jxy, jxz, jyz] = c.jm;
        (
            self.jxx.0[l],
            self.jzz.0[l],
            self.jxy.0[l],
            self.jxz.0[l],
            self.jyz.0[l],
        ) = (jxx, jzz, jxy, jxz, jyz);
        self.m22.0[l] = c.m22;
        self.weight.0[l] = c.weight;
    }

    /// Every lane the coefficients of `c`.
    pub(crate) fn splat(c: &ClosedForm) -> Self {
        let mut s = Self::default();
        for l in 0..LANES {
            s.set(l, c);
        }
        s
    }
}

/// A reduced form per lane: `mass = [[m11, m12], [m12, m22]]`, `bias`.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct RedLanes {
    pub(crate) m11: Lane,
    pub(crate) m12: Lane,
    pub(crate) m22: Lane,
    pub(crate) bias: [Lane; 2],
}

impl RedLanes {
    fn set(&mut self, l: usize, r: &Reduced) {
        self.m11.0[l] = r.mass[(0, 0)];
        self.m12.0[l] = r.mass[(0, 1)];
        self.m22.0[l] = r.mass[(1, 1)];
        self.bias[0].0[l] = r.bias.x;
        self.bias[1].0[l] = r.bias.y;
    }
    fn get(&self, l: usize) -> Reduced {
        let (a, b, d) = (self.m11.0[l], self.m12.0[l], self.m22.0[l]);
        Reduced {
            mass: crate::math::Mat2::new(a, b, b, d),
            bias: Vec2::new(self.bias[0].0[l], self.bias[1].0[l]),
        }
    }
}

/// What every env of the batch shares: the task's settings, the Compensation PID's gains and
/// limits, the paper's ideal inverse model, the batch's substep count and acceleration window.
#[derive(Clone, Debug)]
pub(crate) struct Consts {
    pub(crate) compensation: bool,
    pub(crate) privileged: bool,
    pub(crate) scale: [f64; 2],
    pub(crate) reward: [f64; 3],
    pub(crate) control_dt: f64,
    pub(crate) episode_steps: u64,
    pub(crate) max_episode_steps: Option<u64>,
    /// PID per axis: `kp, kv, ki, kd`, then the acceleration and torque limits.
    pub(crate) gains: [[f64; 4]; 2],
    pub(crate) acc_limit: [f64; 2],
    pub(crate) torque_limit: [f64; 2],
    pub(crate) feedforward: f64,
    pub(crate) alpha: f64,
    pub(crate) pid_dt: f64,
    /// The paper's ideal inverse model (the residual's and the PID's).
    pub(crate) ideal: &'static InverseModel,
    pub(crate) ideal_cf: CfLanes,
    /// Physics substeps per step and the acceleration window of every env in lanes.
    pub(crate) n_sub: usize,
    pub(crate) window: usize,
}

impl Consts {
    /// The constants of a batch of `cfg`; `None` where no env of it can step in lanes (the
    /// Stabilization task, or a PID whose inverse model is not the paper's ideal one).
    pub(crate) fn new(cfg: &TaskConfig, pid: &Pid) -> Option<Self> {
        let compensation = match cfg.task {
            TaskKind::Compensation => true,
            TaskKind::Tracking => false,
            TaskKind::Stabilization => return None,
        };
        let ideal = InverseModel::paper_shared(InverseModelKind::Ideal).ok()?;
        let pc = pid.config();
        if compensation && !matches!(&pid.inverse, InverseRef::Shared(m) if std::ptr::eq(*m, ideal)) {
            return None;
        }
        let nominal = &cfg.randomization.nominal;
        let (dt, physics_dt) = (nominal.options.control_dt, nominal.options.physics_dt);
        let n_sub = ((dt / physics_dt) - 1e-9).ceil().max(1.0) as usize;
        let axis = |g: &crate::control::pid::PidAxis| [g.kp, g.kv, g.ki, g.kd];
        Some(Self {
            compensation,
            privileged: cfg.privileged,
            scale: cfg.action_scale(),
            reward: [cfg.reward.tracking, cfg.reward.action, cfg.reward.smoothness],
            control_dt: dt,
            episode_steps: cfg.episode_steps as u64,
            max_episode_steps: cfg.max_episode_steps.map(|m| m as u64),
            gains: [axis(&pc.azimuth), axis(&pc.elevation)],
            acc_limit: pc.acc_limit,
            torque_limit: pc.torque_limit,
            feedforward: if pc.feedforward { 1.0 } else { 0.0 },
            alpha: pid.alpha,
            pid_dt: pc.dt,
            ideal,
            ideal_cf: CfLanes::splat(&ideal.closed),
            n_sub,
            window: nominal.sensors.accel_window,
        })
    }

    /// Lanes of the acceleration ring per block: `window + 1` samples of two rates.
    pub(crate) fn ring_len(&self) -> usize {
        2 * (self.window + 1)
    }
}

/// Four envs' hot state, struct-of-arrays (module docs). Lane `l` holds env `4 b + l` of block
/// `b` while `valid[l]`; while `stale[l]` too, the env itself is behind its lane.
#[derive(Clone, Debug, Default)]
pub(crate) struct Block {
    // -- an episode's parameters
    pub(crate) cf: CfLanes,
    /// Motors per axis: `R`, `Kb`, `Kt`, `b`, `L / R`.
    pub(crate) r: [Lane; 2],
    pub(crate) kb: [Lane; 2],
    pub(crate) kt: [Lane; 2],
    pub(crate) b: [Lane; 2],
    pub(crate) tau: [Lane; 2],
    /// The step tables: `h`, the exponentials at the midpoint (1) and the end (2), the quadrature
    /// defects and the end-of-step decay.
    pub(crate) h: Lane,
    pub(crate) e: [[Lane; 2]; 2],
    pub(crate) phi: [[Lane; 2]; 2],
    pub(crate) dv: [Lane; 2],
    pub(crate) dp: [Lane; 2],
    pub(crate) end_e: [Lane; 2],
    pub(crate) i_max: [Lane; 2],
    pub(crate) v_max: [Lane; 2],
    pub(crate) paper_scale: Lane,
    pub(crate) d_const: [Lane; 2],
    pub(crate) res: [Lane; 2],
    pub(crate) bias: [Lane; 3],
    /// The gyro filter: `b0, b1, b2, a1, a2` (the same for its three channels).
    pub(crate) bw: [Lane; 5],
    pub(crate) bw_pass: [bool; LANES],
    pub(crate) sdt: Lane,
    pub(crate) priv_obs: [[f32; PRIVILEGED_DIM]; LANES],
    // -- the state
    pub(crate) x: [Lane; 4],
    pub(crate) cur: [Lane; 2],
    /// The reduced form at the end of the last step (the next step's first stage).
    pub(crate) red: RedLanes,
    pub(crate) t: Lane,
    pub(crate) qdd: [Lane; 2],
    pub(crate) volt: [Lane; 2],
    pub(crate) torque: [Lane; 2],
    pub(crate) sat: [[bool; 2]; LANES],
    pub(crate) shaft: [Lane; 2],
    /// The disturbance torques by component, means over the step.
    pub(crate) dist: [[Lane; 2]; 4],
    pub(crate) du_true: [Lane; 2],
    pub(crate) du_meas: [Lane; 2],
    /// The ideal inverse model at the measured state.
    pub(crate) ired: RedLanes,
    /// Gyro filter states per channel: `x1, x2, y1, y2`.
    pub(crate) filt: [[Lane; 4]; 3],
    pub(crate) ang: [Lane; 2],
    pub(crate) graw: [Lane; 3],
    pub(crate) gyro: [Lane; 3],
    pub(crate) rates: [Lane; 2],
    pub(crate) acc: [Lane; 2],
    pub(crate) integ: [Lane; 2],
    pub(crate) perr: [Lane; 2],
    pub(crate) deriv: [Lane; 2],
    pub(crate) lacc: [Lane; 2],
    pub(crate) started: [bool; LANES],
    pub(crate) prev: [Lane; 2],
    pub(crate) u_d: [Lane; 2],
    /// The last step's info: the baseline it started from, reward, terms, errors.
    pub(crate) info_ud: [Lane; 2],
    pub(crate) reward: Lane,
    pub(crate) terms: [Lane; 3],
    pub(crate) err: [Lane; 2],
    pub(crate) substeps: [u64; LANES],
    pub(crate) step: [u64; LANES],
    pub(crate) head: [usize; LANES],
    pub(crate) filled: [usize; LANES],
    pub(crate) needs_reset: [bool; LANES],
    pub(crate) valid: [bool; LANES],
    pub(crate) stale: [bool; LANES],
    /// The env's `plant_epoch` whose parameters the lane holds (a plant restarted in place keeps
    /// its parameters: the next load takes only its state).
    pub(crate) epoch: [u64; LANES],
}

/// A gyro filter channel's coefficients and pass-through flag.
fn coefs(c: &crate::plant::sensors::Butterworth2) -> [f64; 6] {
    [c.b0, c.b1, c.b2, c.a1, c.a2, f64::from(u8::from(c.pass))]
}

/// The plant of `env` if its episode can step in a lane (module docs).
fn lane_plant<'a>(env: &'a Env, k: &Consts) -> Option<&'a Plant> {
    let p = env.plant.as_ref()?;
    let d = &p.disturbance;
    let s = &p.sensors;
    let f = &s.filters;
    let end_ok = matches!(&p.end_reduced, Some((x, base, _)) if *x == p.x && *base == BaseMotion::STATIC);
    let plain = p.base_static
        && BaseMotion {
            euler321: p.euler,
            ..BaseMotion::STATIC
        } == BaseMotion::STATIC
        && p.closed.is_some()
        && !p.reactions
        && !s.is_noisy()
        && p.actuator.actuation == Actuation::Torque
        && p.actuator.current_model == CurrentModel::Exact
        && d.polynomial.is_none()
        && d.friction.yaw == Friction::None
        && d.friction.pitch == Friction::None
        && d.cable.yaw.is_none()
        && d.cable.pitch.is_none()
        && matches!(&p.inverse, InverseRef::Shared(m) if std::ptr::eq(*m, k.ideal))
        && p.n_sub == k.n_sub
        && s.history.len() == k.window + 1
        && f.iter().all(|c| coefs(c) == coefs(&f[0]))
        && end_ok;
    let pid_ok = !k.compensation || env.shared_inverse;
    (plain && pid_ok && !env.needs_reset).then_some(p)
}

impl Block {
    /// Put env `env`'s episode into lane `l` (`ring`: the block's acceleration rings), if it can
    /// step there (module docs); the lane is then valid and the env up to date.
    pub(crate) fn load(&mut self, ring: &mut [Lane], l: usize, env: &Env, k: &Consts) -> bool {
        self.valid[l] = false;
        self.stale[l] = false;
        let Some(p) = lane_plant(env, k) else {
            return false;
        };
        let Some(cf) = &p.closed else { return false };
        let Some((_, _, red)) = &p.end_reduced else {
            return false;
        };
        if self.epoch[l] != env.plant_epoch {
            self.load_params(l, env, p, cf, k);
            self.epoch[l] = env.plant_epoch;
        }
        self.load_state(ring, l, env, p, red);
        self.valid[l] = true;
        true
    }

    /// Lane `l`'s parameters from env `env`'s plant `p` (closed form `cf`).
    fn load_params(&mut self, l: usize, env: &Env, p: &Plant, cf: &ClosedForm, k: &Consts) {
        self.cf.set(l, cf);
        let tb = &p.tables;
        for a in 0..2 {
            let m = &p.motors.params[a];
            self.r[a].0[l] = m.r;
            self.kb[a].0[l] = m.kb;
            self.kt[a].0[l] = m.kt;
            self.b[a].0[l] = m.b;
            self.tau[a].0[l] = m.time_constant();
            for j in 0..2 {
                self.e[j][a].0[l] = tb.table.e[a][j + 1];
                self.phi[j][a].0[l] = tb.table.phi[a][j + 1];
            }
            (self.dv[a].0[l], self.dp[a].0[l]) = tb.defect[a];
            self.end_e[a].0[l] = tb.end_e[a];
            self.i_max[a].0[l] = p.actuator.current_limit[a];
            self.v_max[a].0[l] = p.actuator.voltage_limit[a];
            self.d_const[a].0[l] = p.disturbance.constant[a];
            self.res[a].0[l] = p.sensors.cfg.encoder_resolution[a];
        }
        self.h.0[l] = tb.h;
        self.paper_scale.0[l] = p.disturbance.paper_scale;
        let f = &p.sensors.filters[0];
        for (dst, v) in self.bw.iter_mut().zip([f.b0, f.b1, f.b2, f.a1, f.a2]) {
            dst.0[l] = v;
        }
        self.bw_pass[l] = f.pass;
        self.sdt.0[l] = p.sensors.dt;
        for c in 0..3 {
            self.bias[c].0[l] = p.sensors.cfg.gyro_bias[c];
        }
        let d = env.obs.len();
        if k.privileged {
            self.priv_obs[l].copy_from_slice(&env.obs[d - PRIVILEGED_DIM..]);
        }
    }

    /// Lane `l`'s state from env `env`, its plant `p` (the reduced form at its state `red`).
    fn load_state(&mut self, ring: &mut [Lane], l: usize, env: &Env, p: &Plant, red: &Reduced) {
        let x = p.x.to_array();
        for j in 0..4 {
            self.x[j].0[l] = x[j];
        }
        (self.cur[0].0[l], self.cur[1].0[l]) = (p.current.x, p.current.y);
        self.red.set(l, red);
        self.substeps[l] = p.substeps;
        let s = &p.sensors;
        for c in 0..3 {
            let f = &s.filters[c];
            for (dst, v) in self.filt[c].iter_mut().zip([f.x1, f.x2, f.y1, f.y2]) {
                dst.0[l] = v;
            }
        }
        for (slot, rates) in s.history.iter().enumerate() {
            ring[2 * slot].0[l] = rates[0];
            ring[2 * slot + 1].0[l] = rates[1];
        }
        self.head[l] = s.head;
        self.filled[l] = s.filled;
        let m = &s.last;
        for a in 0..2 {
            self.ang[a].0[l] = m.angles[a];
            self.rates[a].0[l] = m.rates[a];
            self.acc[a].0[l] = m.acc[a];
        }
        for c in 0..3 {
            self.graw[c].0[l] = m.gyro_raw[c];
            self.gyro[c].0[l] = m.gyro[c];
        }
        let pid = &env.pid;
        for a in 0..2 {
            self.integ[a].0[l] = pid.integral[a];
            self.perr[a].0[l] = pid.prev_rate_error[a];
            self.deriv[a].0[l] = pid.derivative[a];
            self.lacc[a].0[l] = pid.last_acc[a];
            self.prev[a].0[l] = env.prev_action[a];
            self.u_d[a].0[l] = env.u_d[a];
        }
        self.started[l] = pid.started;
        self.step[l] = env.step as u64;
        self.needs_reset[l] = env.needs_reset;
    }

    /// Write lane `l` back into its env `env` (`ring`: the block's rings): the plant, its sensors,
    /// the PID and the env's episode state, and the observation written again from them, as the
    /// scalar code would have left them. The env is then up to date (the lane stays valid).
    pub(crate) fn sync(&mut self, ring: &[Lane], l: usize, env: &mut Env) {
        if !(self.valid[l] && self.stale[l]) {
            return;
        }
        let g = |v: &Lane| v.0[l];
        let g2 = |v: &[Lane; 2]| Vec2::new(v[0].0[l], v[1].0[l]);
        let x = State::from_array([g(&self.x[0]), g(&self.x[1]), g(&self.x[2]), g(&self.x[3])]);
        let measured = Measurement {
            angles: [g(&self.ang[0]), g(&self.ang[1])],
            gyro_raw: [g(&self.graw[0]), g(&self.graw[1]), g(&self.graw[2])].into(),
            gyro: [g(&self.gyro[0]), g(&self.gyro[1]), g(&self.gyro[2])].into(),
            rates: [g(&self.rates[0]), g(&self.rates[1])],
            acc: [g(&self.acc[0]), g(&self.acc[1])],
        };
        let x_meas = State {
            psi: measured.angles[0],
            psi_dot: measured.rates[0],
            theta: measured.angles[1],
            theta_dot: measured.rates[1],
        };
        let drive_torque = g2(&self.torque);
        let (du_t, du_m, qdd) = (g2(&self.du_true), g2(&self.du_meas), g2(&self.qdd));
        if let Some(p) = env.plant.as_mut() {
            let base = BaseMotion {
                euler321: p.euler,
                ..BaseMotion::STATIC
            };
            p.x = x;
            p.current = g2(&self.cur);
            p.substeps = self.substeps[l];
            p.end_reduced = Some((x, base, self.red.get(l)));
            p.ideal_at_measured = Some((x_meas, self.ired.get(l)));
            let s = &mut p.sensors;
            for (slot, rates) in s.history.iter_mut().enumerate() {
                *rates = [ring[2 * slot].0[l], ring[2 * slot + 1].0[l]];
            }
            s.head = self.head[l];
            s.filled = self.filled[l];
            s.last = measured;
            for c in 0..3 {
                let f = &mut s.filters[c];
                [f.x1, f.x2, f.y1, f.y2] = self.filt[c].map(|v| v.0[l]);
            }
            p.signals = crate::plant::Signals {
                t: g(&self.t),
                state: x,
                qdd,
                current: p.current,
                drive: DriveOutput {
                    voltage: g2(&self.volt),
                    torque: drive_torque,
                    saturated: self.sat[l],
                },
                shaft_torque: g2(&self.shaft),
                disturbance: DisturbanceTorques {
                    polynomial: g2(&self.dist[0]),
                    friction: g2(&self.dist[1]),
                    cable: g2(&self.dist[2]),
                    constant: g2(&self.dist[3]),
                },
                reactions: None,
                base,
                measured,
                delta_u_true: du_t,
                delta_u_measured: du_m,
            };
        }
        let pid = &mut env.pid;
        for a in 0..2 {
            pid.integral[a] = g(&self.integ[a]);
            pid.prev_rate_error[a] = g(&self.perr[a]);
            pid.derivative[a] = g(&self.deriv[a]);
            env.prev_action[a] = g(&self.prev[a]);
        }
        pid.last_acc = g2(&self.lacc);
        pid.started = self.started[l];
        env.u_d = g2(&self.u_d);
        env.step = self.step[l] as usize;
        env.needs_reset = self.needs_reset[l];
        env.info = self.info(l);
        env.write_obs();
        self.stale[l] = false;
    }

    /// The info of lane `l`'s last step (`Env::info` after it).
    pub(crate) fn info(&self, l: usize) -> StepInfo {
        let g = |v: &Lane| v.0[l];
        let g2 = |v: &[Lane; 2]| Vec2::new(v[0].0[l], v[1].0[l]);
        StepInfo {
            reward: g(&self.reward),
            terms: [g(&self.terms[0]), g(&self.terms[1]), g(&self.terms[2])],
            truncated: self.needs_reset[l],
            diverged: false,
            delta_u_true: g2(&self.du_true),
            delta_u_measured: g2(&self.du_meas),
            u_d: g2(&self.info_ud),
            torque: g2(&self.torque),
            saturated: self.sat[l],
            error: [g(&self.err[0]), g(&self.err[1])],
            // (written out: `[0, 1, 2, 3].map(..)` was left a call in some builds, 38
            // instructions an env-step)
            state: [g(&self.x[0]), g(&self.x[1]), g(&self.x[2]), g(&self.x[3])],
            qdd: g2(&self.qdd),
            step: self.step[l] as usize,
        }
    }
}
