//! How a gaitfarm process joins a farm's zenoh network: the connection arguments every role
//! takes, its credentials, and the request/reply calls and streams it uses.
//!
//! [`connect`] opens a session (multicast scouting off, a peer on loopback unless told, a
//! listener beyond it only with authentication) and holds `call` and `stream_publisher`;
//! [`credentials`] reads who this process is and who may connect to it; [`access_control`]
//! turns a router's users into what each may do, and [`users_file`] adds and revokes them; [`link_watch`] says what is wrong while a
//! session reaches nobody; [`reactor_threads`] lays out zenoh's threads for a robot link's ends.

pub mod access_control;
pub mod connect;
pub mod credentials;
pub mod link_watch;
pub mod reactor_threads;
pub mod users_file;
