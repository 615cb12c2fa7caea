//! Fuzzing of every decoder: random, truncated and mutated encodings of every message type
//! the protocol carries. Each must decode or fail with an error that says what is wrong,
//! never panic, and never allocate more than a few times the bytes it was given and serde's
//! capped first reservation (nothing past the codec's size limit), whatever a length prefix
//! claims. Bounded: 20 000 mutations and 20 000 random bodies, each tried on all eight decoders, a few
//! seconds in all.

mod samples;

use gaitfarm_protocol::client_to_robot::{Request, Step};
use gaitfarm_protocol::codec::{MAX_MESSAGE_BYTES, PROTOCOL_VERSION};
use gaitfarm_protocol::coordinator_to_worker::ResultReply;
use gaitfarm_protocol::robot_to_client::{Reply, Stepped};
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest};
use gaitfarm_protocol::{CodecError, decode, encode};
use proptest::prelude::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The system allocator, keeping for each thread the bytes live and the most live at once
/// since the last [`reset_peak`], so that a test can bound what one decode allocated.
struct Measuring;

thread_local! {
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: every call is passed on to the system allocator unchanged; the bookkeeping touches
// only const-initialised thread-locals, which never allocate.
unsafe impl GlobalAlloc for Measuring {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = LIVE.try_with(|live| {
            live.set(live.get() + layout.size());
            let _ = PEAK.try_with(|peak| peak.set(peak.get().max(live.get())));
        });
        // SAFETY: the caller's layout, as GlobalAlloc requires.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        let _ = LIVE.try_with(|live| live.set(live.get().saturating_sub(layout.size())));
        // SAFETY: allocated by `alloc` above with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Measuring = Measuring;

fn reset_peak() {
    PEAK.with(|peak| LIVE.with(|live| peak.set(live.get())));
}

/// What decoding `len` bytes may allocate at most: the decoded value is no larger than its
/// encoding, and a vector growing to it may hold twice that while moving (a few times `len`),
/// plus the first reservation of the vector being read when the input ran out, which serde
/// caps at 1 MiB whatever its length prefix claims; past the size limit a decoder allocates
/// nothing. So a message at the 4 MiB limit costs at most 18 MiB.
fn allowed_allocation(len: usize) -> usize {
    if len > MAX_MESSAGE_BYTES as usize + 4 {
        return 1024;
    }
    4 * len + 2 * 1024 * 1024
}

/// Decodes `bytes` as `T`, checking what any decode must guarantee; returns whether it decoded.
fn decode_checked<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> bool {
    let before = LIVE.with(Cell::get);
    reset_peak();
    let decoded = decode::<T>(bytes);
    let peak = PEAK.with(Cell::get).saturating_sub(before);
    assert!(
        peak <= allowed_allocation(bytes.len()),
        "decoding {} bytes as {} allocated {peak} bytes at once",
        bytes.len(),
        std::any::type_name::<T>()
    );
    match decoded {
        Ok(_) => true,
        Err(error) => {
            assert!(!error.to_string().is_empty());
            false
        }
    }
}

/// Every decoder on the same bytes: a message sent to the wrong key meets the wrong decoder.
fn decode_as_everything(bytes: &[u8]) {
    decode_checked::<Request>(bytes);
    decode_checked::<Step>(bytes);
    decode_checked::<Reply>(bytes);
    decode_checked::<Stepped>(bytes);
    decode_checked::<LeaseRequest>(bytes);
    decode_checked::<samples::SampleLeaseReply>(bytes);
    decode_checked::<JobResult>(bytes);
    decode_checked::<ResultReply>(bytes);
}

/// One valid encoding of every message of every type.
fn every_encoding() -> Vec<Vec<u8>> {
    let mut all: Vec<Vec<u8>> = Vec::new();
    all.extend(samples::requests().iter().map(|m| encode(m).unwrap()));
    all.push(encode(&samples::step()).unwrap());
    all.extend(samples::replies().iter().map(|m| encode(m).unwrap()));
    all.push(encode(&samples::stepped()).unwrap());
    all.extend(samples::lease_requests().iter().map(|m| encode(m).unwrap()));
    all.extend(samples::lease_replies().iter().map(|m| encode(m).unwrap()));
    all.extend(samples::job_results().iter().map(|m| encode(m).unwrap()));
    all.extend(samples::result_replies().iter().map(|m| encode(m).unwrap()));
    all
}

/// How a valid encoding is broken.
#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    Set(Vec<(usize, u8)>),
    Insert(usize, Vec<u8>),
    Remove(usize, usize),
    /// A varint claiming 2^62 (0xFD and eight bytes) where a length may be read.
    HugeLength(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Truncate),
        proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8).prop_map(Mutation::Set),
        (any::<usize>(), proptest::collection::vec(any::<u8>(), 1..64)).prop_map(|(at, b)| Mutation::Insert(at, b)),
        (any::<usize>(), 1usize..64).prop_map(|(at, n)| Mutation::Remove(at, n)),
        any::<usize>().prop_map(Mutation::HugeLength),
    ]
}

