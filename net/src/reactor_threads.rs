//! Where zenoh's sockets are watched, in the processes at either end of a robot link.
//!
//! zenoh runs five runtimes of its own. A link's socket is registered with the runtime that
//! accepted or connected it (`acc`, `net`), while the link is read by tasks of another (`rx`),
//! so every message that arrives wakes two threads: the one whose epoll saw it, and the reader
//! that one hands it to. Handing `acc` and `net` over to `rx` lets the reader's own thread
//! watch the socket, one wake-up per message: a robot link carries two per camera frame.
//! `rx` keeps its two threads and `tx` its own: a thread that waits on a full queue leaves the
//! other reading. Routers and coordinators keep zenoh's pools as they are: a router
//! whose threads wait routes nothing for anyone (docs/reliability.md).

/// The environment variable zenoh reads its runtimes' layout from, once, when it first starts one.
pub const ZENOH_RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// `acc` and `net` handed over to `rx`, which keeps zenoh's default of two threads.
pub const ROBOT_LINK_RUNTIMES: &str = "(acc: (handover: rx), net: (handover: rx))";

/// Sets [`ROBOT_LINK_RUNTIMES`] unless the user set `ZENOH_RUNTIME` (which then wins).
///
/// # Safety
///
/// Must be called before this process starts any thread: it changes the environment.
pub unsafe fn share_reactor_threads() {
    if std::env::var_os(ZENOH_RUNTIME_ENV).is_none() {
        // SAFETY: the caller guarantees that no other thread exists yet.
        unsafe { std::env::set_var(ZENOH_RUNTIME_ENV, ROBOT_LINK_RUNTIMES) };
    }
}
