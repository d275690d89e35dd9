//! The asynchronous pool: its synchronous calls equal the batch's row for row, send/recv in any
//! order and batch size give every env the trajectory of synchronous stepping, bad input changes
//! nothing, and closing with envs in flight returns.

use gimbal_gym::batch::{AutoReset, Batch, Outputs, Pool};
use gimbal_gym::randomize::RandomizationSpec;
use gimbal_gym::task::{TaskConfig, TaskKind};
use proptest::prelude::*;

fn cfg(task: TaskKind, steps: usize) -> TaskConfig {
    TaskConfig {
        episode_steps: steps,
        randomization: RandomizationSpec::preset("wide").unwrap(),
        ..TaskConfig::for_task(task)
    }
}

/// Env `i`'s action at its `k`-th step.
fn action(i: usize, k: usize) -> [f64; 2] {
    [
        (0.9 * ((k * 7 + i * 13) as f64).sin()).clamp(-1.0, 1.0),
        (0.9 * ((k * 5 + i * 3) as f64).cos()).clamp(-1.0, 1.0),
    ]
}

/// Row `j` of every output field, as bits (so that the comparisons are bitwise).
fn row(o: &Outputs, j: usize, d: usize) -> Vec<u64> {
    let mut v = Vec::new();
    let f32s =
        |x: &[f32], w: usize, v: &mut Vec<u64>| v.extend(x[j * w..(j + 1) * w].iter().map(|a| a.to_bits() as u64));
    let f64s = |x: &[f64], w: usize, v: &mut Vec<u64>| v.extend(x[j * w..(j + 1) * w].iter().map(|a| a.to_bits()));
    let bools = |x: &[bool], v: &mut Vec<u64>| v.push(x[j] as u64);
    f32s(&o.obs, d, &mut v);
    f64s(&o.reward, 1, &mut v);
    bools(&o.terminated, &mut v);
    bools(&o.truncated, &mut v);
    bools(&o.stepped, &mut v);
    f64s(&o.terms, 3, &mut v);
    for x in [
        &o.delta_u_true,
        &o.delta_u_measured,
        &o.u_d,
        &o.torque,
        &o.error,
        &o.qdd,
    ] {
        f64s(x, 2, &mut v);
    }
    f64s(&o.state, 4, &mut v);
    bools(&o.diverged, &mut v);
    v.extend(o.episode_key[2 * j..2 * j + 2].iter().map(|k| *k as u64));
    bools(&o.has_final, &mut v);
    if o.has_final[j] {
        f32s(&o.final_obs, d, &mut v);
    }
    v
}

fn all_rows(o: &Outputs, n: usize, d: usize) -> Vec<Vec<u64>> {
    (0..n).map(|j| row(o, j, d)).collect()
}

#[test]
fn synchronous_calls_equal_the_batch_in_every_mode() {
    for (task, mode) in [
        (TaskKind::Compensation, AutoReset::NextStep),
        (TaskKind::Tracking, AutoReset::SameStep),
        (TaskKind::Stabilization, AutoReset::NextStep),
    ] {
        let c = cfg(task, 6);
        let n = 11;
        let mut b = Batch::new(&c, n, mode, Some(1)).unwrap();
        let mut p = Pool::new(&c, n, n, mode, Some(3)).unwrap();
        let d = b.obs_dim();
        let (mut ob, mut op) = (Outputs::new(n, d), Outputs::new(n, d));
        b.reset(Some(9), None, &mut ob.view()).unwrap();
        p.reset(Some(9), None, &mut op.view()).unwrap();
        assert_eq!(all_rows(&ob, n, d), all_rows(&op, n, d), "{task:?} reset");
        let mut saw_final = false;
        for k in 0..20 {
            let a: Vec<f64> = (0..n).flat_map(|i| action(i, k)).collect();
            b.step(&a, &mut ob.view()).unwrap();
            p.step(&a, &mut op.view()).unwrap();
            assert_eq!(all_rows(&ob, n, d), all_rows(&op, n, d), "{task:?} {mode:?} step {k}");
            saw_final |= ob.has_final.iter().any(|x| *x);
            if k == 8 {
                let mask: Vec<bool> = (0..n).map(|i| i % 3 == 0).collect();
                b.reset(None, Some(&mask), &mut ob.view()).unwrap();
                p.reset(None, Some(&mask), &mut op.view()).unwrap();
                assert_eq!(all_rows(&ob, n, d), all_rows(&op, n, d), "{task:?} masked reset");
            }
        }
        assert!(
            mode != AutoReset::SameStep || saw_final,
            "no SAME_STEP autoreset happened"
        );
    }
}

