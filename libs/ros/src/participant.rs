//! One DDS participant for the nodes hosted in one process (issue 25 item 1, decision 0026).
//!
//! rclcpp gives every node of a context the context's one participant; a node made here has a
//! participant of its own unless the process asked to share ([`share_in_process`], called once by
//! the container before its first node): then every node made afterwards with the same DDS
//! environment and security (the same domain, discovery range and enclave) joins the participant
//! the first of them made. Each node stays an ordinary node on the graph: ros2-client keeps one
//! entry per node in the participant's `ros_discovery_info`, and the participant's one
//! [`DiscoveryInfo`] adds each node's service endpoints to its own entry.
//!
//! The participant lives while a node uses it ([`Arc`]); the list here holds it weakly.

use crate::discovery::DiscoveryInfo;
use crate::env::DdsEnv;
use crate::security::Security;
use ros2_client::Context;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, Weak};

/// A participant, its ros2-client context and its `ros_discovery_info` publisher.
pub(crate) struct Participant {
    // field order = drop order: the discovery thread stops before the context goes
    pub(crate) discovery: DiscoveryInfo,
    pub(crate) context: Context,
}

static SHARE: AtomicBool = AtomicBool::new(false);

type Pool = Vec<(DdsEnv, Security, Weak<Participant>)>;
static POOL: Mutex<Pool> = Mutex::new(Vec::new());

/// From now on, the nodes this process makes share one participant per DDS environment and
/// security (as rclcpp's nodes of one context). For a process hosting several nodes.
pub fn share_in_process() {
    SHARE.store(true, Ordering::SeqCst);
}

/// Whether nodes made now share their participant ([`share_in_process`] was called).
pub fn sharing() -> bool {
    SHARE.load(Ordering::SeqCst)
}

/// The participant for a node with `env` and `security`: the shared one if the process shares and
/// one exists, else a new one made by `build` (and kept for the next node when the process shares).
pub(crate) fn obtain<E>(
    env: &DdsEnv,
    security: &Security,
    build: impl FnOnce() -> Result<Participant, E>,
) -> Result<Arc<Participant>, E> {
    if !sharing() {
        return build().map(Arc::new);
    }
    let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
    pool.retain(|(_, _, p)| p.strong_count() > 0);
    if let Some(p) = pool
        .iter()
        .filter(|(e, s, _)| e == env && s == security)
        .find_map(|(_, _, p)| p.upgrade())
    {
        return Ok(p);
    }
    let p = Arc::new(build()?);
    pool.push((env.clone(), security.clone(), Arc::downgrade(&p)));
    Ok(p)
}
