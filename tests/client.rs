//! The remote env's transport (`server::client`) against the server: requests and answers
//! round trip on one stream, a step's answer reads (`step_view`) as prost decodes it, a wrong
//! token ends the stream with its status and closes the client, an interrupted wait closes it,
//! and closing ends the stream so the server frees the world.
#![cfg(feature = "server")]

use std::collections::HashMap;
use std::time::{Duration, Instant};

use gimbal_gym::server::client::{CallError, Client, ConnectError};
use gimbal_gym::server::proto::environment_request::Payload as Req;
use gimbal_gym::server::proto::environment_response::Payload as Resp;
use gimbal_gym::server::proto::tensor::{DoubleArray, Payload};
use gimbal_gym::server::proto::{
    CreateWorldRequest, EnvironmentRequest, EnvironmentResponse, JoinWorldRequest, StepRequest, Tensor,
};
use gimbal_gym::server::step_view::{self, Elements};
use gimbal_gym::server::{spawn, Config, ConnLimits, Limits, ServerHandle};
use prost::Message;

fn server(token: Option<&str>) -> ServerHandle {
    spawn(Config {
        addr: "127.0.0.1:0".parse().unwrap(),
        token: token.map(String::from),
        tls: None,
        insecure: false,
        limits: Limits::default(),
        connections: ConnLimits::default(),
        worker_threads: 2,
    })
    .unwrap()
}

fn text(s: &str) -> Tensor {
    Tensor {
        shape: vec![],
        payload: Some(Payload::Strings(gimbal_gym::server::proto::tensor::StringArray {
            array: vec![s.into()],
        })),
    }
}

fn call(client: &mut Client, payload: Req) -> Result<EnvironmentResponse, CallError> {
    let bytes = EnvironmentRequest { payload: Some(payload) }.encode_to_vec();
    client
        .call(bytes.into(), &mut || false)
        .map(|b| EnvironmentResponse::decode(b).unwrap())
}

fn create_and_join(client: &mut Client, n: u64) -> String {
    let settings = HashMap::from([
        ("env_id".to_string(), text("gimbal_gym/Compensation-v0")),
        (
            "num_envs".to_string(),
            Tensor {
                shape: vec![],
                payload: Some(Payload::Int64s(gimbal_gym::server::proto::tensor::Int64Array {
                    array: vec![n as i64],
                })),
            },
        ),
    ]);
    let Some(Resp::CreateWorld(c)) = call(client, Req::CreateWorld(CreateWorldRequest { settings }))
        .unwrap()
        .payload
    else {
        panic!("no world")
    };
    let joined = call(
        client,
        Req::JoinWorld(JoinWorldRequest {
            world_name: c.world_name.clone(),
            settings: HashMap::new(),
        }),
    )
    .unwrap();
    assert!(matches!(joined.payload, Some(Resp::JoinWorld(_))), "{joined:?}");
    c.world_name
}

fn step_request(n: usize, requested: Vec<u64>) -> Vec<u8> {
    let actions = Tensor {
        shape: vec![n as i32, 2],
        payload: Some(Payload::Doubles(DoubleArray {
            array: (0..2 * n).map(|k| (k as f64 * 0.37).sin()).collect(),
        })),
    };
    EnvironmentRequest {
        payload: Some(Req::Step(StepRequest {
            actions: HashMap::from([(1, actions)]),
            requested_observations: requested,
        })),
    }
    .encode_to_vec()
}

