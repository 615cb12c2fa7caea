//! Every message type survives the codec, and no input, however broken, makes decoding panic.

mod samples;

use gaitfarm_protocol::client_to_robot::{Request, Step};
use gaitfarm_protocol::coordinator_to_worker::ResultReply;
use gaitfarm_protocol::robot_to_client::{Reply, Stepped};
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest};
use gaitfarm_protocol::{decode, encode};
use proptest::prelude::*;
use samples::{frame, replies, requests};

#[test]
fn every_message_round_trips() {
    for request in requests() {
        assert_eq!(decode::<Request>(&encode(&request).unwrap()).unwrap(), request);
    }
    for reply in replies() {
        assert_eq!(decode::<Reply>(&encode(&reply).unwrap()).unwrap(), reply);
    }
    let step = samples::step();
    assert_eq!(decode::<Step>(&encode(&step).unwrap()).unwrap(), step);
    let stepped = samples::stepped();
    assert_eq!(decode::<Stepped>(&encode(&stepped).unwrap()).unwrap(), stepped);
    for request in samples::lease_requests() {
        assert_eq!(decode::<LeaseRequest>(&encode(&request).unwrap()).unwrap(), request);
    }
    for reply in samples::lease_replies() {
        assert_eq!(decode::<samples::SampleLeaseReply>(&encode(&reply).unwrap()).unwrap(), reply);
    }
    for result in samples::job_results() {
        assert_eq!(decode::<JobResult>(&encode(&result).unwrap()).unwrap(), result);
    }
    for reply in samples::result_replies() {
        assert_eq!(decode::<ResultReply>(&encode(&reply).unwrap()).unwrap(), reply);
    }
}

#[test]
fn a_sensor_frame_is_compact() {
    let bytes = encode(&Reply::Sensors(Box::new(frame()))).unwrap();
    assert!(bytes.len() < 34_000, "{} bytes", bytes.len());
}

#[test]
fn every_truncation_is_an_error() {
    let mut encoded: Vec<Vec<u8>> = requests().iter().map(|r| encode(r).unwrap()).collect();
    encoded.extend(replies().iter().map(|r| encode(r).unwrap()));
    for bytes in encoded {
        for len in 0..bytes.len() {
            assert!(decode::<Request>(&bytes[..len]).is_err() || decode::<Reply>(&bytes[..len]).is_err());
            assert!(decode::<Reply>(&bytes[..len]).is_err(), "a reply cut to {len} bytes decoded");
        }
    }
}

#[test]
fn oversized_input_is_refused_before_decoding() {
    let mut bytes = encode(&Reply::Done).unwrap();
    bytes.resize(5 * 1024 * 1024, 0);
    assert!(matches!(decode::<Reply>(&bytes), Err(gaitfarm_protocol::CodecError::TooLarge { .. })));
}

#[test]
fn a_hostile_length_prefix_is_refused_without_allocating_it() {
    // A header, then a varint length of 2^62 (0xFD: eight little-endian bytes follow), as the
    // first thing a decoder reads: a vector's or a string's length. Reserving it would abort
    // the process; the decoders reserve only what the input can hold (serde caps a vector's
    // first reservation, bincode checks a string's length against the bytes left) and run out
    // of input.
    let mut hostile = encode(&()).unwrap();
    hostile.push(0xFD);
    hostile.extend((1u64 << 62).to_le_bytes());
    assert!(matches!(decode::<Vec<u8>>(&hostile), Err(gaitfarm_protocol::CodecError::Malformed(_))));
    assert!(matches!(decode::<Vec<f64>>(&hostile), Err(gaitfarm_protocol::CodecError::Malformed(_))));
    assert!(matches!(decode::<String>(&hostile), Err(gaitfarm_protocol::CodecError::Malformed(_))));
    // And every message that starts with an id or a vector.
    assert!(decode::<Request>(&hostile).is_err());
    assert!(decode::<LeaseRequest>(&hostile).is_err());
    assert!(decode::<JobResult>(&hostile).is_err());
}

#[test]
fn an_invalid_id_inside_a_message_is_refused() {
    #[derive(serde::Serialize)]
    struct FakeRequest {
        client: String,
        command: u32,
    }
    let bytes = encode(&FakeRequest { client: "bad/id/*".into(), command: 0 }).unwrap();
    assert!(decode::<Request>(&bytes).is_err());
}

proptest! {
    #[test]
    fn garbage_never_panics(body in proptest::collection::vec(any::<u8>(), 0..512)) {
        let mut bytes = b"GF".to_vec();
        bytes.extend_from_slice(&gaitfarm_protocol::codec::PROTOCOL_VERSION.to_le_bytes());
        bytes.extend_from_slice(&body);
        let _ = decode::<Request>(&bytes);
        let _ = decode::<Reply>(&bytes);
        let _ = decode::<Step>(&bytes);
        let _ = decode::<Stepped>(&bytes);
        let _ = decode::<LeaseRequest>(&bytes);
        let _ = decode::<samples::SampleLeaseReply>(&bytes);
        let _ = decode::<JobResult>(&bytes);
        let _ = decode::<ResultReply>(&bytes);
        let _ = decode::<Request>(&body);
    }

    #[test]
    fn flipped_bytes_never_panic(index in 0usize..2000, value in any::<u8>()) {
        let mut bytes = encode(&Reply::Sensors(Box::new(frame()))).unwrap();
        let i = index % bytes.len();
        bytes[i] = value;
        let _ = decode::<Reply>(&bytes);
    }
}