#[test]
fn step_equals_send_all_and_recv_at_full_batch() {
    let c = cfg(TaskKind::Compensation, 5);
    let n = 9;
    let mut a = Pool::new(&c, n, n, AutoReset::NextStep, Some(2)).unwrap();
    let mut s = Pool::new(&c, n, n, AutoReset::NextStep, Some(4)).unwrap();
    let d = a.obs_dim();
    let (mut oa, mut os) = (Outputs::new(n, d), Outputs::new(n, d));
    a.reset(Some(3), None, &mut oa.view()).unwrap();
    let ids: Vec<usize> = (0..n).collect();
    s.send_reset(&ids, &(0..n).map(|i| Some(3 + i as u64)).collect::<Vec<_>>())
        .unwrap();
    let mut got = Vec::new();
    s.recv(n, &mut os.view(), &mut got).unwrap();
    let by_id = |o: &Outputs, got: &[usize]| {
        let mut r: Vec<(usize, Vec<u64>)> = got.iter().enumerate().map(|(j, &i)| (i, row(o, j, d))).collect();
        r.sort();
        r.into_iter().map(|x| x.1).collect::<Vec<_>>()
    };
    assert_eq!(all_rows(&oa, n, d), by_id(&os, &got));
    for k in 0..12 {
        let act: Vec<f64> = (0..n).flat_map(|i| action(i, k)).collect();
        a.step(&act, &mut oa.view()).unwrap();
        s.send(&ids, &act).unwrap();
        s.recv(n, &mut os.view(), &mut got).unwrap();
        let mut sorted = got.clone();
        sorted.sort();
        assert_eq!(sorted, ids);
        assert_eq!(all_rows(&oa, n, d), by_id(&os, &got), "step {k}");
    }
}

#[test]
fn recv_ids_takes_exactly_those_envs_in_their_order_and_leaves_the_rest_ready() {
    let c = cfg(TaskKind::Compensation, 4);
    let n = 6;
    let mut sync = Pool::new(&c, n, n, AutoReset::Disabled, Some(1)).unwrap();
    let mut p = Pool::new(&c, n, 2, AutoReset::Disabled, Some(3)).unwrap();
    let d = p.obs_dim();
    let (mut os, mut op) = (Outputs::new(n, d), Outputs::new(n, d));
    sync.reset(Some(1), None, &mut os.view()).unwrap();
    let all: Vec<usize> = (0..n).collect();
    p.send_reset(&all, &(0..n).map(|i| Some(1 + i as u64)).collect::<Vec<_>>())
        .unwrap();
    p.recv_ids(&[4, 1, 5], &mut op.view()).unwrap();
    for (j, i) in [4, 1, 5].into_iter().enumerate() {
        assert_eq!(row(&op, j, d), row(&os, i, d), "env {i}");
    }
    assert_eq!(p.in_flight(), 3);
    // the others are still receivable, by recv
    let mut got = Vec::new();
    p.recv(3, &mut op.view(), &mut got).unwrap();
    got.sort();
    assert_eq!(got, [0, 2, 3]);
    // refused with nothing changed: not in flight, listed twice, out of range
    p.send(&[2, 0], &[0.1, 0.2, -0.3, 0.4]).unwrap();
    for (ids, what) in [
        (vec![2, 3], "env 3 is not in flight"),
        (vec![2, 2], "listed twice"),
        (vec![9], "out of range"),
    ] {
        let e = p.recv_ids(&ids, &mut op.view()).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    }
    assert_eq!(p.in_flight(), 2);
    p.recv_ids(&[0, 2], &mut op.view()).unwrap();
    let mut act = vec![0.0; 2 * n];
    act[..2].copy_from_slice(&[-0.3, 0.4]);
    act[4..6].copy_from_slice(&[0.1, 0.2]);
    sync.step(&act, &mut os.view()).unwrap();
    assert_eq!(row(&op, 0, d), row(&os, 0, d));
    assert_eq!(row(&op, 1, d), row(&os, 2, d));
}

