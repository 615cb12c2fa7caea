//! The connection arguments every role shares, and the zenoh settings gaitfarm relies on.
//!
//! Multicast scouting is always off: endpoints are explicit, so a farm never joins a stranger's
//! on the same network by accident. A peer listens on this host only unless told otherwise, and
//! a listener beyond it needs authentication (`credentials`).

use std::path::PathBuf;
use std::time::Duration;
use zenoh::qos::CongestionControl;
use zenoh::query::ConsolidationMode;
use zenoh::{Config, Session, Wait};

use crate::credentials::{self, CREDENTIALS_FILE_ENV, CredentialsError, USERS_FILE_ENV};
pub use gaitfarm_protocol::codec::ROBOT_MESSAGE_LIMIT;
use gaitfarm_protocol::codec::{self, CodecError};

/// The router a local farm listens on, and where a role connects when told nothing.
pub const DEFAULT_ROUTER: &str = "tcp/127.0.0.1:7447";

/// Where a peer listens when told nothing: this host only, at a port of the system's choosing.
/// zenoh's own default is every interface, which would put every process of a local farm on
/// the network without authentication.
pub const DEFAULT_PEER_LISTEN: &str = "tcp/127.0.0.1:0";

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    Peer,
    Client,
    Router,
}

#[derive(Debug, Clone, Default, clap::Args)]
pub struct ConnectArgs {
    /// zenoh session mode [default: the --zenoh-config file's, else peer]
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Endpoint to connect to, e.g. tcp/10.0.0.5:7447 (repeatable) [default: tcp/127.0.0.1:7447
    /// when no --listen is given either]
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable) [default for a peer:
    /// tcp/127.0.0.1:0, this host only]. Beyond 127.0.0.1 it needs --users or --insecure
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// A file whose one line is USER:PASSWORD: who this process is to a router that
    /// authenticates (deploy/README.md). Or set GAITFARM_USER and GAITFARM_PASSWORD
    #[arg(long, env = CREDENTIALS_FILE_ENV, value_name = "FILE")]
    pub credentials: Option<PathBuf>,
    /// A file of USER:PASSWORD lines: who may connect to this process's listeners; every
    /// connection must then authenticate
    #[arg(long, env = USERS_FILE_ENV, value_name = "FILE")]
    pub users: Option<PathBuf>,
    /// Listen beyond this host without --users, so that anyone who reaches the port joins the farm
    #[arg(long)]
    pub insecure: bool,
    /// For a router: a network interface on which links to other sites' routers arrive
    /// (repeatable; a tunnel's, e.g. wg0). Only links there may carry the farm between sites
    #[arg(long, value_name = "INTERFACE")]
    pub router_interface: Vec<String>,
    /// Whether GAITFARM_USER and GAITFARM_PASSWORD count: yes for a role started from the
    /// command line, no for the sessions a local farm, demo or benchmark opens to the router it
    /// started itself, which authenticates nobody.
    #[arg(skip = true)]
    pub credentials_from_env: bool,
    /// A zenoh configuration file (JSON5); the options above override it
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Any other zenoh setting as KEY:VALUE, VALUE in JSON5 (repeatable), e.g.
    /// transport/link/tx/lease:3000
    #[arg(long = "cfg", value_name = "KEY:VALUE")]
    pub cfg: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    #[error("cannot read zenoh configuration {path}: {reason}")]
    ConfigFile { path: PathBuf, reason: String },
    #[error("bad --cfg {entry:?}: expected KEY:VALUE with VALUE in JSON5")]
    CfgSyntax { entry: String },
    #[error("zenoh refused the setting {key} = {value}: {reason}")]
    Setting { key: String, value: String, reason: String },
    #[error(
        "--cfg {entry:?}: multicast scouting stays off, so that nothing on the network joins the farm past \
         --connect and --listen"
    )]
    Multicast { entry: String },
    #[error(transparent)]
    Credentials(#[from] CredentialsError),
    #[error(transparent)]
    Access(#[from] crate::access_control::AccessError),
    #[error(
        "cannot open a zenoh session: {0} (is the router running, and if it authenticates, were --credentials given?)"
    )]
    Open(String),
}

