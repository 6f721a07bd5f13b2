//! `ros_discovery_info` with the service endpoints of every node of a participant.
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
//! readers and writers added to each node's entry. One such writer per participant: the nodes
//! hosted in one process share their participant (issue 25, `crate::participant`), and each node
//! adds its services under its own name. A reader keeps the last message it received from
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

/// The service endpoints (request reader, reply writer) of each node, by fully qualified name.
type NodeServices = Vec<(String, Vec<(GUID, GUID)>)>;

/// Publishes this participant's `ros_discovery_info` with the service endpoints of its nodes,
/// until dropped.
pub struct DiscoveryInfo {
    services: Arc<Mutex<NodeServices>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl DiscoveryInfo {
    /// Starts publishing for the participant of `context` (nodes' services are added with
    /// [`Self::add_services`]).
    pub fn start(context: &Context) -> Result<Self, DiscoveryError> {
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
        let (context, services2, stop2) = (context.clone(), services.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("ros-discovery".into())
            .spawn(move || publish_loop(&context, &services2, &writer, &stop2))
            .map_err(DiscoveryError::Thread)?;
        Ok(Self {
            services,
            stop,
            thread: Some(thread),
        })
    }

    /// Adds service endpoints (request reader, reply writer) to the entry of the node named
    /// `fully_qualified_name` (`/elbow/plant_sim`).
    pub fn add_services(&self, fully_qualified_name: &str, endpoints: &[(GUID, GUID)]) {
        let mut s = self.services.lock().unwrap_or_else(|e| e.into_inner());
        match s.iter_mut().find(|(n, _)| n == fully_qualified_name) {
            Some((_, e)) => e.extend_from_slice(endpoints),
            None => s.push((fully_qualified_name.to_string(), endpoints.to_vec())),
        }
    }

    /// Forgets the services of a node (it is gone; its entry goes from ros2-client's list too).
    pub fn remove_node(&self, fully_qualified_name: &str) {
        let mut s = self.services.lock().unwrap_or_else(|e| e.into_inner());
        s.retain(|(n, _)| n != fully_qualified_name);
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

/// ros2-client's entries of this participant with each node's `services` added to its entry
/// (by fully qualified name).
pub fn with_services(
    info: &ParticipantEntitiesInfo,
    services: &[(String, Vec<(GUID, GUID)>)],
) -> ParticipantEntitiesInfo {
    let nodes = info
        .nodes()
        .iter()
        .map(|n| {
            let mut n: NodeEntitiesInfo = n.clone();
            let name = n.fully_qualified_name();
            for (_, endpoints) in services.iter().filter(|(s, _)| *s == name) {
                for (reader, writer) in endpoints {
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
    services: &Mutex<NodeServices>,
    writer: &Writer,
    stop: &AtomicBool,
) {
    let mut last: Option<(String, Instant)> = None;
    while !stop.load(Ordering::Relaxed) {
        let endpoints = services.lock().map(|s| s.clone()).unwrap_or_default();
        let info = with_services(&context.participant_entities_info(), &endpoints);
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

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::NodeName;

    /// A test GUID: a fixed participant prefix and entity `key` (reader or writer: only the bytes
    /// matter here).
    fn guid(key: u8) -> GUID {
        let mut b = *b"limbact-test\0\0\0\0";
        b[15] = key;
        GUID::from_bytes(b)
    }

    fn node(name: &str) -> NodeEntitiesInfo {
        NodeEntitiesInfo::new(NodeName::new("/elbow", name).expect("valid name"))
    }

    #[test]
    fn each_node_of_a_shared_participant_gets_its_own_services_and_no_other() {
        let (r1, w1) = (guid(1), guid(2));
        let (r2, w2) = (guid(3), guid(4));
        let participant = Gid::from(guid(9));
        let info = ParticipantEntitiesInfo::new(
            participant,
            vec![
                node("plant_sim"),
                node("torque_controller"),
                node("scenario"),
            ],
        );
        let services = vec![
            ("/elbow/plant_sim".to_string(), vec![(r1, w1)]),
            ("/elbow/torque_controller".to_string(), vec![(r2, w2)]),
        ];
        let out = with_services(&info, &services);
        let mut plant = node("plant_sim");
        plant.add_reader(Gid::from(r1));
        plant.add_writer(Gid::from(w1));
        let mut torque = node("torque_controller");
        torque.add_reader(Gid::from(r2));
        torque.add_writer(Gid::from(w2));
        assert_eq!(out.nodes(), &vec![plant, torque, node("scenario")]);
        assert_eq!(out.gid(), participant);
    }
}