/// Env `i`'s rows, reset first, under synchronous stepping with [`action`].
fn sync_trajectories(c: &TaskConfig, n: usize, mode: AutoReset, steps: usize) -> Vec<Vec<Vec<u64>>> {
    let mut b = Batch::new(c, n, mode, Some(1)).unwrap();
    let d = b.obs_dim();
    let mut o = Outputs::new(n, d);
    b.reset(Some(77), None, &mut o.view()).unwrap();
    let mut t: Vec<Vec<Vec<u64>>> = (0..n).map(|i| vec![row(&o, i, d)]).collect();
    for k in 0..steps {
        let a: Vec<f64> = (0..n).flat_map(|i| action(i, k)).collect();
        b.step(&a, &mut o.view()).unwrap();
        for (i, ti) in t.iter_mut().enumerate() {
            ti.push(row(&o, i, d));
        }
    }
    t
}

/// The same through send/recv: batches of up to `batch` in completion order; after each, a
/// random part of the idle envs (by `lcg`) is sent back in a random order, the rest held back.
fn async_trajectories(
    c: &TaskConfig,
    n: usize,
    mode: AutoReset,
    steps: usize,
    batch: usize,
    threads: usize,
    mut lcg: u64,
) -> Vec<Vec<Vec<u64>>> {
    let mut rand = move || {
        lcg = lcg.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (lcg >> 33) as usize
    };
    let mut p = Pool::new(c, n, batch, mode, Some(threads)).unwrap();
    let d = p.obs_dim();
    let mut o = Outputs::new(n, d);
    let all: Vec<usize> = (0..n).collect();
    p.send_reset(&all, &(0..n).map(|i| Some(77 + i as u64)).collect::<Vec<_>>())
        .unwrap();
    let mut t: Vec<Vec<Vec<u64>>> = vec![Vec::new(); n];
    let mut idle: Vec<usize> = Vec::new();
    let mut got = Vec::new();
    loop {
        for k in (1..idle.len()).rev() {
            idle.swap(k, rand() % (k + 1));
        }
        let m = if idle.is_empty() { 0 } else { 1 + rand() % idle.len() };
        let go: Vec<usize> = idle.drain(..m).collect();
        if !go.is_empty() {
            let a: Vec<f64> = go.iter().flat_map(|&i| action(i, t[i].len() - 1)).collect();
            p.send(&go, &a).unwrap();
        }
        if p.in_flight() == 0 {
            break;
        }
        let k = batch.min(p.in_flight());
        p.recv(k, &mut o.view(), &mut got).unwrap();
        assert_eq!(got.len(), k);
        for (j, &i) in got.iter().enumerate() {
            t[i].push(row(&o, j, d));
            if t[i].len() <= steps {
                idle.push(i);
            }
        }
    }
    t
}

#[test]
fn any_send_order_and_batch_size_give_the_synchronous_trajectories() {
    for (task, mode) in [
        (TaskKind::Compensation, AutoReset::NextStep),
        (TaskKind::Stabilization, AutoReset::SameStep),
    ] {
        let c = cfg(task, 4);
        let n = 12;
        let steps = 13;
        let want = sync_trajectories(&c, n, mode, steps);
        for (batch, threads, seed) in [(12, 3, 1), (5, 2, 2), (1, 4, 3), (7, 1, 4)] {
            let got = async_trajectories(&c, n, mode, steps, batch, threads, seed);
            for i in 0..n {
                assert_eq!(got[i].len(), steps + 1, "{task:?} env {i}");
                assert!(got[i] == want[i], "{task:?} {mode:?} batch {batch}: env {i} differs");
            }
        }
    }
}

