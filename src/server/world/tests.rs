//! The world's tests: stepping like the batch, the protocol's sequence, bounds and broadcast,
//! and the seeding rule of an empty `Reset`.

mod basics {
    use super::super::*;
    use crate::server::proto::tensor::{Payload, StringArray};

    fn s(v: &str) -> Tensor {
        Tensor {
            payload: Some(Payload::Strings(StringArray { array: vec![v.into()] })),
            shape: vec![],
        }
    }

    fn settings(extra: &[(&str, Tensor)]) -> HashMap<String, Tensor> {
        let mut m = HashMap::from([
            ("env_id".to_string(), s("gimbal_gym/Compensation-v0")),
            ("num_envs".to_string(), tensor::uint64s(vec![3], &[])),
            ("seed".to_string(), tensor::uint64s(vec![5], &[])),
        ]);
        for (k, v) in extra {
            m.insert(k.to_string(), v.clone());
        }
        m
    }

    #[test]
    fn settings_are_validated() {
        let ok = WorldSettings::parse(&settings(&[("episode_steps", tensor::uint64s(vec![50], &[]))]), 8).unwrap();
        assert_eq!((ok.num_envs, ok.seed, ok.config.episode_steps), (3, Some(5), 50));
        let e = WorldSettings::parse(&settings(&[("colour", s("red"))]), 8).unwrap_err();
        assert!(e.message.contains("unknown setting `colour`"), "{e}");
        let e = WorldSettings::parse(&settings(&[]), 2).unwrap_err();
        assert!(e.message.contains("--max-envs"), "{e}");
        let e = WorldSettings::parse(&settings(&[("env_id", s("CartPole-v1"))]), 8).unwrap_err();
        assert!(e.message.contains("unknown env"), "{e}");
        let e = WorldSettings::parse(&settings(&[("randomization", s("nonesuch"))]), 8).unwrap_err();
        assert_eq!(e.code, tonic::Code::InvalidArgument);
        let e = WorldSettings::parse(&settings(&[("autoreset_mode", s("sometimes"))]), 8).unwrap_err();
        assert!(e.message.contains("autoreset_mode"), "{e}");
        assert_eq!(
            WorldSettings::parse(&settings(&[("autoreset_mode", s("SameStep"))]), 8)
                .unwrap()
                .mode,
            AutoReset::SameStep
        );
    }

    #[test]
    fn a_world_steps_like_the_batch() {
        let ws = WorldSettings::parse(&settings(&[("episode_steps", tensor::uint64s(vec![3], &[]))]), 8).unwrap();
        let mut w = World::new(&ws).unwrap();
        let mut b = Batch::new(&ws.config, 3, AutoReset::NextStep, None).unwrap();
        let mut out = Outputs::new(3, b.obs_dim());
        b.reset(Some(5), None, &mut out.view()).unwrap();
        let specs = w.specs();
        assert_eq!(specs.observations.len(), observations().len());
        // the first step returns the reset observation and ignores its actions, whatever they are
        let junk = HashMap::from([(7, tensor::uint64s(vec![0], &[]))]);
        assert_eq!(w.step(&junk).unwrap(), EnvironmentStateType::Running);
        assert!(w.step(&HashMap::new()).unwrap_err().message.contains("missing action"));
        assert!(w.step(&junk).unwrap_err().message.contains("unknown action uid 7"));
        let a = HashMap::from([(ACTION, tensor::doubles(vec![0.1; 6], &[3, 2]))]);
        let mut states = Vec::new();
        for _ in 0..4 {
            states.push(w.step(&a).unwrap());
            b.step(&[0.1; 6], &mut out.view()).unwrap();
            assert_eq!(w.out.obs, out.obs);
            assert_eq!(w.out.reward, out.reward);
        }
        use EnvironmentStateType::{Interrupted, Running};
        assert_eq!(states, vec![Running, Running, Interrupted, Running]);
        let bad = HashMap::from([(ACTION, tensor::doubles(vec![f64::NAN; 6], &[3, 2]))]);
        assert!(w.step(&bad).unwrap_err().message.contains("non-finite"));
        // the declared bounds hold: the element and the bound are named, the world is unchanged
        let mut big = vec![0.0; 6];
        big[3] = 1.5;
        let above = HashMap::from([(ACTION, tensor::doubles(big, &[3, 2]))]);
        let e = w.step(&above).unwrap_err();
        assert!(
            e.message.contains("element [1, 1] is 1.5, above the spec's maximum 1"),
            "{e}"
        );
        let below = HashMap::from([(ACTION, tensor::doubles(vec![-1.0 - 1e-12], &[3, 2]))]);
        let e = w.step(&below).unwrap_err();
        assert!(e.message.contains("below the spec's minimum -1"), "{e}");
        assert_eq!(w.out.obs, out.obs);
        // one element broadcasts to the action's shape
        let one = HashMap::from([(ACTION, tensor::doubles(vec![0.1], &[3, 2]))]);
        w.step(&one).unwrap();
        b.step(&[0.1; 6], &mut out.view()).unwrap();
        assert_eq!(w.out.obs, out.obs);
        assert!(w.observations(&[99]).is_err());
        let obs = w.observations(&[1, 19]).unwrap();
        assert_eq!(obs[&1].shape, vec![3, w.d as i32]);
    }