impl ConnectError {
    /// Whether the user's settings are wrong (a file, a `--cfg`), rather than the network.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, ConnectError::Open(_))
    }
}

impl ConnectArgs {
    /// Arguments that connect to one endpoint, as tests and the farm's children use them.
    pub fn connecting_to(endpoint: impl Into<String>) -> Self {
        Self { connect: vec![endpoint.into()], ..Self::default() }
    }

    pub fn to_config(&self) -> Result<Config, ConnectError> {
        let mut config = match &self.zenoh_config {
            Some(path) => Config::from_file(path)
                .map_err(|e| ConnectError::ConfigFile { path: path.clone(), reason: e.to_string() })?,
            None => Config::default(),
        };
        // --mode, else the file's mode, else peer.
        let file_mode = self.zenoh_config.as_ref().and_then(|_| config.get_json("mode").ok());
        let mode = match (self.mode, file_mode.as_deref()) {
            (Some(Mode::Peer), _) | (None, Some("\"peer\"" | "null") | None) => "peer",
            (Some(Mode::Client), _) | (None, Some("\"client\"")) => "client",
            (Some(Mode::Router), _) | (None, Some("\"router\"")) => "router",
            (None, Some(other)) => {
                return Err(ConnectError::Setting {
                    key: "mode".into(),
                    value: other.into(),
                    reason: "expected peer, client or router".into(),
                });
            }
        };
        set(&mut config, "mode", &json_string(mode))?;
        set(&mut config, "scouting/multicast/enabled", "false")?;
        let connect = if self.connect.is_empty() && self.listen.is_empty() && self.zenoh_config.is_none() {
            vec![DEFAULT_ROUTER.to_owned()]
        } else {
            self.connect.clone()
        };
        if !connect.is_empty() {
            set(&mut config, "connect/endpoints", &json_list(&connect))?;
        }
        if !self.listen.is_empty() {
            set(&mut config, "listen/endpoints", &json_list(&self.listen))?;
        } else if mode == "peer"
            && config.get_json("listen/endpoints").ok() == Config::default().get_json("listen/endpoints").ok()
        {
            set(&mut config, "listen/endpoints", &json_list(&[DEFAULT_PEER_LISTEN.to_owned()]))?;
        }
        if mode == "peer" {
            // Two peers that learn of each other through gossip would otherwise open links to
            // each other at once; only the one with the greater id opens.
            set(
                &mut config,
                "scouting/gossip/autoconnect_strategy",
                r#"{peer: {to_router: "always", to_peer: "greater-zid"}}"#,
            )?;
        }
        for entry in &self.cfg {
            let (key, value) = entry.split_once(':').ok_or_else(|| ConnectError::CfgSyntax { entry: entry.clone() })?;
            if key.trim_matches('/') == "scouting/multicast/enabled" && value.trim() != "false" {
                return Err(ConnectError::Multicast { entry: entry.clone() });
            }
            set(&mut config, key, value)?;
        }
        let users = self.authenticate(&mut config)?;
        if mode == "router"
            && let Some(users) = users
        {
            apply_access_control(&mut config, &users, &self.router_interface)?;
        }
        let authenticated = config.get_json("transport/auth/usrpwd/dictionary_file").is_ok_and(|v| v != "null");
        credentials::check_protected(&listen_endpoints(&config, mode), authenticated, self.insecure)?;
        Ok(config)
    }

