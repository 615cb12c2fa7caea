//! What arrives on the coordinator's queryables, decoded and checked, and how it is answered.

use gaitfarm_protocol::codec::worth_a_warning;
use gaitfarm_protocol::run_stream::Rejections;
use gaitfarm_protocol::worker_to_coordinator::{JobResult, LeaseRequest};
use gaitfarm_protocol::{ClientId, codec, keys};
use zenoh::pubsub::Publisher;
use zenoh::query::Query;

/// Why a lease or result request was not taken.
pub enum Refusal {
    Malformed(String),
    Impostor(String),
}

impl From<String> for Refusal {
    fn from(reason: String) -> Self {
        Refusal::Malformed(reason)
    }
}

pub fn lease_request(query: &Query) -> Result<LeaseRequest, Refusal> {
    let request: LeaseRequest = decode(query)?;
    own_name(query, &request.worker)?;
    Ok(request)
}

pub fn job_result(query: &Query) -> Result<JobResult, Refusal> {
    let result: JobResult = decode(query)?;
    own_name(query, &result.worker)?;
    Ok(result)
}

/// A request's worker must be the one its key names: the router's access control lets a
/// host's credentials ask on that host's names' keys only, so the key is who asked.
fn own_name(query: &Query, worker: &ClientId) -> Result<(), Refusal> {
    let key = query.key_expr().as_str();
    match keys::worker_of_run_key(key) {
        Some(named) if named == *worker => Ok(()),
        _ => Err(Refusal::Impostor(format!(
            "the request names worker {worker} but came on {key}: a worker asks under its own name"
        ))),
    }
}

/// Counts and logs a request made under another worker's name.
pub fn count_impostor(rejections: &mut Rejections, query: &Query, reason: &str) {
    rejections.impostors += 1;
    if worth_a_warning(rejections.impostors) {
        tracing::warn!(key = %query.key_expr(), reason, impostors = rejections.impostors, "request under another worker's name refused");
    }
}

/// A request that did not decode: counted, logged, and answered with the reason.
pub async fn refuse_malformed(rejections: &mut Rejections, query: &Query, reason: &str) {
    rejections.malformed += 1;
    if worth_a_warning(rejections.malformed) {
        tracing::warn!(key = %query.key_expr(), reason, malformed = rejections.malformed, "malformed request refused");
    }
    reply_error(query, reason).await;
}

/// The `from` of a history query, which carries nothing else.
pub fn history_from(query: &Query) -> Result<u64, String> {
    if query.payload().is_some_and(|p| !p.is_empty()) {
        return Err("a history query carries no payload; ask with ?from=SEQ".into());
    }
    match query.parameters().get("from") {
        None => Ok(0),
        Some(from) => from.parse::<u64>().map_err(|_| format!("from={from:?} is not a sequence number")),
    }
}

fn decode<T: serde::de::DeserializeOwned>(query: &Query) -> Result<T, String> {
    let payload = query.payload().ok_or("the request has no payload")?;
    codec::decode(&payload.to_bytes()).map_err(|e| format!("malformed request: {e}"))
}

pub async fn reply_bincode<T: serde::Serialize>(query: &Query, value: &T) {
    send_reply(query, codec::encode(value).map_err(|e| e.to_string())).await;
}

pub async fn send_reply(query: &Query, bytes: Result<Vec<u8>, String>) {
    match bytes {
        Ok(bytes) => {
            if let Err(error) = query.reply(query.key_expr().clone(), bytes).await {
                tracing::warn!(%error, key = %query.key_expr(), "cannot send a reply");
            }
        }
        Err(error) => tracing::error!(%error, "cannot encode a reply"),
    }
}

pub async fn reply_error(query: &Query, reason: &str) {
    tracing::debug!(key = %query.key_expr(), reason, "request refused");
    if let Err(error) = query.reply_err(reason.to_owned()).await {
        tracing::warn!(%error, "cannot send an error reply");
    }
}

pub async fn put(publisher: &Publisher<'static>, message: Vec<u8>) {
    if let Err(error) = publisher.put(message).await {
        tracing::warn!(%error, key = %publisher.key_expr(), "cannot publish");
    }
}