    #[test]
    fn a_step_refused_for_an_observation_uid_leaves_the_world_as_it_was() {
        let ws = WorldSettings::parse(&settings(&[]), 8).unwrap();
        let (mut w, mut twin) = (World::new(&ws).unwrap(), World::new(&ws).unwrap());
        let a = HashMap::from([(ACTION, tensor::doubles(vec![0.3; 6], &[3, 2]))]);
        // on the sequence's first step (which would take it) and on a later one
        for _ in 0..2 {
            let e = w.step_observed(&a, &[1, 0]).unwrap_err();
            assert!(e.message.contains("unknown observation uid 0"), "{e}");
            assert!(w.step_observed(&a, &[99]).is_err());
            let (state, obs) = w.step_observed(&a, &[1]).unwrap();
            let (twin_state, twin_obs) = twin.step_observed(&a, &[1]).unwrap();
            assert_eq!((state, obs), (twin_state, twin_obs));
        }
    }
}

mod seeding {
    use super::super::*;
    use super::tests_support::*;

    #[test]
    fn an_empty_reset_keeps_a_pristine_world_at_its_seeded_episode() {
        let ws = WorldSettings::parse(&settings3(), 8).unwrap();
        let mut w = World::new(&ws).unwrap();
        let first = w.out.obs.clone();
        let keys = |w: &World| w.observations(&[19]).unwrap()[&19].clone();
        let k0 = keys(&w);
        // created with seed 5, not moved: Reset (no settings), then the first step
        w.reset(&HashMap::new()).unwrap();
        assert_eq!(keys(&w), k0);
        assert_eq!(w.step(&HashMap::new()).unwrap(), EnvironmentStateType::Running);
        w.reset(&HashMap::new()).unwrap();
        assert_eq!((w.out.obs.clone(), keys(&w)), (first.clone(), k0.clone()));
        // once it has stepped, Reset moves every env to its next episode
        let a = HashMap::from([(ACTION, tensor::doubles(vec![0.0], &[3, 2]))]);
        w.step(&HashMap::new()).unwrap();
        w.step(&a).unwrap();
        w.reset(&HashMap::new()).unwrap();
        let k1 = keys(&w);
        assert_ne!(k1, k0);
        // an unseeded reset does not make it pristine: the next empty Reset moves on again
        w.reset(&HashMap::new()).unwrap();
        assert_ne!(keys(&w), k1);
        // a seeded reset does, and a partial seeded reset of a pristine world keeps it so
        let seed = HashMap::from([("seed".to_string(), tensor::uint64s(vec![5], &[]))]);
        w.reset(&seed).unwrap();
        assert_eq!((w.out.obs.clone(), keys(&w)), (first, k0.clone()));
        let part = HashMap::from([
            ("seed".to_string(), tensor::uint64s(vec![9], &[])),
            (
                "reset_mask".to_string(),
                tensor::bools_tensor(vec![true, false, false], &[3]),
            ),
        ]);
        w.reset(&part).unwrap();
        let kp = keys(&w);
        w.reset(&HashMap::new()).unwrap();
        assert_eq!(keys(&w), kp);
        // a partial unseeded reset does not
        let unseeded = HashMap::from([("reset_mask".to_string(), tensor::bools_tensor(vec![true], &[3]))]);
        w.reset(&unseeded).unwrap();
        let ku = keys(&w);
        w.reset(&HashMap::new()).unwrap();
        assert_ne!(keys(&w), ku);
    }
}