#[test]
fn bad_sends_change_nothing_and_name_the_problem() {
    let c = cfg(TaskKind::Compensation, 50);
    let n = 6;
    let mut p = Pool::new(&c, n, 2, AutoReset::NextStep, Some(2)).unwrap();
    let d = p.obs_dim();
    let mut o = Outputs::new(n, d);
    let mut ids = Vec::new();
    // before any reset
    let e = p.send(&[0], &[0.0, 0.0]).unwrap_err().to_string();
    assert!(e.contains("has not been reset"), "{e}");
    assert!(!p.is_in_flight(0));
    let e = p.recv(2, &mut o.view(), &mut ids).unwrap_err().to_string();
    assert!(e.contains("no env is in flight"), "{e}");
    p.reset(Some(1), None, &mut o.view()).unwrap();
    let keys: Vec<_> = (0..n)
        .map(|i| p.with_env(i, |e| (e.episode_key(), e.obs().to_vec())).unwrap())
        .collect();
    for (ids_, acts, want) in [
        (vec![0, 6], vec![0.0; 4], "out of range"),
        (vec![1, 1], vec![0.0; 4], "appears twice"),
        (vec![0, 1], vec![0.0; 3], "wrong shape"),
        (
            vec![0, 1],
            vec![0.0, f64::NAN, 0.0, 0.0],
            "non-finite value in actions[0, 1]",
        ),
        (vec![], vec![], "no env ids"),
    ] {
        let e = p.send(&ids_, &acts).unwrap_err().to_string();
        assert!(e.contains(want), "{e} (wanted {want})");
        assert_eq!(p.in_flight(), 0);
    }
    p.send(&[2, 3], &[0.1, 0.2, 0.3, 0.4]).unwrap();
    let e = p.send(&[4, 3], &[0.0; 4]).unwrap_err().to_string();
    assert!(e.contains("env 3 is already in flight"), "{e}");
    assert_eq!(p.in_flight(), 2);
    // env 4, checked before env 3 was found in flight, is not left marked
    assert!(!p.is_in_flight(4));
    let e = p.send_reset(&[4, 5], &[None]).unwrap_err().to_string();
    assert!(e.contains("seeds"), "{e}");
    assert!(!p.is_in_flight(4) && !p.is_in_flight(5));
    let e = p.step(&[0.0; 12], &mut o.view()).unwrap_err().to_string();
    assert!(e.contains("in flight"), "{e}");
    let e = p.reset(None, None, &mut o.view()).unwrap_err().to_string();
    assert!(e.contains("in flight"), "{e}");
    assert!(p.with_env(3, |_| ()).is_err());
    let e = p.recv(3, &mut o.view(), &mut ids).unwrap_err().to_string();
    assert!(e.contains("only 2 envs are in flight"), "{e}");
    p.recv(2, &mut o.view(), &mut ids).unwrap();
    ids.sort();
    assert_eq!(ids, [2, 3]);
    for i in [0, 1, 4, 5] {
        assert_eq!(
            p.with_env(i, |e| (e.episode_key(), e.obs().to_vec())).unwrap(),
            keys[i],
            "env {i} changed"
        );
    }
}

#[test]
fn closing_with_envs_in_flight_returns_and_refuses_later_calls() {
    let c = cfg(TaskKind::Compensation, 50);
    let n = 300;
    let mut p = Pool::new(&c, n, 10, AutoReset::NextStep, Some(3)).unwrap();
    let ids: Vec<usize> = (0..n).collect();
    p.send_reset(&ids, &vec![Some(1); n]).unwrap();
    p.close();
    let mut o = Outputs::new(n, p.obs_dim());
    let e = p.recv(10, &mut o.view(), &mut Vec::new()).unwrap_err().to_string();
    assert!(e.contains("closed"), "{e}");
    assert!(p.send(&[0], &[0.0, 0.0]).is_err());
    p.close(); // idempotent
               // dropping a pool with work queued joins its workers too
    let mut q = Pool::new(&c, n, 10, AutoReset::NextStep, Some(2)).unwrap();
    q.send_reset(&ids, &vec![None; n]).unwrap();
    drop(q);
}

