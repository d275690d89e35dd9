//! One step of a block's lanes (ARCHITECTURE.md §6, "Kernels"): the env's action, the drive, the
//! RK4 step of the reduced-form dynamics with the motors' exact currents, the sensors, the
//! residuals, the reward, the Compensation PID and the observation, for four envs in one
//! instruction stream.
//!
//! Every expression is the scalar code's, in its order (`task/env.rs`, `plant/mod.rs`,
//! `plant/integrator.rs`, `plant/actuator.rs`, `plant/sensors.rs`, `plant/disturbance`,
//! `model/closed_form.rs`, `control/pid.rs`, `task/reward.rs`, `task/observation.rs`), with the
//! branches of its usual path as lane selects, so each lane gets its env's bits. Where the scalar
//! code would leave that path (an error, a divergence, a PID output that is not finite) the lane
//! is not committed: [`step`] leaves its state as it was and reports it, and the engine steps that
//! env with the scalar code instead.

use super::block::{Block, Consts};
use super::lanes::{clamp, finite, max, min, round, F64s, Lane, Mask, LANES};
use super::model::{closed, disturbance, put, Red};
use super::sincos::sin_cos;
use crate::plant::DIVERGENCE_RATE;
use crate::reference::RefSample;
use crate::task::observation::{MAX_OBS_DIM, OBS_BOUND, PRIVILEGED_DIM};

/// The lanes of the per-lane values `v`.
#[inline(always)]
fn gather<V: F64s>(v: [f64; LANES]) -> V {
    V::from_array(v)
}

/// Axis `ax` of the references `r` per lane: position, velocity and acceleration.
#[inline(always)]
fn reference<V: F64s>(r: &[[RefSample; 2]; LANES], ax: usize) -> [V; 3] {
    let (a, b, c, d) = (&r[0][ax], &r[1][ax], &r[2][ax], &r[3][ax]);
    [
        gather([a.pos, b.pos, c.pos, d.pos]),
        gather([a.vel, b.vel, c.vel, d.vel]),
        gather([a.acc, b.acc, c.acc, d.acc]),
    ]
}

/// A lane mask from per-lane flags.
#[inline(always)]
fn mask<V: F64s>(f: &[bool; LANES]) -> V::M {
    V::M::from_bits(u8::from(f[0]) | u8::from(f[1]) << 1 | u8::from(f[2]) << 2 | u8::from(f[3]) << 3)
}

/// The motors' parameters and the drive of a step, as the stage torques use them.
struct Drive<V> {
    volt: [V; 2],
    kb: [V; 2],
    r: [V; 2],
    kt: [V; 2],
    bm: [V; 2],
    offset: [V; 2],
    kb_r: [V; 2],
    w0: [V; 2],
}

/// `Motors::stage_torque` at stage `j` of the tables (0 the start, 1 the midpoint, 2 the end)
/// for the stage state `xs`.
#[inline(always)]
fn stage_torque<V: F64s>(b: &Block, dr: &Drive<V>, xs: &[V; 4], j: usize) -> [V; 2] {
    let mut t = [V::splat(0.0); 2];
    for ax in 0..2 {
        let w = xs[2 * ax + 1];
        let (e, phi) = if j == 0 {
            (V::splat(1.0), V::splat(1.0))
        } else {
            (V::load(&b.e[j - 1][ax]), V::load(&b.phi[j - 1][ax]))
        };
        let steady = (dr.volt[ax] - dr.kb[ax] * w) / dr.r[ax];
        let i = steady + dr.offset[ax] * e + dr.kb_r[ax] * (w - dr.w0[ax]) * phi;
        t[ax] = dr.kt[ax] * i - dr.bm[ax] * w;
    }
    t
}

/// `sensors::quantize`: `angle` to the encoder's `res` (0: exact).
#[inline(always)]
fn quantize<V: F64s>(angle: V, res: V) -> V {
    V::select(res.gt(V::splat(0.0)), round(angle / res) * res, angle)
}

/// Per lane, what the engine hands the kernel: the action and the references at the plant's
/// new time and at the baseline's time (`Env::reference_at`, evaluated by the caller in the
/// scalar code's order).
pub(crate) struct Inputs {
    pub(crate) action: [[f64; 2]; LANES],
    pub(crate) r_sig: [[RefSample; 2]; LANES],
    pub(crate) r_base: [[RefSample; 2]; LANES],
}