fn mutate(mut bytes: Vec<u8>, mutation: &Mutation) -> Vec<u8> {
    let len = bytes.len();
    match mutation {
        Mutation::Truncate(at) => bytes.truncate(at % len),
        Mutation::Set(changes) => {
            for (at, value) in changes {
                bytes[at % len] = *value;
            }
        }
        Mutation::Insert(at, inserted) => {
            let at = at % (len + 1);
            bytes.splice(at..at, inserted.iter().copied());
        }
        Mutation::Remove(at, n) => {
            let at = at % len;
            bytes.drain(at..(at + n).min(len));
        }
        Mutation::HugeLength(at) => {
            let at = 4 + at % (len - 3);
            let mut huge = vec![0xFD];
            huge.extend((1u64 << 62).to_le_bytes());
            bytes.splice(at..at, huge);
        }
    }
    bytes
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20_000))]

    #[test]
    fn mutated_messages_are_decoded_or_refused_within_the_limit(which in any::<usize>(), mutation in mutation()) {
        let all = every_encoding();
        let bytes = mutate(all[which % all.len()].clone(), &mutation);
        decode_as_everything(&bytes);
    }

    #[test]
    fn random_bodies_are_decoded_or_refused_within_the_limit(body in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let mut bytes = b"GF".to_vec();
        bytes.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
        bytes.extend_from_slice(&body);
        decode_as_everything(&bytes);
        decode_as_everything(&body);
    }
}

#[test]
fn every_message_cut_short_is_an_error() {
    for bytes in every_encoding() {
        for len in 0..bytes.len() {
            let cut = &bytes[..len];
            decode_as_everything(cut);
        }
    }
    // Each type refuses its own encoding cut short (a shorter message of another type may
    // decode: `Reply::Done` is two bytes).
    for request in samples::requests() {
        let bytes = encode(&request).unwrap();
        assert!((0..bytes.len()).all(|len| decode::<Request>(&bytes[..len]).is_err()));
    }
    for result in samples::job_results() {
        let bytes = encode(&result).unwrap();
        assert!((0..bytes.len()).all(|len| decode::<JobResult>(&bytes[..len]).is_err()));
    }
}

#[test]
fn another_version_and_stray_bytes_say_what_they_are() {
    for bytes in every_encoding() {
        let mut other = bytes.clone();
        other[2..4].copy_from_slice(&(PROTOCOL_VERSION - 1).to_le_bytes());
        assert!(matches!(decode::<JobResult>(&other), Err(CodecError::VersionMismatch { older: "sending", .. })));
        let mut stray = bytes;
        stray[0] = b'{';
        assert!(matches!(decode::<Request>(&stray), Err(CodecError::BadMagic { .. })));
    }
}

#[test]
fn a_message_at_the_limit_is_read_and_one_over_it_is_not() {
    // At the limit: a header and a body of exactly MAX_MESSAGE_BYTES, a vector of bytes.
    let body_len = MAX_MESSAGE_BYTES as usize - 5; // the varint 0xFC and four bytes of length
    let at_limit = encode(&serde_bytes::ByteBuf::from(vec![7u8; body_len])).unwrap();
    assert_eq!(at_limit.len(), 4 + MAX_MESSAGE_BYTES as usize);
    reset_peak();
    let before = LIVE.with(Cell::get);
    assert!(decode::<serde_bytes::ByteBuf>(&at_limit).is_ok());
    let peak = PEAK.with(Cell::get) - before;
    assert!(peak >= body_len, "the allocator sees the decoded body ({peak} bytes)");
    decode_as_everything(&at_limit);
    let mut over = at_limit;
    over.push(0);
    assert!(matches!(decode::<serde_bytes::ByteBuf>(&over), Err(CodecError::TooLarge { .. })));
    decode_as_everything(&over);
    // The robot protocol's own limit.
    let limit = gaitfarm_protocol::codec::ROBOT_MESSAGE_LIMIT;
    let big = vec![0u8; limit + 1];
    assert!(matches!(
        gaitfarm_protocol::codec::decode_within::<Request>(&big, limit),
        Err(CodecError::TooLarge { .. })
    ));
}