#[test]
fn disabled_mode_refuses_to_send_an_ended_env() {
    let c = cfg(TaskKind::Compensation, 2);
    let n = 3;
    let mut p = Pool::new(&c, n, n, AutoReset::Disabled, Some(1)).unwrap();
    let mut o = Outputs::new(n, p.obs_dim());
    p.reset(Some(0), None, &mut o.view()).unwrap();
    for _ in 0..2 {
        p.step(&[0.0; 6], &mut o.view()).unwrap();
    }
    assert!(o.truncated.iter().all(|t| *t));
    let e = p.send(&[1], &[0.0, 0.0]).unwrap_err().to_string();
    assert!(e.contains("env 1 has ended"), "{e}");
    assert_eq!(p.in_flight(), 0);
}

#[test]
fn bad_construction_is_refused() {
    let c = cfg(TaskKind::Compensation, 5);
    assert!(Pool::new(&c, 4, 0, AutoReset::NextStep, None)
        .unwrap_err()
        .to_string()
        .contains("batch_size"));
    assert!(Pool::new(&c, 4, 5, AutoReset::NextStep, None)
        .unwrap_err()
        .to_string()
        .contains("batch_size"));
    assert!(Pool::new(&c, 4, 2, AutoReset::NextStep, Some(0))
        .unwrap_err()
        .to_string()
        .contains("num_threads"));
    assert!(Pool::new(&c, 0, 1, AutoReset::NextStep, None).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]
    /// Any ids and actions, with some envs in flight already (`busy`): either accepted (then
    /// exactly those envs and `busy` are in flight) or refused with only `busy` in flight.
    #[test]
    fn any_send_is_accepted_whole_or_refused_whole(
        ids in proptest::collection::vec(0usize..9, 0..8),
        acts in proptest::collection::vec(prop_oneof![-2.0f64..2.0, Just(f64::NAN), Just(f64::INFINITY)], 0..18),
        busy in proptest::collection::btree_set(0usize..7, 0..3),
    ) {
        let c = cfg(TaskKind::Compensation, 20);
        let n = 7;
        let mut p = Pool::new(&c, n, 1, AutoReset::NextStep, Some(1)).unwrap();
        let mut o = Outputs::new(n, p.obs_dim());
        p.reset(Some(0), None, &mut o.view()).unwrap();
        let busy: Vec<usize> = busy.into_iter().collect();
        if !busy.is_empty() {
            p.send(&busy, &vec![0.0; 2 * busy.len()]).unwrap();
        }
        let mut uniq = ids.clone();
        uniq.sort();
        uniq.dedup();
        let valid = !ids.is_empty()
            && uniq.len() == ids.len()
            && ids.iter().all(|i| *i < n && !busy.contains(i))
            && acts.len() == 2 * ids.len()
            && acts.iter().all(|a| a.is_finite());
        let r = p.send(&ids, &acts);
        prop_assert_eq!(r.is_ok(), valid, "{:?}", r);
        prop_assert_eq!(p.in_flight(), busy.len() + if valid { ids.len() } else { 0 });
        for i in 0..n {
            prop_assert_eq!(p.is_in_flight(i), busy.contains(&i) || (valid && ids.contains(&i)));
        }
    }
}

