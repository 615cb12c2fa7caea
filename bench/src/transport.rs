//! The link a benchmark's sessions use: plain TCP, or zenoh's TLS or QUIC transport with a
//! certificate authority and a certificate for 127.0.0.1 made for the run by the shipped
//! deploy/make-certificates.sh (openssl), so that they are timed on the same path. TLS needs the
//! `tls` feature, QUIC the `quic` feature; both read zenoh's `transport/link/tls` settings.

use anyhow::{Context, bail};
use std::io::Write;
use std::process::{Command, Stdio};

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    #[default]
    Tcp,
    Tls,
    Quic,
}

const MAKE_CERTIFICATES: &str = include_str!("../../deploy/make-certificates.sh");

pub struct Link {
    transport: Transport,
    /// zenoh settings for every session of the benchmark (the certificates' paths).
    pub cfg: Vec<String>,
    _certificates: Option<tempfile::TempDir>,
}

impl Link {
    pub fn new(transport: Transport) -> anyhow::Result<Self> {
        if transport == Transport::Tcp {
            return Ok(Self { transport, cfg: Vec::new(), _certificates: None });
        }
        if transport == Transport::Tls && !cfg!(feature = "tls") {
            bail!("this gaitfarm was built without TLS: build it with `cargo build --release --features tls`");
        }
        if transport == Transport::Quic && !cfg!(feature = "quic") {
            bail!("this gaitfarm was built without QUIC: build it with `cargo build --release --features quic`");
        }
        let dir = tempfile::tempdir()?;
        let mut bash = Command::new("bash")
            .args(["-s", "--"])
            .arg(dir.path())
            .arg("127.0.0.1")
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .context("cannot run bash to make certificates")?;
        bash.stdin.take().context("no stdin for bash")?.write_all(MAKE_CERTIFICATES.as_bytes())?;
        if !bash.wait()?.success() {
            bail!("making certificates failed (deploy/make-certificates.sh needs openssl)");
        }
        let path = |file: &str| format!("{:?}", dir.path().join(file).display().to_string());
        let cfg = vec![
            format!("transport/link/tls/root_ca_certificate:{}", path("ca.pem")),
            format!("transport/link/tls/listen_certificate:{}", path("127.0.0.1.pem")),
            format!("transport/link/tls/listen_private_key:{}", path("127.0.0.1.key")),
        ];
        Ok(Self { transport, cfg, _certificates: Some(dir) })
    }

    /// A loopback endpoint of this transport on a port that was free a moment ago.
    pub fn endpoint(&self) -> anyhow::Result<String> {
        let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
        let protocol = match self.transport {
            Transport::Tcp => "tcp",
            Transport::Tls => "tls",
            Transport::Quic => "quic",
        };
        Ok(format!("{protocol}/127.0.0.1:{port}"))
    }
}
