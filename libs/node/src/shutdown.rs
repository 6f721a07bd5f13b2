//! SIGINT and SIGTERM, once per process: the one shutdown path of every node (decision 0019).
//!
//! [`install`] starts one thread (signal-hook's iterator) that turns the first SIGINT or SIGTERM
//! into a [`StopSignal`] every node loop of the process sees ([`Stop::requested`] for an async
//! loop, [`Stop::now`] for a thread that polls, such as the EtherCAT cycle). The node loops then
//! do their clean shutdown (the controllers' last safe output, the plant's or driver's safe state,
//! the lifecycle `shutdown` transition on `~/transition_event`, a log line that says why) and the
//! process exits with status 0. A second signal while that runs ends the process at once with
//! 128 + the signal's number (130 for SIGINT, 143 for SIGTERM), as a shell reports a process
//! killed by it.

use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// Which signal asked the process to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    Interrupt,
    Terminate,
}

impl StopSignal {
    fn of(signo: i32) -> Option<Self> {
        match signo {
            SIGINT => Some(Self::Interrupt),
            SIGTERM => Some(Self::Terminate),
            _ => None,
        }
    }
    pub fn number(self) -> i32 {
        match self {
            Self::Interrupt => SIGINT,
            Self::Terminate => SIGTERM,
        }
    }
    /// `SIGINT` / `SIGTERM`, as the log says it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Interrupt => "SIGINT",
            Self::Terminate => "SIGTERM",
        }
    }
    /// The exit status of a process a second signal ended during its shutdown.
    pub fn immediate_exit_status(self) -> i32 {
        128 + self.number()
    }
}

impl std::fmt::Display for StopSignal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How long a node keeps its participant after its last messages (the lifecycle event, the last
/// safe output) before the process ends: the writes are handed to DDS, which sends them from its
/// own thread; a process that exited at once could take them along unsent.
pub const LINGER: Duration = Duration::from_millis(500);

/// The process's stop request, shared by every node loop (clone freely).
#[derive(Clone)]
pub struct Stop {
    signo: Arc<AtomicI32>,
    notify: Arc<tokio::sync::Notify>,
}

impl Stop {
    /// A stop request nobody signals (tests, and processes that do not stop on signals).
    pub fn never() -> Self {
        Self {
            signo: Arc::new(AtomicI32::new(0)),
            notify: Arc::new(tokio::sync::Notify::new()),
        }
    }

    /// The signal received, if any (for a thread that polls).
    pub fn now(&self) -> Option<StopSignal> {
        StopSignal::of(self.signo.load(Ordering::SeqCst))
    }

    /// Waits for the first signal (at once if it came already).
    pub async fn requested(&self) -> StopSignal {
        loop {
            let notified = self.notify.notified();
            if let Some(s) = self.now() {
                return s;
            }
            notified.await;
        }
    }

    /// Records `signo` as the process's stop request and wakes every waiting loop; true if it was
    /// the first.
    pub fn raise(&self, signal: StopSignal) -> bool {
        let first = self
            .signo
            .compare_exchange(0, signal.number(), Ordering::SeqCst, Ordering::SeqCst)
            .is_ok();
        self.notify.notify_waiters();
        first
    }
}

/// Why the SIGINT/SIGTERM handling could not be installed (kept for every later call, hence the
/// shared `io::Error`).
#[derive(Debug, Clone, thiserror::Error)]
pub enum InstallError {
    #[error("cannot register for SIGINT/SIGTERM: {0}")]
    Register(#[source] Arc<std::io::Error>),
    #[error("cannot start the signal thread: {0}")]
    Thread(#[source] Arc<std::io::Error>),
}

static PROCESS: OnceLock<Result<Stop, InstallError>> = OnceLock::new();

/// The program's name for the line printed when a second signal ends it.
fn program() -> String {
    std::env::args()
        .next()
        .and_then(|a| {
            std::path::Path::new(&a)
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
        })
        .unwrap_or_else(|| "node".into())
}

/// The process's stop request; the first call installs the SIGINT/SIGTERM handler thread.
pub fn install() -> Result<Stop, InstallError> {
    PROCESS
        .get_or_init(|| {
            let stop = Stop::never();
            let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
                .map_err(|e| InstallError::Register(Arc::new(e)))?;
            let s = stop.clone();
            std::thread::Builder::new()
                .name("signals".into())
                .spawn(move || {
                    for signo in signals.forever() {
                        let Some(signal) = StopSignal::of(signo) else {
                            continue;
                        };
                        if !s.raise(signal) {
                            eprintln!(
                                "{}: {signal} during the shutdown: exiting at once (status {})",
                                program(),
                                signal.immediate_exit_status()
                            );
                            std::process::exit(signal.immediate_exit_status());
                        }
                    }
                })
                .map_err(|e| InstallError::Thread(Arc::new(e)))?;
            Ok(stop)
        })
        .clone()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_signal_is_kept_and_wakes_a_waiting_loop() {
        let stop = Stop::never();
        assert_eq!(stop.now(), None);
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .unwrap();
        let waiter = stop.clone();
        let got = rt.block_on(async move {
            let wait = tokio::spawn(async move { waiter.requested().await });
            tokio::task::yield_now().await;
            assert!(stop.raise(StopSignal::Terminate));
            assert!(!stop.raise(StopSignal::Interrupt), "only the first counts");
            wait.await.unwrap()
        });
        assert_eq!(got, StopSignal::Terminate);
    }

    #[test]
    fn a_stop_that_came_before_the_wait_is_seen_at_once_and_the_exit_status_names_the_signal() {
        let stop = Stop::never();
        stop.raise(StopSignal::Interrupt);
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
            .unwrap();
        assert_eq!(rt.block_on(stop.requested()), StopSignal::Interrupt);
        assert_eq!(StopSignal::Interrupt.immediate_exit_status(), 130);
        assert_eq!(StopSignal::Terminate.immediate_exit_status(), 143);
        assert_eq!(StopSignal::Terminate.to_string(), "SIGTERM");
    }
}
