//! The in-process path between nodes hosted in one process (the container, issue 13 item 4).
//!
//! Every loop topic is still published on DDS with the QoS of its table row (decision 0004), for
//! observers and recorders; a hosted node that subscribes to a topic another hosted node publishes
//! gets the value itself from that publisher ([`LoopOutput::publish`] hands a clone over a channel:
//! no serialization, no DDS round trip) and does not take the DDS copy of it:
//!
//! - if every node kind that publishes the topic in the limbact graph ([`LOOP_TOPIC_PUBLISHERS`]) is
//!   hosted and publishes it under the same resolved name, the subscriber has no DDS reader at all;
//! - otherwise (e.g. `torque_reference`, which the scenario also publishes, with the scenario in
//!   its own process) it keeps its DDS reader and drops the samples of the co-located writers
//!   (their GUIDs), so each sample reaches it exactly once.
//!
//! A process that hosts one node uses [`LocalBus::none`]: every input is its DDS reader, every
//! sample is written on DDS. In a container a loop publisher skips the DDS write while no DDS
//! reader of its topic is known anywhere ([`ReaderWatch`], as rclcpp skips the inter-process
//! publish when every subscription is intra-process): an observer that appears gets the samples
//! from its discovery on, as a volatile reader gets them from its match on.

use super::RunnerError;
use limbact_msgs::RosMessage;
use limbact_ros::qos::TopicQos;
use limbact_ros::{ReaderWatch, RosNode};
use ros2_client::{Gid, Publisher, Subscription};
use std::any::Any;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};
use tokio::sync::mpsc::{unbounded_channel, UnboundedReceiver, UnboundedSender};

/// A sample that could not be published (counted on `/diagnostics`, never fatal).
#[derive(Debug, thiserror::Error)]
#[error("publishing {topic}: {detail}")]
pub struct PublishFailed {
    pub topic: &'static str,
    pub detail: String,
}

/// The loop topics (relative names, as their subscribers name them) and the node kinds that publish each in the limbact graph.
/// A topic not listed here keeps its DDS reader in every case.
pub const LOOP_TOPIC_PUBLISHERS: &[(&str, &[&str])] = &[
    (crate::topics::CLOCK, &["plant_sim"]),
    (crate::topics::JOINT_STATES, &["plant_sim"]),
    (crate::topics::CHAMBER_A_PRESSURE, &["plant_sim"]),
    (crate::topics::CHAMBER_B_PRESSURE, &["plant_sim"]),
    (crate::topics::SUPPLY_PRESSURE, &["plant_sim"]),
    (crate::topics::HYDRAULIC_STATE, &["plant_sim"]),
    (crate::topics::INTERACTION_TORQUE, &["plant_sim"]),
    (crate::topics::ARM_STATE, &["plant_sim"]),
    (
        crate::topics::VALVE_COMMAND,
        &[
            "torque_controller",
            "position_controller",
            "diagnostic_controller",
        ],
    ),
    (
        crate::topics::TORQUE_REFERENCE,
        &["position_controller", "scenario"],
    ),
    (crate::topics::POSITION_REFERENCE, &["scenario"]),
    (
        crate::topics::TORQUE_CONTROLLER_STATE,
        &["torque_controller"],
    ),
    (
        crate::topics::POSITION_CONTROLLER_STATE,
        &["position_controller"],
    ),
    (
        crate::topics::DIAGNOSTIC_CONTROLLER_STATE,
        &["diagnostic_controller"],
    ),
];

/// One resolved topic on the bus.
struct Topic<M> {
    /// the in-process subscribers
    subscribers: Mutex<Vec<UnboundedSender<M>>>,
    /// the DDS writers of the hosted publishers (their samples are dropped by a DDS reader)
    writers: Mutex<Vec<Gid>>,
}

