//! Logging to stderr and `/rosout` (`rcl_interfaces/msg/Log`), filtered by `--log-level`.

use crate::args::LogLevel;
use crate::clock::NodeClock;
use limbact_msgs::rcl_interfaces::Log;
use ros2_client::Publisher;
use std::sync::Arc;

/// Cheap to clone; usable from any thread.
#[derive(Clone)]
pub struct Logger {
    /// Logger name as rcl forms it: the fully qualified node name without the leading `/`, with `.`.
    name: String,
    level: LogLevel,
    rosout: Option<Arc<Publisher<Log>>>,
    stdout: bool,
    clock: NodeClock,
}

impl Logger {
    pub(crate) fn new(
        fq_node: &str,
        level: LogLevel,
        rosout: Option<Publisher<Log>>,
        stdout: bool,
        clock: NodeClock,
    ) -> Self {
        Self {
            name: fq_node.trim_start_matches('/').replace('/', "."),
            level,
            rosout: rosout.map(Arc::new),
            stdout,
            clock,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn enabled(&self, level: LogLevel) -> bool {
        level >= self.level
    }

    /// Logs one line; `file`/`line` say where (use `file!()`, `line!()`).
    pub fn log(&self, level: LogLevel, msg: &str, file: &str, line: u32) {
        if !self.enabled(level) {
            return;
        }
        let stamp = self.clock.now();
        if self.stdout {
            eprintln!(
                "[{}] [{}.{:09}] [{}]: {msg}",
                level.name(),
                stamp.sec,
                stamp.nanosec,
                self.name
            );
        }
        if let Some(p) = &self.rosout {
            let entry = Log {
                stamp,
                level: level.code(),
                name: self.name.clone(),
                msg: msg.to_string(),
                file: file.to_string(),
                function: String::new(),
                line,
            };
            if let Err(e) = p.publish(entry) {
                eprintln!("[WARN] [{}]: cannot publish to /rosout: {e:?}", self.name);
            }
        }
    }

    pub fn debug(&self, msg: &str) {
        self.log(LogLevel::Debug, msg, "", 0)
    }
    pub fn info(&self, msg: &str) {
        self.log(LogLevel::Info, msg, "", 0)
    }
    pub fn warn(&self, msg: &str) {
        self.log(LogLevel::Warn, msg, "", 0)
    }
    pub fn error(&self, msg: &str) {
        self.log(LogLevel::Error, msg, "", 0)
    }
}

/// Forwards records of the `log` crate: this workspace's own (`limbact*` targets) go through the
/// node [`Logger`] (stderr and `/rosout`); other libraries' (rustdds, ros2-client) go to stderr
/// only, at warning and above unless `--enable-external-lib-logs` was given.
struct LogBridge {
    logger: Logger,
    external: bool,
}

impl log::Log for LogBridge {
    fn enabled(&self, m: &log::Metadata) -> bool {
        let level = from_log_level(m.level());
        if m.target().starts_with("limbact") {
            self.logger.enabled(level)
        } else {
            level
                >= if self.external {
                    self.logger.level
                } else {
                    LogLevel::Warn.max(self.logger.level)
                }
        }
    }
    fn log(&self, record: &log::Record) {
        let msg = record.args().to_string();
        if let Some(topic) =
            crate::security::SecurityEvents::global().observe(record.target(), &msg)
        {
            // a security event is never filtered out (stderr only: see below)
            eprintln!(
                "[WARN] [{}]: DDS security refused a remote endpoint on {topic}: {msg}",
                self.logger.name
            );
            return;
        }
        if !self.enabled(record.metadata()) {
            return;
        }
        let level = from_log_level(record.level());
        if record.target().starts_with("limbact") {
            self.logger.log(
                level,
                &msg,
                record.file().unwrap_or(""),
                record.line().unwrap_or(0),
            );
        } else {
            // never to /rosout: publishing could log again from inside the DDS library
            eprintln!(
                "[{}] [{}] [{}]: {msg}",
                level.name(),
                self.logger.name,
                record.target()
            );
        }
    }
    fn flush(&self) {}
}

fn from_log_level(l: log::Level) -> LogLevel {
    match l {
        log::Level::Error => LogLevel::Error,
        log::Level::Warn => LogLevel::Warn,
        log::Level::Info => LogLevel::Info,
        log::Level::Debug | log::Level::Trace => LogLevel::Debug,
    }
}

impl Logger {
    /// Makes this logger the process's `log` backend (once per process; `Err` if one is set: its
    /// text says a logger is already installed).
    pub fn install_as_log_backend(
        &self,
        external_lib_logs: bool,
    ) -> Result<(), log::SetLoggerError> {
        let max = if external_lib_logs || self.level == LogLevel::Debug {
            log::LevelFilter::Debug
        } else {
            log::LevelFilter::Info
        };
        log::set_boxed_logger(Box::new(LogBridge {
            logger: self.clone(),
            external: external_lib_logs,
        }))
        .map(|()| log::set_max_level(max))
    }
}