    /// Sets zenoh's user-password authentication from the files and the environment; returns
    /// the users who may connect, if this process checks them.
    fn authenticate(&self, config: &mut Config) -> Result<Option<Vec<String>>, ConnectError> {
        if let Some(presented) = self.presented()? {
            set(config, "transport/auth/usrpwd/user", &json_string(&presented.user))?;
            // Not through `set`: its error would quote the value.
            config.insert_json5("transport/auth/usrpwd/password", &json_string(&presented.password)).map_err(|_| {
                ConnectError::Setting {
                    key: "transport/auth/usrpwd/password".into(),
                    value: "(hidden)".into(),
                    reason: "not a valid password".into(),
                }
            })?;
        }
        let Some(path) = &self.users else {
            return Ok(None);
        };
        let users = credentials::check_users_file(path)?;
        set(config, "transport/auth/usrpwd/dictionary_file", &json_string(&path.display().to_string()))?;
        Ok(Some(users))
    }

    /// The credentials this process presents, if any: from `--credentials` or the environment.
    fn presented(&self) -> Result<Option<credentials::Credentials>, CredentialsError> {
        match &self.credentials {
            Some(path) => credentials::read_credentials(path).map(Some),
            None if self.credentials_from_env => credentials::credentials_from_env(),
            None => Ok(None),
        }
    }

    /// The user this process presents, if any.
    pub fn user(&self) -> Option<String> {
        self.presented().ok().flatten().map(|c| c.user)
    }

    /// Opens the session. A session that connects somewhere is watched: while it reaches
    /// nobody, it says which endpoint fails and why (`link_watch`).
    pub async fn open(&self) -> Result<Session, ConnectError> {
        let config = self.to_config()?;
        let endpoints = connect_endpoints(&config);
        let session = zenoh::open(config).await.map_err(|e| ConnectError::Open(e.to_string()))?;
        crate::link_watch::report_unreachable(session.clone(), endpoints);
        Ok(session)
    }
}

/// A router that authenticates lets each user do what its name says (`access_control`),
/// unless its configuration brings rules of its own.
fn apply_access_control(
    config: &mut Config,
    users: &[String],
    router_interfaces: &[String],
) -> Result<(), ConnectError> {
    let own_rules = config.get_json("access_control/rules").is_ok_and(|rules| rules != "[]" && rules != "null");
    if own_rules {
        tracing::info!("the zenoh configuration brings its own access_control rules; gaitfarm's are not applied");
        return Ok(());
    }
    let acl = crate::access_control::access_control(users, router_interfaces)?;
    set(config, "access_control", &acl.to_string())
}

fn set(config: &mut Config, key: &str, value: &str) -> Result<(), ConnectError> {
    config.insert_json5(key, value).map_err(|e| ConnectError::Setting {
        key: key.to_owned(),
        value: value.to_owned(),
        reason: e.to_string(),
    })
}

/// The endpoints a session with `config` connects to (a plain list, or per mode as zenoh's
/// defaults have them: none of those is set by gaitfarm).
fn connect_endpoints(config: &Config) -> Vec<String> {
    let json = config.get_json("connect/endpoints").unwrap_or_default();
    match serde_json::from_str::<serde_json::Value>(&json) {
        Ok(serde_json::Value::Array(list)) => list.iter().filter_map(|e| e.as_str().map(str::to_owned)).collect(),
        _ => Vec::new(),
    }
}

/// The endpoints a session with `config` will listen on, in `mode`: a plain list, or the
/// per-mode lists zenoh's defaults use.
fn listen_endpoints(config: &Config, mode: &str) -> Vec<String> {
    let Ok(json) = config.get_json("listen/endpoints") else {
        return Vec::new();
    };
    match serde_json::from_str::<serde_json::Value>(&json) {
        Ok(serde_json::Value::Array(list)) => list.iter().filter_map(|e| e.as_str().map(str::to_owned)).collect(),
        Ok(serde_json::Value::Object(by_mode)) => by_mode
            .get(mode)
            .and_then(|list| list.as_array())
            .map(|list| list.iter().filter_map(|e| e.as_str().map(str::to_owned)).collect())
            .unwrap_or_default(),
        _ => Vec::new(),
    }
}

