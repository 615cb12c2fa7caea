//! Who a process is to the farm, and who may join it: zenoh's user-password authentication with
//! the secrets read from files or the environment, never from the command line (where `ps`
//! shows them to everyone on the host), and the protected mode that keeps a listener without
//! authentication off the network.

use std::net::IpAddr;
use std::path::{Path, PathBuf};

/// A file with the credentials this process presents: one line `USER:PASSWORD`.
pub const CREDENTIALS_FILE_ENV: &str = "GAITFARM_CREDENTIALS";
/// Or the credentials themselves, in these two variables.
pub const USER_ENV: &str = "GAITFARM_USER";
pub const PASSWORD_ENV: &str = "GAITFARM_PASSWORD";
/// A file of `USER:PASSWORD` lines: who may connect to this process's listeners.
pub const USERS_FILE_ENV: &str = "GAITFARM_USERS";

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CredentialsError {
    #[error("cannot read the credentials or users file {path}: {reason}")]
    Unreadable { path: PathBuf, reason: String },
    #[error("{path}, line {line}: expected USER:PASSWORD with neither empty (and no ':' in USER)")]
    BadLine { path: PathBuf, line: usize },
    #[error("{path} holds no USER:PASSWORD line")]
    Empty { path: PathBuf },
    #[error("{path} holds {lines} lines; a credentials file holds one USER:PASSWORD line")]
    SeveralUsers { path: PathBuf, lines: usize },
    #[error(
        "{path} holds passwords but its group or others may read it (mode {mode:03o}); run `chmod 600 {path}`, \
         as ssh asks of a private key"
    )]
    OthersCanRead { path: PathBuf, mode: u32 },
    #[error("{set} is set but {unset} is not: give both, or a credentials file")]
    HalfSet { set: &'static str, unset: &'static str },
    #[error(
        "refusing to listen on {endpoints} without authentication: anyone who reaches it could \
         take jobs, hand in results and publish on the run. Give --users FILE (USER:PASSWORD lines, \
         see deploy/README.md), listen on 127.0.0.1 only, or accept the risk with --insecure"
    )]
    Unprotected { endpoints: String },
}

/// A user and password, as zenoh's `transport/auth/usrpwd` takes them.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    pub user: String,
    pub password: String,
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Credentials").field("user", &self.user).finish_non_exhaustive()
    }
}

/// One `USER:PASSWORD` line read exactly as zenoh reads its users file (zenoh-transport's
/// `usrpwd.rs`): split at the first ':', user and password each trimmed, neither empty. So
/// what this accepts is what a router compares it with.
fn parse_line(line: &str) -> Option<Credentials> {
    let (user, password) = line.trim().split_once(':')?;
    let (user, password) = (user.trim(), password.trim());
    (!user.is_empty() && !password.is_empty())
        .then(|| Credentials { user: user.to_owned(), password: password.to_owned() })
}

fn read(path: &Path) -> Result<String, CredentialsError> {
    refuse_if_others_can_read(path)?;
    std::fs::read_to_string(path)
        .map_err(|e| CredentialsError::Unreadable { path: path.to_owned(), reason: e.to_string() })
}

/// The non-empty lines of a users file, each checked, with its number.
fn entries(path: &Path, text: &str) -> Result<Vec<Credentials>, CredentialsError> {
    let mut all = Vec::new();
    for (index, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        all.push(parse_line(line).ok_or(CredentialsError::BadLine { path: path.to_owned(), line: index + 1 })?);
    }
    if all.is_empty() {
        return Err(CredentialsError::Empty { path: path.to_owned() });
    }
    Ok(all)
}

/// Reads a credentials file: exactly one `USER:PASSWORD` line.
pub fn read_credentials(path: &Path) -> Result<Credentials, CredentialsError> {
    let mut all = entries(path, &read(path)?)?;
    if all.len() > 1 {
        return Err(CredentialsError::SeveralUsers { path: path.to_owned(), lines: all.len() });
    }
    Ok(all.remove(0))
}

/// Checks a users file as zenoh will read it, so that a mistake is reported with its line
/// before any session opens; returns the user names.
pub fn check_users_file(path: &Path) -> Result<Vec<String>, CredentialsError> {
    Ok(entries(path, &read(path)?)?.into_iter().map(|c| c.user).collect())
}

/// The credentials given through the environment: a file named by [`CREDENTIALS_FILE_ENV`] is
/// read by the caller (clap takes it as `--credentials`); this reads the two variables.
pub fn credentials_from_env() -> Result<Option<Credentials>, CredentialsError> {
    let user = std::env::var(USER_ENV).ok().filter(|v| !v.is_empty());
    let password = std::env::var(PASSWORD_ENV).ok().filter(|v| !v.is_empty());
    match (user, password) {
        (Some(user), Some(password)) => Ok(Some(Credentials { user, password })),
        (None, None) => Ok(None),
        (Some(_), None) => Err(CredentialsError::HalfSet { set: USER_ENV, unset: PASSWORD_ENV }),
        (None, Some(_)) => Err(CredentialsError::HalfSet { set: PASSWORD_ENV, unset: USER_ENV }),
    }
}