impl<M> Default for Topic<M> {
    fn default() -> Self {
        Self {
            subscribers: Mutex::new(Vec::new()),
            writers: Mutex::new(Vec::new()),
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

#[derive(Default)]
struct BusState {
    topics: HashMap<String, Arc<dyn Any + Send + Sync>>,
    /// (node kind, resolved topic) of every hosted publisher
    published: Vec<(String, String)>,
}

/// The in-process topics of the nodes hosted in one process. Cheap to clone (shared).
#[derive(Clone, Default)]
pub struct LocalBus {
    state: Option<Arc<Mutex<BusState>>>,
}

impl LocalBus {
    /// No in-process path: every input is a DDS reader (a process with one node).
    pub fn none() -> Self {
        Self { state: None }
    }

    /// A bus for the nodes of one process.
    pub fn shared() -> Self {
        Self {
            state: Some(Arc::default()),
        }
    }

    fn topic<M: Send + 'static>(state: &mut BusState, resolved: &str) -> Arc<Topic<M>> {
        let entry = state
            .topics
            .entry(resolved.to_string())
            .or_insert_with(|| Arc::new(Topic::<M>::default()));
        match entry.clone().downcast::<Topic<M>>() {
            Ok(t) => t,
            // the same name with another type: a separate (unconnected) entry, as DDS would
            // refuse to match them
            Err(_) => Arc::new(Topic::<M>::default()),
        }
    }

    /// Whether this is a container's bus (several nodes in the process).
    pub fn is_shared(&self) -> bool {
        self.state.is_some()
    }

    /// A publisher of node `kind` on `topic`: DDS with `qos`, and the hosted subscribers.
    pub fn publisher<M: RosMessage + Clone + Send + 'static>(
        &self,
        node: &mut RosNode,
        kind: &str,
        topic: &'static str,
        qos: TopicQos,
    ) -> Result<LoopOutput<M>, RunnerError> {
        let dds: Publisher<M> = node.publisher(topic, qos)?;
        let local = match &self.state {
            None => None,
            Some(state) => {
                let resolved = node.resolve(topic)?;
                let mut s = lock(state);
                s.published.push((kind.to_string(), resolved.clone()));
                let t = Self::topic::<M>(&mut s, &resolved);
                lock(&t.writers).push(Gid::from(dds.guid()));
                Some(t)
            }
        };
        // with no in-process subscriber possible (one node in its process) every sample goes on
        // DDS, as before; in a container a sample nobody on DDS would take is not written there
        let readers = match &local {
            Some(_) => Some(node.reader_watch(topic)?),
            None => None,
        };
        Ok(LoopOutput {
            dds,
            local,
            topic,
            readers,
        })
    }

    /// A subscription on `topic`: the hosted publishers' values in-process, and DDS with `qos`
    /// unless every publisher of the topic is hosted. Call after every hosted node has made its
    /// publishers.
    pub fn subscription<M: RosMessage + Clone + Send + 'static>(
        &self,
        node: &mut RosNode,
        topic: &'static str,
        qos: TopicQos,
    ) -> Result<LoopInput<M>, RunnerError> {
        let Some(state) = &self.state else {
            return Ok(LoopInput {
                dds: Some(node.subscription(topic, qos)?),
                local: None,
                skip: Vec::new(),
            });
        };
        let resolved = node.resolve(topic)?;
        let (t, closed) = {
            let mut s = lock(state);
            let closed = Self::covered(&s, topic, &resolved);
            (Self::topic::<M>(&mut s, &resolved), closed)
        };
        let skip = lock(&t.writers).clone();
        let local = if skip.is_empty() {
            None
        } else {
            let (tx, rx) = unbounded_channel();
            lock(&t.subscribers).push(tx);
            Some(Mutex::new(rx))
        };
        let dds = if closed && local.is_some() {
            None
        } else {
            Some(node.subscription(topic, qos)?)
        };
        let input = LoopInput { dds, local, skip };
        node.logger()
            .info(&format!("input {resolved}: {}", input.paths()));
        Ok(input)
    }

