//! A router's users file, edited as hosts come and go: a new user gets a password of its own
//! and a credentials file for its host, both readable by their owner only; revoking a user is
//! removing its line. The router reads the file when it starts.

use crate::access_control::{AccessError, Identity, access_control};
use crate::credentials::{self, CredentialsError};
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum UsersFileError {
    #[error(transparent)]
    Credentials(#[from] CredentialsError),
    #[error(transparent)]
    Access(#[from] AccessError),
    #[error("{user} is already in {path}: revoke it first to give it a new password")]
    AlreadyThere { user: String, path: PathBuf },
    #[error("{user} is not in {path}")]
    NotThere { user: String, path: PathBuf },
    #[error("{user:?} is no role this farm knows: coordinator, watcher, worker@HOST, robot-sim@HOST or router@SITE")]
    UnknownRole { user: String },
    #[error("{path} already exists; move it away or choose another --out")]
    Exists { path: PathBuf },
    #[error("cannot write {path}: {reason}")]
    Write { path: PathBuf, reason: String },
    #[error("cannot draw a password from the operating system: {0}")]
    Random(String),
}

/// What `add` made: the credentials file to hand to the host.
#[derive(Debug)]
pub struct Added {
    pub user: String,
    pub credentials: PathBuf,
}

/// Adds `user` to the users file at `users` (made if missing) with a new password, and writes
/// `out/USER.credentials` for its host. The whole file is checked as the router will read it.
pub fn add(users: &Path, user: &str, out: &Path) -> Result<Added, UsersFileError> {
    if Identity::of(user)? == Identity::Unknown {
        return Err(UsersFileError::UnknownRole { user: user.to_owned() });
    }
    let mut known = if users.exists() { credentials::check_users_file(users)? } else { Vec::new() };
    if known.iter().any(|u| u == user) {
        return Err(UsersFileError::AlreadyThere { user: user.to_owned(), path: users.to_owned() });
    }
    known.push(user.to_owned());
    access_control(&known, &[])?;
    let credentials = out.join(format!("{user}.credentials"));
    if credentials.exists() {
        return Err(UsersFileError::Exists { path: credentials });
    }
    let line = format!("{user}:{}\n", password()?);
    write_private(&credentials, &line, false)?;
    let ends_cleanly = std::fs::read(users).map_or(true, |text| text.is_empty() || text.ends_with(b"\n"));
    write_private(users, &if ends_cleanly { line } else { format!("\n{line}") }, true)?;
    Ok(Added { user: user.to_owned(), credentials })
}

/// Removes `user`'s line from the users file.
pub fn revoke(users: &Path, user: &str) -> Result<(), UsersFileError> {
    let known = credentials::check_users_file(users)?;
    if !known.iter().any(|u| u == user) {
        return Err(UsersFileError::NotThere { user: user.to_owned(), path: users.to_owned() });
    }
    let text = std::fs::read_to_string(users)
        .map_err(|e| UsersFileError::Write { path: users.to_owned(), reason: e.to_string() })?;
    let kept: String = text
        .lines()
        .filter(|line| line.split_once(':').is_none_or(|(name, _)| name.trim() != user))
        .map(|line| format!("{line}\n"))
        .collect();
    // Written beside it and renamed over it, so that a crash leaves the old file or the new.
    let fresh = users.with_extension("new");
    let _ = std::fs::remove_file(&fresh);
    write_private(&fresh, &kept, false)?;
    std::fs::rename(&fresh, users).map_err(|e| UsersFileError::Write { path: users.to_owned(), reason: e.to_string() })
}

/// 24 random bytes, as 48 hexadecimal digits: no character a users file or a shell treats
/// specially.
fn password() -> Result<String, UsersFileError> {
    let mut bytes = [0u8; 24];
    getrandom::fill(&mut bytes).map_err(|e| UsersFileError::Random(e.to_string()))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

fn write_private(path: &Path, text: &str, append: bool) -> Result<(), UsersFileError> {
    let failed = |e: std::io::Error| UsersFileError::Write { path: path.to_owned(), reason: e.to_string() };
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(append)
        .write(true)
        .create_new(!append)
        .mode(0o600)
        .open(path)
        .map_err(failed)?;
    file.write_all(text.as_bytes()).map_err(failed)?;
    file.sync_all().map_err(failed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_host_is_added_and_revoked_by_one_line() {
        let dir = tempfile::tempdir().unwrap();
        let users = dir.path().join("users");
        let lab3 = add(&users, "worker@lab3", dir.path()).unwrap();
        add(&users, "watcher", dir.path()).unwrap();
        let presented = credentials::read_credentials(&lab3.credentials).unwrap();
        assert_eq!(presented.user, "worker@lab3");
        assert_eq!(presented.password.len(), 48);
        assert_eq!(credentials::check_users_file(&users).unwrap(), ["worker@lab3", "watcher"]);
        assert!(matches!(add(&users, "worker@lab3", dir.path()), Err(UsersFileError::AlreadyThere { .. })));
        assert!(matches!(add(&users, "worker", dir.path()), Err(UsersFileError::Access(_))));
        assert!(matches!(add(&users, "admin", dir.path()), Err(UsersFileError::UnknownRole { .. })));
        revoke(&users, "worker@lab3").unwrap();
        assert_eq!(credentials::check_users_file(&users).unwrap(), ["watcher"]);
        assert!(matches!(revoke(&users, "worker@lab3"), Err(UsersFileError::NotThere { .. })));
    }
}
