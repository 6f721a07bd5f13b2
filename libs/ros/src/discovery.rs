//! `ros_discovery_info` with the node's service endpoints.
//!
//! `ros2 node info` lists a node's service servers from `ros_discovery_info`
//! (`rmw_dds_common/msg/ParticipantEntitiesInfo`): every DDS reader of a `rq/<name>Request` topic
//! whose GID is in the node's `reader_gid_seq` is a service server of that node (with its
//! `rr/<name>Reply` writer in `writer_gid_seq`). ros2-client publishes this message for the readers
//! and writers it made itself, but our services run on raw rustdds endpoints (`services.rs`, both
//! RMW request styles), and ros2-client has no public way to add foreign GIDs to a node.
//!
//! So the glue publishes the participant's message itself, from a second writer of the same
//! participant: ros2-client's node entries ([`Context::participant_entities_info`]) with the service
//! readers and writers added to this node's entry. A reader keeps the last message it received from
//! the participant, so this writer republishes whenever the entries change (ros2-client published
//! a new version then) and every [`REPUBLISH_EVERY`] (a late joiner may take the two writers'
//! historical samples in either order; within that period ours is the last again).

use ros2_client::builtin_topics::ros_discovery;
use ros2_client::entities_info::{NodeEntitiesInfo, ParticipantEntitiesInfo};
use ros2_client::{Context, Gid};
use rustdds::no_key::DataWriter;
use rustdds::{CDRSerializerAdapter, TopicKind, GUID};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How often the entries are compared with ros2-client's.
const CHECK_EVERY: Duration = Duration::from_millis(100);
/// Unconditional republication period.
pub const REPUBLISH_EVERY: Duration = Duration::from_secs(2);

type Writer = DataWriter<ParticipantEntitiesInfo, CDRSerializerAdapter<ParticipantEntitiesInfo>>;

/// Why `ros_discovery_info` cannot be published.
#[derive(Debug, thiserror::Error)]
pub enum DiscoveryError {
    #[error("ros_discovery_info {what}: {source}")]
    Create {
        what: &'static str,
        #[source]
        source: rustdds::dds::CreateError,
    },
    #[error("cannot start the ros_discovery_info thread: {0}")]
    Thread(#[source] std::io::Error),
}

/// Publishes this participant's `ros_discovery_info` with the service endpoints of one node, until
/// dropped.
pub struct DiscoveryInfo {
    services: Arc<Mutex<Vec<(GUID, GUID)>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl DiscoveryInfo {
    /// Starts publishing for the node named `fully_qualified_name` (`/elbow/plant_sim`).
    pub fn start(context: &Context, fully_qualified_name: &str) -> Result<Self, DiscoveryError> {
        let create = |what: &'static str| move |source| DiscoveryError::Create { what, source };
        let participant = context.domain_participant();
        let topic = participant
            .create_topic(
                ros_discovery::TOPIC_NAME.to_string(),
                ros_discovery::TYPE_NAME.to_string(),
                &ros_discovery::QOS_PUB,
                TopicKind::NoKey,
            )
            .map_err(create("topic"))?;
        let writer: Writer = participant
            .create_publisher(&ros_discovery::QOS_PUB)
            .map_err(create("publisher"))?
            .create_datawriter_no_key(&topic, None)
            .map_err(create("writer"))?;
        let services = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (context, name, services2, stop2) = (
            context.clone(),
            fully_qualified_name.to_string(),
            services.clone(),
            stop.clone(),
        );
        let thread = std::thread::Builder::new()
            .name("ros-discovery".into())
            .spawn(move || publish_loop(&context, &name, &services2, &writer, &stop2))
            .map_err(DiscoveryError::Thread)?;
        Ok(Self {
            services,
            stop,
            thread: Some(thread),
        })
    }

    /// Adds service endpoints (request reader, reply writer) to the node's entry.
    pub fn add_services(&self, endpoints: &[(GUID, GUID)]) {
        if let Ok(mut s) = self.services.lock() {
            s.extend_from_slice(endpoints);
        }
    }
}

impl Drop for DiscoveryInfo {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// ros2-client's entries of this participant with `services` added to the node `name`.
pub fn with_services(
    info: &ParticipantEntitiesInfo,
    name: &str,
    services: &[(GUID, GUID)],
) -> ParticipantEntitiesInfo {
    let nodes = info
        .nodes()
        .iter()
        .map(|n| {
            let mut n: NodeEntitiesInfo = n.clone();
            if n.fully_qualified_name() == name {
                for (reader, writer) in services {
                    n.add_reader(Gid::from(*reader));
                    n.add_writer(Gid::from(*writer));
                }
            }
            n
        })
        .collect();
    ParticipantEntitiesInfo::new(info.gid(), nodes)
}

fn publish_loop(
    context: &Context,
    name: &str,
    services: &Mutex<Vec<(GUID, GUID)>>,
    writer: &Writer,
    stop: &AtomicBool,
) {
    let mut last: Option<(String, Instant)> = None;
    while !stop.load(Ordering::Relaxed) {
        let endpoints = services.lock().map(|s| s.clone()).unwrap_or_default();
        let info = with_services(&context.participant_entities_info(), name, &endpoints);
        // ParticipantEntitiesInfo has no PartialEq: compare the printed nodes, in a fixed order
        let mut nodes: Vec<String> = info.nodes().iter().map(|n| format!("{n:?}")).collect();
        nodes.sort();
        let printed = nodes.join("\n");
        let due = match &last {
            None => true,
            Some((before, at)) => *before != printed || at.elapsed() >= REPUBLISH_EVERY,
        };
        if due && writer.write(info, None).is_ok() {
            last = Some((printed, Instant::now()));
        }
        std::thread::sleep(CHECK_EVERY);
    }
}