#[test]
fn a_stream_of_steps_reads_as_prost_decodes_it() {
    let s = server(None);
    let mut client = Client::connect(&s.local_addr().to_string(), None, None, Duration::from_secs(10)).unwrap();
    let n = 37;
    create_and_join(&mut client, n as u64);
    assert_eq!(s.world_count(), 1);
    let requested: Vec<u64> = (1..=8).collect();
    for k in 0..5 {
        let answer = client
            .call(step_request(n, requested.clone()).into(), &mut || false)
            .unwrap();
        assert_eq!(client.last_response_len(), answer.len());
        let view = step_view::read_response(&answer).unwrap().expect("a step");
        let Some(Resp::Step(step)) = EnvironmentResponse::decode(answer).unwrap().payload else {
            panic!("not a step")
        };
        assert_eq!(view.state, step.state, "step {k}");
        assert_eq!(view.observations.len(), requested.len());
        for (uid, t) in &step.observations {
            let o = &view.observations[uid];
            let dims: Vec<usize> = t.shape.iter().map(|&d| d as usize).collect();
            assert_eq!(o.shape, if dims.is_empty() { vec![o.elements.len()] } else { dims });
            match (&o.elements, &t.payload) {
                (Elements::F32(v), Some(Payload::Floats(a))) => assert_eq!(v, &a.array),
                (Elements::F64(v), Some(Payload::Doubles(a))) => {
                    assert!(v.iter().zip(&a.array).all(|(x, y)| x.to_bits() == y.to_bits()))
                }
                (Elements::Bool(v), Some(Payload::Bools(a))) => assert_eq!(v, &a.array),
                (Elements::U64(v), Some(Payload::Uint64s(a))) => assert_eq!(v, &a.array),
                (Elements::I64(v), Some(Payload::Int64s(a))) => assert_eq!(v, &a.array),
                (e, p) => panic!("uid {uid}: {e:?} against {p:?}"),
            }
        }
    }
    // an in-band error is an answer like any other: the stream goes on
    let bad = call(&mut client, Req::Step(StepRequest::default())).unwrap();
    assert!(matches!(bad.payload, Some(Resp::Error(_))), "{bad:?}");
    assert!(client.call(step_request(n, vec![1]).into(), &mut || false).is_ok());
    // closing ends the stream: the server frees the stream's world
    client.close();
    assert!(client.is_closed());
    assert!(matches!(
        client.call(step_request(n, vec![1]).into(), &mut || false),
        Err(CallError::Closed(_))
    ));
    let t = Instant::now();
    while s.world_count() != 0 && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(s.world_count(), 0);
    s.shutdown(Duration::from_millis(200));
}

#[test]
fn a_wrong_token_ends_the_stream_with_its_status() {
    let s = server(Some("secret"));
    let address = s.local_addr().to_string();
    for token in [None, Some("wrong")] {
        let mut client = Client::connect(&address, None, token, Duration::from_secs(10)).unwrap();
        let e = call(&mut client, Req::LeaveWorld(Default::default())).unwrap_err();
        assert!(
            matches!(&e, CallError::Status { code, .. } if *code == tonic::Code::Unauthenticated as i32),
            "{e:?}"
        );
        assert!(client.is_closed());
    }
    let mut client = Client::connect(&address, None, Some("secret"), Duration::from_secs(10)).unwrap();
    assert!(matches!(
        call(&mut client, Req::LeaveWorld(Default::default())).unwrap().payload,
        Some(Resp::LeaveWorld(_))
    ));
    s.shutdown(Duration::from_millis(200));
}

#[test]
fn no_server_is_a_clear_error_and_an_interrupted_wait_closes_the_client() {
    // a port nothing listens on (bound, then freed): refused, tried again until the timeout
    let free = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let t = Instant::now();
    let e = Client::connect(&free.to_string(), None, None, Duration::from_millis(600))
        .err()
        .expect("nothing listens there");
    assert!(
        matches!(&e, ConnectError::Unreachable(why) if why.contains("refused")),
        "{e:?}"
    );
    assert!(t.elapsed() >= Duration::from_millis(300), "{:?}", t.elapsed());
    assert!(matches!(
        Client::connect("not an address", None, None, Duration::from_secs(1)).err(),
        Some(ConnectError::Invalid(_))
    ));
    assert!(matches!(
        Client::connect(&free.to_string(), None, Some("caf\u{e9}"), Duration::from_secs(1)).err(),
        Some(ConnectError::Invalid(_))
    ));

    // a listener that accepts and never answers: the wait is interrupted at the first ask
    let silent = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = silent.local_addr().unwrap().to_string();
    let hold = std::thread::spawn(move || {
        let conn = silent.accept();
        std::thread::sleep(Duration::from_millis(1500));
        drop(conn);
    });
    match Client::connect(&address, None, None, Duration::from_secs(1)) {
        // the HTTP/2 handshake never completes: the connect itself times out
        Err(e) => assert!(matches!(e, ConnectError::Unreachable(_)), "{e:?}"),
        Ok(mut client) => {
            let mut asked = 0;
            let t = Instant::now();
            let e = client
                .call(step_request(1, vec![1]).into(), &mut || {
                    asked += 1;
                    true
                })
                .unwrap_err();
            assert_eq!(e, CallError::Interrupted);
            assert_eq!(asked, 1);
            assert!(t.elapsed() < Duration::from_secs(2));
            assert!(client.is_closed());
        }
    }
    hold.join().unwrap();
}
