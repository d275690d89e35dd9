//! Property tests of parameter parsing and validation: any JSON either parses into a valid
//! parameter set that round-trips exactly, or is rejected with an error naming a field.

use gimbal_gym::{GimbalError, Params};
use proptest::prelude::*;

/// The fields of a parameter set (`tests/fixtures/params_fields.json`, which
/// `tests/python/test_params.py` reads too).
fn fields() -> Vec<String> {
    serde_json::from_str(include_str!("fixtures/params_fields.json")).unwrap()
}

fn value() -> impl Strategy<Value = serde_json::Value> {
    let num = prop_oneof![-1e3f64..1e3, -1e-2f64..1e-2, Just(0.0), Just(1e300)].prop_map(|x| serde_json::json!(x));
    let vec3 = prop::collection::vec(-0.1f64..0.1, 0..5).prop_map(|v| serde_json::json!(v));
    let mat = prop::collection::vec(prop::collection::vec(-0.01f64..0.01, 3), 2..4).prop_map(|v| serde_json::json!(v));
    let motor = (0.0f64..1.0, 0.0f64..1.0, -1.0f64..3.0, 0.0f64..1e-2, -1e-4f64..1e-4)
        .prop_map(|(kt, kb, r, l, b)| serde_json::json!({"Kt": kt, "Kb": kb, "R": r, "L": l, "b": b}));
    prop_oneof![
        num,
        vec3,
        mat,
        motor,
        Just(serde_json::json!("text")),
        Just(serde_json::json!(null))
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    #[test]
    fn parse_is_total_and_names_fields(entries in prop::collection::vec((prop_oneof![9 => prop::sample::select(fields()), 1 => Just("bogus_key".to_string())], value()), 0..4)) {
        let mut obj = serde_json::Map::new();
        for (k, v) in entries {
            obj.insert(k.to_string(), v);
        }
        let text = serde_json::Value::Object(obj.clone()).to_string();
        match Params::from_json(&text) {
            Ok(p) => {
                prop_assert!(p.validate().is_ok());
                prop_assert_eq!(Params::from_json(&p.to_json()).unwrap(), p);
            }
            Err(GimbalError::InvalidConfig { field, .. }) => {
                let root = field.split(['.', '[']).next().unwrap().to_string();
                prop_assert!(obj.contains_key(&root) || root == "json", "field {} not among {:?}", field, obj.keys().collect::<Vec<_>>());
            }
            Err(e) => prop_assert!(false, "unexpected error kind {e:?}"),
        }
    }
}