/// Step the lanes `active` of `b` (`ring`: its acceleration rings) under `input`, writing each
/// committed lane's observation into `obs`. Returns the committed lanes: the others of `active`
/// are as they were (module docs).
#[inline(always)]
pub(crate) fn step<V: F64s>(
    k: &Consts,
    b: &mut Block,
    ring: &mut [Lane],
    active: u8,
    input: &Inputs,
    obs: &mut [[f32; MAX_OBS_DIM]; LANES],
) -> u8 {
    let s = V::splat;
    let ld = V::load;
    let z = s(0.0);
    let mut ok = V::M::from_bits(active);

    // -- Env::step: the action and the command
    let act = &input.action;
    let a_raw: [V; 2] = [
        gather([act[0][0], act[1][0], act[2][0], act[3][0]]),
        gather([act[0][1], act[1][1], act[2][1], act[3][1]]),
    ];
    let a = [clamp(a_raw[0], s(-1.0), s(1.0)), clamp(a_raw[1], s(-1.0), s(1.0))];
    let add = [a[0] * s(k.scale[0]), a[1] * s(k.scale[1])];
    let u_d_old = [ld(&b.u_d[0]), ld(&b.u_d[1])];
    let cmd = if k.compensation {
        [u_d_old[0] + add[0], u_d_old[1] + add[1]]
    } else {
        add
    };
    ok = ok & finite(cmd[0]) & finite(cmd[1]);

    // -- Plant::step: the drive (torque actuation: T2V at the measured rates, the limits)
    let h = ld(&b.h);
    let x_start = [ld(&b.x[0]), ld(&b.x[1]), ld(&b.x[2]), ld(&b.x[3])];
    let mut dr = Drive {
        volt: [z; 2],
        kb: [ld(&b.kb[0]), ld(&b.kb[1])],
        r: [ld(&b.r[0]), ld(&b.r[1])],
        kt: [ld(&b.kt[0]), ld(&b.kt[1])],
        bm: [ld(&b.b[0]), ld(&b.b[1])],
        offset: [z; 2],
        kb_r: [z; 2],
        w0: [z; 2],
    };
    let (r, kb, kt, bm) = (dr.r, dr.kb, dr.kt, dr.bm);
    let mut torque = [z; 2];
    let mut sat = [ok; 2];
    for ax in 0..2 {
        let (i_max, v_max) = (ld(&b.i_max[ax]), ld(&b.v_max[ax]));
        let t_max = kt[ax] * i_max;
        let t = clamp(cmd[ax], -t_max, t_max);
        let wm = ld(&b.rates[ax]);
        let v_cmd = r[ax] * (t + bm[ax] * wm) / kt[ax] + kb[ax] * wm;
        let w = x_start[2 * ax + 1];
        let lo = max(kb[ax] * w - r[ax] * i_max, -v_max);
        let hi = min(kb[ax] * w + r[ax] * i_max, v_max);
        let v = V::select(lo.le(hi), clamp(v_cmd, lo, hi), clamp(v_cmd, -v_max, v_max));
        dr.volt[ax] = v;
        sat[ax] = v.ne(v_cmd) | t.ne(cmd[ax]);
        torque[ax] = t;
    }
    let volt = dr.volt;

    // -- the substeps: RK4 with the exact current (rk4_step_tabled)
    let scale = ld(&b.paper_scale);
    let constant = [ld(&b.d_const[0]), ld(&b.d_const[1])];
    let mut x = x_start;
    let mut cur = [ld(&b.cur[0]), ld(&b.cur[1])];
    let mut shaft = [z; 2];
    let mut dist_mean = [[z; 2]; 4];
    let n_sub = s(k.n_sub as f64);
    let inv_n = s(1.0 / k.n_sub as f64);
    let weights = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];
    let mut red0 = Red::load(&b.red);
    for sub in 0..k.n_sub {
        let (x0, i0) = (x, cur);
        dr.w0 = [x0[1], x0[3]];
        for ax in 0..2 {
            dr.kb_r[ax] = kb[ax] / r[ax];
            dr.offset[ax] = i0[ax] - (volt[ax] - kb[ax] * dr.w0[ax]) / r[ax];
        }
        let mut sub_dist = [[z; 2]; 4];
        let mut kk = [[z; 4]; 4];
        let mut tq = [[z; 2]; 4];
        for st in 0..4 {
            let mut xs = x0;
            if st > 0 {
                let c = if st == 3 { h } else { s(0.5) * h };
                for j in 0..4 {
                    xs[j] = x0[j] + c * kk[st - 1][j];
                }
            }
            tq[st] = stage_torque(b, &dr, &xs, [0, 1, 1, 2][st]);
            let (parts, d) = disturbance(&xs, scale, constant);
            let w = s(weights[st]);
            for c in 0..4 {
                sub_dist[c][0] = sub_dist[c][0] + parts[c][0] * w;
                sub_dist[c][1] = sub_dist[c][1] + parts[c][1] * w;
            }
            // (the first stage of the first substep is the last step's end: its reduced form)
            if st > 0 || sub > 0 {
                let (sn, cs) = sin_cos(xs[2]);
                let (red, fine) = closed(&b.cf, sn, cs, xs[1], xs[3]);
                ok = ok & fine;
                if st == 0 {
                    red0 = red;
                }
                let (acc, fine) = red.accelerations([tq[st][0] + d[0], tq[st][1] + d[1]]);
                ok = ok & fine;
                kk[st] = [xs[1], acc[0], xs[3], acc[1]];
            } else {
                let (acc, fine) = red0.accelerations([tq[st][0] + d[0], tq[st][1] + d[1]]);
                ok = ok & fine;
                kk[st] = [xs[1], acc[0], xs[3], acc[1]];
            }
        }
        let h6 = h / s(6.0);
        let mut xn = x0;
        for j in 0..4 {
            xn[j] = x0[j] + h6 * (kk[0][j] + s(2.0) * kk[1][j] + s(2.0) * kk[2][j] + kk[3][j]);
        }
        let mut mean = [z; 2];
        for ax in 0..2 {
            mean[ax] = (tq[0][ax] + tq[1][ax] * s(2.0) + tq[2][ax] * s(2.0) + tq[3][ax]) / s(6.0);
        }
        // the current's transient, integrated exactly with the start's mass matrix
        for ax in 0..2 {
            let amp = kt[ax] * dr.offset[ax];
            let skip = amp.eq(z);
            let unit = if ax == 0 { [amp, z] } else { [z, amp] };
            let (dir, fine) = red0.accelerations([unit[0] + red0.b0, unit[1] + red0.b1]);
            ok = ok & (skip | fine);
            let (dv, dp) = (ld(&b.dv[ax]), ld(&b.dp[ax]));
            let upd = [dir[0] * dp, dir[0] * dv, dir[1] * dp, dir[1] * dv];
            for j in 0..4 {
                xn[j] = V::select(skip, xn[j], xn[j] + upd[j]);
            }
            mean[ax] = V::select(skip, mean[ax], mean[ax] + amp * dv / h);
        }
        ok = ok & finite(xn[0]) & finite(xn[1]) & finite(xn[2]) & finite(xn[3]);
        for ax in 0..2 {
            let (e, tau) = (ld(&b.end_e[ax]), ld(&b.tau[ax]));
            let u0 = volt[ax] - kb[ax] * dr.w0[ax];
            let du = -kb[ax] * (xn[2 * ax + 1] - dr.w0[ax]) / h;
            cur[ax] = e * i0[ax] + (s(1.0) - e) * u0 / r[ax] + du * (h - tau * (s(1.0) - e)) / r[ax];
            ok = ok & finite(cur[ax]);
        }
        x = xn;
        for ax in 0..2 {
            shaft[ax] = shaft[ax] + mean[ax] / n_sub;
            for c in 0..4 {
                dist_mean[c][ax] = dist_mean[c][ax] + sub_dist[c][ax] * inv_n;
            }
        }
    }
    let limit = s(DIVERGENCE_RATE);
    ok = ok & !(x[1].abs().gt(limit) | x[3].abs().gt(limit));

    // -- the end of the step: accelerations, sensors, residuals
    let shaft_end = [kt[0] * cur[0] - bm[0] * x[1], kt[1] * cur[1] - bm[1] * x[3]];
    let (_, d_end) = disturbance(&x, scale, constant);
    let (sn, cs) = sin_cos(x[2]);
    let (red_end, fine) = closed(&b.cf, sn, cs, x[1], x[3]);
    ok = ok & fine;
    let (qdd, fine) = red_end.accelerations([shaft_end[0] + d_end[0], shaft_end[1] + d_end[1]]);
    ok = ok & fine;
    // the gyro on a static base: U2 theta_dot + R2(-theta) (U3 psi_dot + 0) + bias
    let one = s(1.0);
    let v = [z * x[1] + z, z * x[1] + z, one * x[1] + z];
    let cv = [
        cs * v[0] + z * v[1] + (-sn) * v[2],
        z * v[0] + one * v[1] + z * v[2],
        sn * v[0] + z * v[1] + cs * v[2],
    ];
    let u2 = [z * x[3], one * x[3], z * x[3]];
    let mut graw = [z; 3];
    for c in 0..3 {
        graw[c] = u2[c] + cv[c] + ld(&b.bias[c]);
    }
    let ang = [quantize(x[0], ld(&b.res[0])), quantize(x[2], ld(&b.res[1]))];
    let pass = mask::<V>(&b.bw_pass);
    let bw = [ld(&b.bw[0]), ld(&b.bw[1]), ld(&b.bw[2]), ld(&b.bw[3]), ld(&b.bw[4])];
    let mut filt = [[z; 4]; 3];
    let mut gyro = [z; 3];
    for c in 0..3 {
        let f = &b.filt[c];
        let (x1, x2, y1, y2) = (ld(&f[0]), ld(&f[1]), ld(&f[2]), ld(&f[3]));
        let y = bw[0] * graw[c] + bw[1] * x1 + bw[2] * x2 - bw[3] * y1 - bw[4] * y2;
        gyro[c] = V::select(pass, graw[c], y);
        filt[c] = [
            V::select(pass, x1, graw[c]),
            V::select(pass, x2, x1),
            V::select(pass, y1, y),
            V::select(pass, y2, y1),
        ];
    }
    let (msn, mcs) = sin_cos(ang[1]);
    let rates = [-msn * gyro[0] + mcs * gyro[2], gyro[1]];
    // the backward difference over the ring (per lane: each has its own head)
    let n = k.window + 1;
    let rt = [rates[0].to_array(), rates[1].to_array()];
    let sdt = ld(&b.sdt).to_array();
    let mut heads = [0usize; LANES];
    let mut filled = [0usize; LANES];
    let (mut old, mut span) = ([[0.0; LANES]; 2], [1.0; LANES]);
    let mut no_span = 0u8;
    for l in 0..LANES {
        let head = if b.head[l] + 1 == n { 0 } else { b.head[l] + 1 };
        filled[l] = (b.filled[l] + 1).min(n);
        let sp = filled[l].saturating_sub(1);
        let back = head + n - sp;
        let idx = if back >= n { back - n } else { back };
        for ax in 0..2 {
            // (`idx == head` only where `sp == 0`, whose difference is zero)
            old[ax][l] = if idx == head {
                rt[ax][l]
            } else {
                ring[2 * idx + ax].0[l]
            };
        }
        heads[l] = head;
        span[l] = sp as f64 * sdt[l];
        no_span |= u8::from(sp == 0) << l;
    }
    let (span_v, no_span) = (V::from_array(span), V::M::from_bits(no_span));
    let acc = [
        V::select(no_span, z, (rates[0] - V::from_array(old[0])) / span_v),
        V::select(no_span, z, (rates[1] - V::from_array(old[1])) / span_v),
    ];
    let (ired_true, fine) = closed(&k.ideal_cf, sn, cs, x[1], x[3]);
    ok = ok & fine;
    let tt = ired_true.torques(qdd);
    let du_true = [tt[0] - torque[0], tt[1] - torque[1]];
    let (ired, fine) = closed(&k.ideal_cf, msn, mcs, rates[0], rates[1]);
    ok = ok & fine;
    let tm = ired.torques(acc);
    let du_meas = [tm[0] - torque[0], tm[1] - torque[1]];

    // -- back in Env::step: error, reward, truncation, the baseline
    let mut steps = [0u64; LANES];
    let mut truncated = [false; LANES];
    // the episode's own end; a time limit (`max_episode_steps`) truncates an episode that goes on,
    // as gymnasium's TimeLimit does: its baseline and observation are those of the next step
    let mut ends = [false; LANES];
    for l in 0..LANES {
        steps[l] = b.step[l] + 1;
        ends[l] = steps[l] >= k.episode_steps;
        truncated[l] = ends[l] || k.max_episode_steps.is_some_and(|m| steps[l] >= m);
    }
    let rsig = [reference::<V>(&input.r_sig, 0), reference::<V>(&input.r_sig, 1)];
    let err = [rsig[0][0] - x[0], rsig[1][0] - x[2]];
    let deg = s(180.0f64 / std::f64::consts::PI);
    let [w_tr, w_a, w_s] = k.reward;
    let (d0, d1) = (err[0] * deg, err[1] * deg);
    let prev = [ld(&b.prev[0]), ld(&b.prev[1])];
    let terms = [
        -s(w_tr) * (d0 * d0 + d1 * d1),
        -s(w_a) * (a[0] * a[0] + a[1] * a[1]),
        -s(w_s) * ((a[0] - prev[0]) * (a[0] - prev[0]) + (a[1] - prev[1]) * (a[1] - prev[1])),
    ];
    let reward = s(-0.0) + terms[0] + terms[1] + terms[2];
    // the PID (Compensation, where the episode goes on), with the ideal model at the measured
    // state that the plant just evaluated
    let mut u_d = u_d_old;
    let mut integ = [ld(&b.integ[0]), ld(&b.integ[1])];
    let mut perr = [ld(&b.perr[0]), ld(&b.perr[1])];
    let mut deriv = [ld(&b.deriv[0]), ld(&b.deriv[1])];
    let mut lacc = [ld(&b.lacc[0]), ld(&b.lacc[1])];
    let baseline = if k.compensation {
        !mask::<V>(&ends)
    } else {
        V::M::from_bits(0)
    };
    if baseline.bits() != 0 {
        let started = mask::<V>(&b.started);
        let rb = [reference::<V>(&input.r_base, 0), reference::<V>(&input.r_base, 1)];
        let (ff, alpha, dt) = (s(k.feedforward), s(k.alpha), s(k.pid_dt));
        let mut acc_c = [z; 2];
        let mut e_w = [z; 2];
        let mut d_new = deriv;
        for ax in 0..2 {
            let g = &k.gains[ax];
            let (kp, kv, ki, kd) = (s(g[0]), s(g[1]), s(g[2]), s(g[3]));
            let w_c = ff * rb[ax][1] + kp * (rb[ax][0] - ang[ax]);
            e_w[ax] = w_c - rates[ax];
            let raw_d = V::select(started, (e_w[ax] - perr[ax]) / dt, z);
            d_new[ax] = deriv[ax] + alpha * (raw_d - deriv[ax]);
            let al = s(k.acc_limit[ax]);
            let ac = ff * rb[ax][2] + kv * e_w[ax] + ki * integ[ax] + kd * d_new[ax];
            acc_c[ax] = clamp(ac, -al, al);
        }
        let raw = ired.torques(acc_c);
        let mut u = [z; 2];
        for ax in 0..2 {
            let (lim, al) = (s(k.torque_limit[ax]), s(k.acc_limit[ax]));
            u[ax] = clamp(raw[ax], -lim, lim);
            let acc_limited = acc_c[ax].abs().ge(al) & (acc_c[ax] * e_w[ax]).gt(z);
            let torque_limited = raw[ax].abs().gt(lim) & (raw[ax] * e_w[ax]).gt(z);
            let frozen = acc_limited | torque_limited;
            if k.gains[ax][2] > 0.0 {
                integ[ax] = V::select(baseline & !frozen, integ[ax] + e_w[ax] * dt, integ[ax]);
            }
            deriv[ax] = V::select(baseline, d_new[ax], deriv[ax]);
            perr[ax] = V::select(baseline, e_w[ax], perr[ax]);
            lacc[ax] = V::select(baseline, acc_c[ax], lacc[ax]);
            u_d[ax] = V::select(baseline, u[ax], u_d[ax]);
        }
        // a PID output that is not finite ends the episode as a divergence: the scalar code's
        ok = ok & !(baseline & !(finite(u[0]) & finite(u[1])));
    }

    // -- the observation
    let mut o: [V; MAX_OBS_DIM] = [z; MAX_OBS_DIM];
    let common = [
        rsig[0][0],
        rsig[1][0],
        s(0.1) * rsig[0][1],
        s(0.1) * rsig[1][1],
        s(1e-3) * rsig[0][2],
        s(1e-3) * rsig[1][2],
        ang[0],
        ang[1],
        s(0.1) * rates[0],
        s(0.1) * rates[1],
        s(10.0) * (rsig[0][0] - ang[0]),
        s(10.0) * (rsig[1][0] - ang[1]),
    ];
    o[..common.len()].copy_from_slice(&common);
    let mut dim = common.len();
    if k.compensation {
        o[dim] = u_d[0] / s(k.scale[0]);
        o[dim + 1] = u_d[1] / s(k.scale[1]);
        dim += 2;
    }
    o[dim] = a[0];
    o[dim + 1] = a[1];
    dim += 2;

    // -- commit the lanes that stayed on the usual path
    let okb = ok.bits();
    for j in 0..dim {
        let f = o[j].obs_f32(OBS_BOUND);
        for l in 0..LANES {
            obs[l][j] = f[l];
        }
    }
    if k.privileged {
        for l in 0..LANES {
            obs[l][dim..dim + PRIVILEGED_DIM].copy_from_slice(&b.priv_obs[l]);
        }
    }
    for j in 0..4 {
        put(&mut b.x[j], ok, x[j]);
    }
    for ax in 0..2 {
        put(&mut b.cur[ax], ok, cur[ax]);
        put(&mut b.qdd[ax], ok, qdd[ax]);
        put(&mut b.volt[ax], ok, volt[ax]);
        put(&mut b.torque[ax], ok, torque[ax]);
        put(&mut b.shaft[ax], ok, shaft[ax]);
        for c in 0..4 {
            put(&mut b.dist[c][ax], ok, dist_mean[c][ax]);
        }
        put(&mut b.du_true[ax], ok, du_true[ax]);
        put(&mut b.du_meas[ax], ok, du_meas[ax]);
        put(&mut b.ang[ax], ok, ang[ax]);
        put(&mut b.rates[ax], ok, rates[ax]);
        put(&mut b.acc[ax], ok, acc[ax]);
        put(&mut b.integ[ax], ok, integ[ax]);
        put(&mut b.perr[ax], ok, perr[ax]);
        put(&mut b.deriv[ax], ok, deriv[ax]);
        put(&mut b.lacc[ax], ok, lacc[ax]);
        put(&mut b.prev[ax], ok, a[ax]);
        put(&mut b.info_ud[ax], ok, u_d_old[ax]);
        put(&mut b.u_d[ax], ok, u_d[ax]);
        put(&mut b.err[ax], ok, err[ax]);
    }
    for c in 0..3 {
        put(&mut b.graw[c], ok, graw[c]);
        put(&mut b.gyro[c], ok, gyro[c]);
        for j in 0..4 {
            put(&mut b.filt[c][j], ok, filt[c][j]);
        }
        put(&mut b.terms[c], ok, terms[c]);
    }
    put(&mut b.reward, ok, reward);
    red_end.store(&mut b.red, ok);
    ired.store(&mut b.ired, ok);
    let sat_bits = [sat[0].bits(), sat[1].bits()];
    let base_bits = baseline.bits();
    let h_lanes = h.to_array();
    let mut t_lanes = ld(&b.t).to_array();
    for l in 0..LANES {
        if okb & (1 << l) == 0 {
            continue;
        }
        b.substeps[l] += k.n_sub as u64;
        t_lanes[l] = b.substeps[l] as f64 * h_lanes[l];
        b.step[l] = steps[l];
        b.needs_reset[l] = truncated[l];
        b.sat[l] = [sat_bits[0] & (1 << l) != 0, sat_bits[1] & (1 << l) != 0];
        if base_bits & (1 << l) != 0 {
            b.started[l] = true;
        }
        b.head[l] = heads[l];
        b.filled[l] = filled[l];
        ring[2 * heads[l]].0[l] = rt[0][l];
        ring[2 * heads[l] + 1].0[l] = rt[1][l];
        b.stale[l] = true;
    }
    V::from_array(t_lanes).store(&mut b.t);
    okb
}
