//! `gaitfarm credentials`: adds a host's user to a router's users file, with the credentials
//! file to hand to that host, or revokes one.

use gaitfarm_cli::input_file::BadInput;
use gaitfarm_net::users_file;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub action: Action,
}

#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Give a role (and for a worker, robot-sim or router, its host) a user with a new password:
    /// a line in the users file and USER.credentials for the host. Restart the router to apply
    Add {
        /// coordinator, watcher, worker, robot-sim or router
        role: String,
        /// The host, for a worker, robot-sim or router: a worker there acts as HOST or HOST-N,
        /// a robot-sim's robots are HOST-N
        host: Option<String>,
        /// The router's users file (made if missing, readable by its owner only)
        #[arg(long, value_name = "FILE")]
        users: PathBuf,
        /// Where to write USER.credentials
        #[arg(long, value_name = "DIR", default_value = ".")]
        out: PathBuf,
    },
    /// Remove a user from the users file; restart the router to apply (an open session keeps
    /// going until it reconnects)
    Revoke {
        /// The user, e.g. worker@lab3
        user: String,
        /// The router's users file
        #[arg(long, value_name = "FILE")]
        users: PathBuf,
    },
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.action {
        Action::Add { role, host, users, out } => {
            let user = match host {
                Some(host) => format!("{role}@{host}"),
                None => role,
            };
            let added = users_file::add(&users, &user, &out).map_err(|e| BadInput(e.to_string()))?;
            println!(
                "{} added to {}; hand {} to its host (readable by the service's user only) and restart the router",
                added.user,
                users.display(),
                added.credentials.display()
            );
        }
        Action::Revoke { user, users } => {
            users_file::revoke(&users, &user).map_err(|e| BadInput(format!("cannot revoke {user}: {e}")))?;
            println!("{user} removed from {}; restart the router to apply", users.display());
        }
    }
    Ok(())
}