/// A file of passwords that its group or others may read is refused, as ssh refuses such a
/// key: whoever could read it could join the farm as its user.
#[cfg(unix)]
fn refuse_if_others_can_read(path: &Path) -> Result<(), CredentialsError> {
    use std::os::unix::fs::PermissionsExt;
    match std::fs::metadata(path) {
        Ok(metadata) if metadata.permissions().mode() & 0o077 != 0 => {
            Err(CredentialsError::OthersCanRead { path: path.to_owned(), mode: metadata.permissions().mode() & 0o777 })
        }
        _ => Ok(()),
    }
}

#[cfg(not(unix))]
fn refuse_if_others_can_read(_path: &Path) -> Result<(), CredentialsError> {
    Ok(())
}

/// Whether a zenoh endpoint (`tcp/127.0.0.1:7447`, `tls/[::1]:7447#...`,
/// `unixsock-stream/PATH`) can only be reached from this host.
pub fn is_local_endpoint(endpoint: &str) -> bool {
    let Some((protocol, rest)) = endpoint.split_once('/') else {
        return false;
    };
    if protocol.starts_with("unixsock") || protocol == "unixpipe" {
        return true;
    }
    let address = rest.split(['?', '#']).next().unwrap_or_default();
    let host = match address.rsplit_once(':') {
        Some((host, _port)) => host,
        None => address,
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    host.eq_ignore_ascii_case("localhost") || host.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// Protected mode: listening beyond this host needs a users file, unless the user accepts the
/// risk (`insecure`).
pub fn check_protected(listen: &[String], authenticated: bool, insecure: bool) -> Result<(), CredentialsError> {
    let open: Vec<&str> = listen.iter().map(String::as_str).filter(|e| !is_local_endpoint(e)).collect();
    if open.is_empty() || authenticated || insecure {
        return Ok(());
    }
    Err(CredentialsError::Unprotected { endpoints: open.join(", ") })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn local_endpoints_are_told_from_open_ones() {
        for local in
            ["tcp/127.0.0.1:7447", "tcp/127.0.0.2:1", "tls/localhost:7447", "tcp/[::1]:7447", "unixsock-stream//tmp/s"]
        {
            assert!(is_local_endpoint(local), "{local}");
        }
        for open in ["tcp/0.0.0.0:7447", "tcp/[::]:0", "tls/10.0.0.5:7447#iface=eth0", "tcp/farm.lab:7447", "nonsense"]
        {
            assert!(!is_local_endpoint(open), "{open}");
        }
    }

    #[test]
    fn protected_mode_refuses_an_open_listener_without_users() {
        let open = vec!["tcp/127.0.0.1:7447".to_owned(), "tcp/0.0.0.0:7448".to_owned()];
        let error = check_protected(&open, false, false).unwrap_err();
        assert!(error.to_string().contains("tcp/0.0.0.0:7448") && error.to_string().contains("--insecure"));
        assert!(check_protected(&open, true, false).is_ok());
        assert!(check_protected(&open, false, true).is_ok());
        assert!(check_protected(&open[..1], false, false).is_ok());
    }

    #[test]
    fn files_are_read_line_by_line_with_clear_errors() {
        let mut file = private_file("lines");
        writeln!(file.1, "worker:s3cret:with:colons").unwrap();
        let credentials = read_credentials(&file.0).unwrap();
        assert_eq!((credentials.user.as_str(), credentials.password.as_str()), ("worker", "s3cret:with:colons"));
        assert!(!format!("{credentials:?}").contains("s3cret"), "Debug never shows the password");
        writeln!(file.1, "\n:nouser").unwrap();
        assert_eq!(check_users_file(&file.0), Err(CredentialsError::BadLine { path: file.0.clone(), line: 3 }));
        let missing = Path::new("/nonexistent/users");
        assert!(matches!(read_credentials(missing), Err(CredentialsError::Unreadable { .. })));
        std::fs::remove_file(&file.0).unwrap();
    }

    /// A file of this test's own that only its owner may read, as credentials must be.
    fn private_file(name: &str) -> (PathBuf, std::fs::File) {
        use std::os::unix::fs::OpenOptionsExt;
        let path = std::env::temp_dir().join(format!("gaitfarm-credentials-{}-{name}", std::process::id()));
        let file = std::fs::OpenOptions::new().write(true).create(true).truncate(true).mode(0o600).open(&path).unwrap();
        (path, file)
    }

    #[test]
    fn a_file_others_may_read_is_refused_with_the_chmod_that_fixes_it() {
        use std::os::unix::fs::PermissionsExt;
        let (path, mut file) = private_file("shared");
        writeln!(file, "worker:secret").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o640)).unwrap();
        let error = read_credentials(&path).unwrap_err();
        assert_eq!(error, CredentialsError::OthersCanRead { path: path.clone(), mode: 0o640 });
        assert!(error.to_string().contains(&format!("chmod 600 {}", path.display())), "{error}");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert!(read_credentials(&path).is_ok());
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_line_is_read_as_zenoh_reads_its_users_file() {
        let (path, mut file) = private_file("spaces");
        writeln!(file, "  worker : s3cret \r").unwrap();
        let credentials = read_credentials(&path).unwrap();
        assert_eq!((credentials.user.as_str(), credentials.password.as_str()), ("worker", "s3cret"));
        std::fs::remove_file(&path).unwrap();
    }
}