mod plant_params {
    use super::super::*;
    use super::tests_support::*;
    use crate::randomize::N_PLANT_PARAMS;

    /// The reset option and the UID of its observation (from the table: no name here).
    fn option() -> (&'static fields::Field, u64) {
        let f = fields::reset_options().next().unwrap();
        let uid = observations().iter().find(|o| std::ptr::eq(o.field, f)).unwrap().uid;
        (f, uid)
    }

    fn rows(w: &World) -> (Vec<i32>, Vec<f64>) {
        let t = w.observations(&[option().1]).unwrap().remove(&option().1).unwrap();
        match t.payload {
            Some(crate::server::proto::tensor::Payload::Doubles(a)) => (t.shape, a.array),
            p => panic!("{p:?}"),
        }
    }

    #[test]
    fn the_rows_of_the_envs_a_call_reset_and_the_reset_option() {
        let (f, _) = option();
        let k = N_PLANT_PARAMS;
        let mut w = World::new(&WorldSettings::parse(&settings3(), 8).unwrap()).unwrap();
        assert_eq!(rows(&w).0, vec![3, k as i32]); // created: every env
        let spec = &w.specs().observations[&option().1];
        assert_eq!(spec.shape, vec![-1, k as i32]);
        w.step(&HashMap::new()).unwrap();
        let a = HashMap::from([(ACTION, tensor::doubles(vec![0.0], &[3, 2]))]);
        w.step(&a).unwrap();
        assert_eq!(rows(&w).0, vec![0, k as i32]); // a step that reset no env
        let mut set = vec![f64::NAN; 3 * k];
        set[k] = 0.7; // env 1's m_a
        let reset = HashMap::from([
            (f.name.to_string(), tensor::doubles(set.clone(), &[3, k])),
            (
                "reset_mask".to_string(),
                tensor::bools_tensor(vec![false, true, false], &[3]),
            ),
        ]);
        w.reset(&reset).unwrap();
        let (shape, v) = rows(&w);
        assert_eq!((shape, v[0]), (vec![1, k as i32], 0.7));
        let mut want = vec![0.0; k];
        w.batch.env(1).plant_params(&mut want);
        assert_eq!(
            v.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            want.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        // an invalid value: the env and the parameter named, no env reset
        let before = w.out.obs.clone();
        set[2 * k] = -1.0;
        let bad = HashMap::from([(f.name.to_string(), tensor::doubles(set, &[3, k]))]);
        let e = w.reset(&bad).unwrap_err();
        assert!(e.message.contains("env 2, `m_a` = -1"), "{e}");
        assert_eq!(w.out.obs, before);
        let inf = HashMap::from([(f.name.to_string(), tensor::doubles(vec![f64::INFINITY], &[3, k]))]);
        assert!(w.reset(&inf).unwrap_err().message.contains("inf"));
    }
}

mod tests_support {
    use super::super::*;
    use crate::server::proto::tensor::{Payload, StringArray};

    /// Compensation-v0, 3 envs, seed 5.
    pub fn settings3() -> HashMap<String, Tensor> {
        HashMap::from([
            (
                "env_id".to_string(),
                Tensor {
                    payload: Some(Payload::Strings(StringArray {
                        array: vec!["gimbal_gym/Compensation-v0".into()],
                    })),
                    shape: vec![],
                },
            ),
            ("num_envs".to_string(), tensor::uint64s(vec![3], &[])),
            ("seed".to_string(), tensor::uint64s(vec![5], &[])),
        ])
    }
}