    /// Every node kind that publishes the subscriber's `topic` (its relative name) in the graph is
    /// hosted and publishes it under the subscriber's `resolved` name.
    fn covered(s: &BusState, topic: &str, resolved: &str) -> bool {
        let Some((_, kinds)) = LOOP_TOPIC_PUBLISHERS.iter().find(|(t, _)| *t == topic) else {
            return false;
        };
        kinds
            .iter()
            .all(|k| s.published.iter().any(|(pk, pt)| pk == k && pt == resolved))
    }
}

/// A loop topic's publisher: the hosted subscribers in-process, and DDS for every reader there.
pub struct LoopOutput<M: RosMessage> {
    dds: Publisher<M>,
    local: Option<Arc<Topic<M>>>,
    topic: &'static str,
    /// in a container: whether any DDS reader of the topic is known (none: the write is skipped)
    readers: Option<ReaderWatch>,
}

impl<M: RosMessage + Clone> LoopOutput<M> {
    /// To the hosted subscribers first (a clone each), then on DDS (in a container only while a
    /// DDS reader of the topic is known: [`ReaderWatch`]).
    pub fn publish(&self, m: M) -> Result<(), PublishFailed> {
        if let Some(t) = &self.local {
            // a receiver gone (its node stopped) is no error of this publisher
            lock(&t.subscribers).retain(|s| s.send(m.clone()).is_ok());
        }
        if let Some(watch) = &self.readers {
            if !watch.has_readers() {
                return Ok(());
            }
        }
        self.dds.publish(m).map_err(|e| PublishFailed {
            topic: self.topic,
            detail: format!("{e:?}"),
        })
    }
}

/// A loop topic's subscription: the hosted publishers' values in-process, the others' on DDS.
pub struct LoopInput<M: RosMessage> {
    dds: Option<Subscription<M>>,
    local: Option<Mutex<UnboundedReceiver<M>>>,
    /// co-located DDS writers whose samples came in-process already
    skip: Vec<Gid>,
}

impl<M: RosMessage + 'static> LoopInput<M> {
    /// The next message, from either path (cancel-safe: nothing is lost when another branch of a
    /// `select!` wins).
    pub async fn take(&self) -> Result<M, ros2_client::ReadError> {
        let local = async {
            match &self.local {
                // a plain lock held only for the poll (no await under it): no semaphore per take
                Some(rx) => match std::future::poll_fn(|cx| lock(rx).poll_recv(cx)).await {
                    Some(m) => m,
                    None => std::future::pending().await,
                },
                None => std::future::pending().await,
            }
        };
        let dds = async {
            let Some(sub) = &self.dds else {
                return std::future::pending().await;
            };
            loop {
                match sub.async_take().await {
                    Ok((_, info)) if self.skip.contains(&info.publisher_gid()) => continue,
                    Ok((m, _)) => return Ok(m),
                    Err(e) => return Err(e),
                }
            }
        };
        // in-process first (and no random number per wait)
        tokio::select! {
            biased;
            m = local => Ok(m),
            r = dds => r,
        }
    }

    /// The next message waiting on either path, without waiting (for a node whose loop polls,
    /// the scenario): the in-process one first.
    pub fn try_take(&self) -> Result<Option<M>, ros2_client::ReadError> {
        if let Some(rx) = &self.local {
            if let Ok(m) = lock(rx).try_recv() {
                return Ok(Some(m));
            }
        }
        let Some(sub) = &self.dds else {
            return Ok(None);
        };
        loop {
            match sub.take()? {
                Some((_, info)) if self.skip.contains(&info.publisher_gid()) => continue,
                Some((m, _)) => return Ok(Some(m)),
                None => return Ok(None),
            }
        }
    }

    /// Whether every sample of this input comes in-process (no DDS reader).
    pub fn in_process_only(&self) -> bool {
        self.local.is_some() && self.dds.is_none()
    }

    /// How this input is fed (for the start-up log): `in-process`, `DDS` or both.
    pub fn paths(&self) -> &'static str {
        match (self.local.is_some(), self.dds.is_some()) {
            (true, true) => "in-process + DDS",
            (true, false) => "in-process",
            _ => "DDS",
        }
    }
}