fn json_string(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| json_string(s)).collect();
    format!("[{}]", quoted.join(","))
}

/// The error reply zenoh makes up for a query that timed out.
const ZENOH_TIMEOUT: &[u8] = b"Timeout";

/// Why a request over zenoh got no usable answer.
#[derive(Debug, thiserror::Error)]
pub enum RpcError {
    #[error("no reply from {key} within {timeout:?}: is the peer running and connected?")]
    NoReply { key: String, timeout: Duration },
    #[error("the peer at {key} answered with an error: {reason}")]
    Remote { key: String, reason: String },
    #[error("cannot encode or decode a message for {key}: {source}")]
    Codec { key: String, source: CodecError },
    #[error("zenoh failed on {key}: {reason}")]
    Zenoh { key: String, reason: String },
}

/// One request, one reply: a `get` on a single queryable, with nothing consolidated away and
/// flow control that blocks rather than drops.
pub async fn call<Req, Rep>(session: &Session, key: &str, request: &Req, timeout: Duration) -> Result<Rep, RpcError>
where
    Req: serde::Serialize,
    Rep: serde::de::DeserializeOwned,
{
    call_within(session, key, request, timeout, codec::MAX_MESSAGE_BYTES as usize).await
}

/// [`call`] for a protocol that carries no request over `max_bytes` (the robot protocol,
/// [`ROBOT_MESSAGE_LIMIT`]): a larger request is refused here, before anything is sent.
pub async fn call_within<Req, Rep>(
    session: &Session,
    key: &str,
    request: &Req,
    timeout: Duration,
    max_bytes: usize,
) -> Result<Rep, RpcError>
where
    Req: serde::Serialize,
    Rep: serde::de::DeserializeOwned,
{
    let codec_error = |source| RpcError::Codec { key: key.to_owned(), source };
    let payload = codec::encode(request).map_err(codec_error)?;
    if payload.len() > max_bytes {
        return Err(codec_error(CodecError::TooLarge { len: payload.len(), limit: max_bytes as u64 }));
    }
    let replies = session
        .get(key)
        .payload(payload)
        .consolidation(ConsolidationMode::None)
        .congestion_control(CongestionControl::Block)
        .timeout(timeout)
        .await
        .map_err(|e| RpcError::Zenoh { key: key.to_owned(), reason: e.to_string() })?;
    match replies.recv_async().await {
        Ok(reply) => match reply.result() {
            Ok(sample) => codec::decode(&sample.payload().to_bytes()).map_err(codec_error),
            // zenoh itself answers a query that timed out (in this session or at a router on
            // the way) with this error: nobody answered.
            Err(error) if error.payload().to_bytes().as_ref() == ZENOH_TIMEOUT => {
                Err(RpcError::NoReply { key: key.to_owned(), timeout })
            }
            Err(error) => Err(RpcError::Remote {
                key: key.to_owned(),
                reason: String::from_utf8_lossy(&error.payload().to_bytes()).into_owned(),
            }),
        },
        Err(_) => Err(RpcError::NoReply { key: key.to_owned(), timeout }),
    }
}

/// A publisher of a stream that anyone may subscribe to (a run's evaluations, a worker's
/// fitness, a robot's frames). Under congestion a message is dropped for the subscriber that
/// cannot take it, so that a slow or frozen observer never holds the publisher back (with
/// `Block`, zenoh waits up to five seconds per message for it). Every such stream has a way
/// to recover what a subscriber missed: the run's history, the next frame.
pub fn stream_publisher(session: &Session, key: String) -> Result<zenoh::pubsub::Publisher<'static>, RpcError> {
    session
        .declare_publisher(key.clone())
        .congestion_control(CongestionControl::Drop)
        .wait()
        .map_err(|e| RpcError::Zenoh { key, reason: e.to_string() })
}
