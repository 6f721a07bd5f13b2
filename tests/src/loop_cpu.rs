//! `--loop-cpu`: the CPU a realtime loop's processes are pinned to (decision 0010, "own stalls": a
//! serial loop on one core is frozen as a whole when the VM stalls that core, which the plant
//! excuses; spread over cores, a frozen controller looks dead to the plant on the other one).

/// `last` (the last CPU this process may use), `none` (no pinning) or a CPU index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoopCpu(String);

impl Default for LoopCpu {
    fn default() -> Self {
        Self("last".into())
    }
}

impl std::str::FromStr for LoopCpu {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "last" | "none" => Ok(Self(s.into())),
            _ => s
                .parse::<usize>()
                .map(|_| Self(s.into()))
                .map_err(|_| format!("'{s}' is not a CPU index, 'last' or 'none'")),
        }
    }
}

impl LoopCpu {
    /// The CPU index, `None` for `none`; an index this process may not use is an error.
    pub fn resolve(&self) -> Result<Option<usize>, String> {
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        match self.0.as_str() {
            "none" => Ok(None),
            "last" => Ok(Some(cpus - 1)),
            n => {
                let i: usize = n.parse().map_err(|_| format!("--loop-cpu {n}"))?;
                if i < cpus {
                    Ok(Some(i))
                } else {
                    Err(format!(
                        "--loop-cpu {i}: this process may use {cpus} CPUs (0..{})",
                        cpus - 1
                    ))
                }
            }
        }
    }
}

/// Pins the calling thread to `cpu`.
pub fn pin_this_thread(cpu: usize) -> Result<(), String> {
    crate::graph::pin_self_to(cpu).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_choices_parse_and_a_bad_one_names_itself() {
        assert_eq!("last".parse::<LoopCpu>(), Ok(LoopCpu::default()));
        assert_eq!("none".parse::<LoopCpu>().unwrap().resolve(), Ok(None));
        assert_eq!("0".parse::<LoopCpu>().unwrap().resolve(), Ok(Some(0)));
        let e = "two".parse::<LoopCpu>().unwrap_err();
        assert!(e.contains("'two'"), "{e}");
        assert!("4096".parse::<LoopCpu>().unwrap().resolve().is_err());
    }
}
