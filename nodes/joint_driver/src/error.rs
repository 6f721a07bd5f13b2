//! The binary's errors: every library error is typed; the node reports them through `anyhow`.

/// A library's typed error as an `anyhow` error with the same message (its Display only: the
/// libraries' messages already name their cause, so the source chain is not repeated).
pub(crate) trait OrMsg<T> {
    fn or_msg(self) -> anyhow::Result<T>;
}

impl<T, E: std::fmt::Display> OrMsg<T> for Result<T, E> {
    fn or_msg(self) -> anyhow::Result<T> {
        self.map_err(|e| anyhow::anyhow!("{e}"))
    }
}
