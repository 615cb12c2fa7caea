//! zenoh's own thread pools. Left to itself zenoh starts five tokio runtimes (rx with two
//! threads, tx, net, acc, app), and a message between two processes wakes three or four of them
//! in turn: a lockstep frame cost 13 context switches over worker and robot-sim. gaitfarm hands
//! them all over to one thread, which halves that (docs/benchmarks.md). A `ZENOH_RUNTIME` the
//! user set is left as it is, e.g. to give a busy router more threads.

const VARIABLE: &str = "ZENOH_RUNTIME";
const ONE_THREAD: &str = "(rx: (handover: app), acc: (handover: app), tx: (handover: app), \
                          net: (handover: app), app: (worker_threads: 1))";

/// Must be called before any other thread starts: zenoh reads the variable once, when it
/// first needs a runtime, and children started later inherit it.
pub fn one_thread_unless_configured() {
    if std::env::var_os(VARIABLE).is_none() {
        // SAFETY: main calls this first, while the process has no other thread that could read
        // or write the environment at the same time.
        unsafe { std::env::set_var(VARIABLE, ONE_THREAD) };
    }
}