#[test]
fn recv_fields_copies_only_the_buffers_asked_and_the_episode_statistics_when_one_ended() {
    use gimbal_gym::batch::fields::{FieldMask, Role};
    use gimbal_gym::batch::RecvFields;
    let c = cfg(TaskKind::Compensation, 3);
    let n = 6;
    let mut all = Pool::new(&c, n, n, AutoReset::NextStep, Some(2)).unwrap();
    let mut some = Pool::new(&c, n, n, AutoReset::NextStep, Some(2)).unwrap();
    let d = all.obs_dim();
    let (mut oa, mut os) = (Outputs::new(n, d), Outputs::new(n, d));
    let ids: Vec<usize> = (0..n).collect();
    let seeds: Vec<Option<u64>> = (0..n).map(|i| Some(11 + i as u64)).collect();
    let (mut ga, mut gs) = (Vec::new(), Vec::new());
    // the results, `error` and the episode statistics (only when an env ended)
    let asked = FieldMask::of(|f| f.name == "error" || matches!(f.role, Role::Episode(_)));
    let fields = RecvFields {
        buffers: asked,
        episode_if_ended: true,
    };
    let mut ended_seen = 0;
    for k in 0..7 {
        let act: Vec<f64> = (0..n).flat_map(|i| action(i, k)).collect();
        if k == 0 {
            all.send_reset(&ids, &seeds).unwrap();
            some.send_reset(&ids, &seeds).unwrap();
        } else {
            all.send(&ids, &act).unwrap();
            some.send(&ids, &act).unwrap();
        }
        all.recv(n, &mut oa.view(), &mut ga).unwrap();
        // markers in what a recv of `fields` must not write
        os.qdd.fill(7.5);
        os.episode_return.fill(-3.25);
        some.recv_fields(n, &mut os.view(), &mut gs, fields).unwrap();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&j| gs[j]);
        let mut order_a: Vec<usize> = (0..n).collect();
        order_a.sort_by_key(|&j| ga[j]);
        let ended = (0..n).any(|j| os.stepped[j] && os.truncated[j]);
        ended_seen += usize::from(ended);
        for (&ja, &js) in order_a.iter().zip(&order) {
            assert_eq!(oa.obs[ja * d..(ja + 1) * d], os.obs[js * d..(js + 1) * d]);
            assert_eq!(oa.reward[ja].to_bits(), os.reward[js].to_bits());
            assert_eq!(oa.error[2 * ja..2 * ja + 2], os.error[2 * js..2 * js + 2]);
            assert_eq!((oa.stepped[ja], oa.truncated[ja]), (os.stepped[js], os.truncated[js]));
            assert_eq!(os.qdd[2 * js], 7.5, "qdd was not asked for");
            if ended {
                assert_eq!(oa.episode_return[ja].to_bits(), os.episode_return[js].to_bits());
            } else {
                assert_eq!(
                    os.episode_return[js], -3.25,
                    "no env ended: the statistics are not copied"
                );
            }
        }
    }
    assert!(ended_seen >= 1);
}

/// A `recv` of some buffers needs only `k` rows in those (the binding receives into new arrays
/// of `k` rows and leaves the others empty); one of them too short is refused before anything
/// is taken, the envs still in flight.
#[test]
fn recv_fields_needs_k_rows_in_the_buffers_it_writes_only() {
    use gimbal_gym::batch::fields::FieldMask;
    use gimbal_gym::batch::RecvFields;
    let c = cfg(TaskKind::Compensation, 50);
    let (n, k) = (6, 3);
    let mut pool = Pool::new(&c, n, k, AutoReset::NextStep, Some(2)).unwrap();
    let d = pool.obs_dim();
    let ids: Vec<usize> = (0..n).collect();
    pool.send_reset(&ids, &vec![Some(5); n]).unwrap();
    let fields = RecvFields {
        buffers: FieldMask::of(|f| f.name == "error"),
        episode_if_ended: true,
    };
    let mut out = Outputs::new(k, d);
    let mut got = Vec::new();
    {
        // `error` (asked) one row short: refused, nothing taken
        let mut view = out.view();
        view.error = &mut view.error[..2 * (k - 1)];
        let e = pool.recv_fields(k, &mut view, &mut got, fields).unwrap_err();
        assert!(e.to_string().contains("rows"), "{e}");
        assert_eq!(pool.in_flight(), n);
    }
    // the buffers not asked for may be empty
    let mut view = out.view();
    view.qdd = &mut [];
    view.state = &mut [];
    view.episode_return = &mut [];
    pool.recv_fields(k, &mut view, &mut got, fields).unwrap();
    assert_eq!(got.len(), k);
    assert_eq!(pool.in_flight(), n - k);
    assert!(view.stepped.iter().all(|s| !s), "a reset row");
}
