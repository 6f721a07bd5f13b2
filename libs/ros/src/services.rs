//! Services served over raw DDS readers/writers so that both request styles are answered:
//!
//! * **Fast-DDS style** (rmw_fastrtps, ros2-client, RTI "extended"): the payload is the request;
//!   the correlation travels as `related_sample_identity` in inline QoS (or, from ros2-client
//!   clients, is the request's own sample identity). The reply carries `related_sample_identity`.
//! * **rmw_cyclonedds style**: the payload starts with a 16-byte header `{uint64 client; int64
//!   seq}` that the reply must echo before the response.
//!
//! A request with `related_sample_identity` is Fast-DDS style. Without it, it is Cyclone style when
//! its header's `seq` equals the DDS sequence number of the sample (rmw_cyclonedds numbers requests
//! 1, 2, … per client, like the DDS writer does), and otherwise whichever layout decodes.
//!
//! A reply is held back until the client's reply reader has matched our reply writer (a reader of
//! the same DDS participant as the request writer), for at most [`REPLY_MATCH_WAIT`], as
//! rmw_cyclonedds and rmw_fastrtps do; otherwise a fresh client's first reply can be lost.
//! See `docs/decisions/0002-parameter-services-both-styles.md`.

use crate::wire::{RawAdapter, RawBody, RawSample};
use limbact_msgs::{cdr, RosMessage};
use rustdds::no_key::{DataWriter, SimpleDataReader};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{
    DataWriterStatus, DomainParticipant, QosPolicyBuilder, RTPSEntity, SampleIdentity,
    SequenceNumber, StatusEvented, Timestamp, TopicKind, WriteOptionsBuilder, GUID,
};
use std::collections::{BTreeSet, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a reply waits for the client's reply reader to match before it is sent anyway.
pub const REPLY_MATCH_WAIT: Duration = Duration::from_millis(1000);
/// How long the server thread sleeps when idle (it wakes at once on a request); bounds how long
/// dropping the server takes.
const IDLE_WAIT: Duration = Duration::from_millis(100);
/// How often waiting replies look for their client's reader.
const MATCH_POLL: Duration = Duration::from_millis(1);

/// Request layout, as detected per request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequestStyle {
    FastDds,
    Cyclone,
}

/// Why a request was not answered, or why the service endpoints could not be made. Each names the
/// service (or the request type) it concerns.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The request body is not a CDR encoding of the request type.
    #[error("{ros_type}: {source}")]
    Request {
        ros_type: &'static str,
        #[source]
        source: cdr::CdrError,
    },
    /// The response could not be encoded.
    #[error("response: {0}")]
    Response(#[source] cdr::CdrError),
    /// A request too short for the Cyclone DDS request header.
    #[error("{0} bytes, shorter than the 16-byte request header")]
    ShortHeader(usize),
    /// Neither request layout (plain, or with the Cyclone header) decodes.
    #[error("neither layout decodes: as plain request: {plain}; with Cyclone header: {cyclone}")]
    NeitherLayout {
        plain: Box<ServiceError>,
        cyclone: Box<ServiceError>,
    },
    /// A DDS entity of a service (`what`: e.g. `/n/get_parameters: request topic`) cannot be made.
    #[error("{what}: {source}")]
    Create {
        what: String,
        #[source]
        source: rustdds::dds::CreateError,
    },
    #[error("cannot start service thread: {0}")]
    Thread(#[source] std::io::Error),
}

/// Decodes a request body, runs the service, encodes the response body. `Err`: undecodable.
pub type Handler = Box<dyn Fn(&[u8], bool) -> Result<Vec<u8>, ServiceError> + Send>;

/// Wraps a typed function as a [`Handler`].
pub fn typed_handler<Req: RosMessage, Resp: RosMessage>(
    f: impl Fn(&Req) -> Resp + Send + 'static,
) -> Handler {
    Box::new(move |body, le| {
        let (req, _) = cdr::from_body::<Req>(body, le).map_err(|source| ServiceError::Request {
            ros_type: Req::ROS_TYPE,
            source,
        })?;
        cdr::to_body(&f(&req)).map_err(ServiceError::Response)
    })
}

/// One service definition for [`ServiceServer::start`].
pub struct ServiceDef {
    /// Fully resolved service name, e.g. `/elbow/plant_sim/get_parameters`.
    pub name: String,
    /// `pkg::srv::dds_::Name_Request_` and `…_Response_`.
    pub request_type: String,
    pub response_type: String,
    pub handler: Handler,
}

impl ServiceDef {
    pub fn new<Req: RosMessage, Resp: RosMessage>(
        name: impl Into<String>,
        f: impl Fn(&Req) -> Resp + Send + 'static,
    ) -> Self {
        Self {
            name: name.into(),
            request_type: Req::dds_type_name(),
            response_type: Resp::dds_type_name(),
            handler: typed_handler(f),
        }
    }
}

struct Endpoint {
    def: ServiceDef,
    reader: SimpleDataReader<RawSample, RawAdapter>,
    writer: DataWriter<RawBody, RawAdapter>,
    /// Readers currently matched to `writer` (from its PublicationMatched statuses).
    matched_readers: BTreeSet<GUID>,
}

struct Pending {
    endpoint: usize,
    body: Vec<u8>,
    related: Option<SampleIdentity>,
    /// The request writer: its participant must have a reader matched to our reply writer.
    client: GUID,
    deadline: Instant,
}

/// Counters, for tests and diagnostics.
#[derive(Debug, Default)]
pub struct ServiceStats {
    pub fast_dds_requests: AtomicU64,
    pub cyclone_requests: AtomicU64,
    pub undecodable_requests: AtomicU64,
    pub replies_sent_matched: AtomicU64,
    /// Replies sent after [`REPLY_MATCH_WAIT`] without seeing the client's reader: possibly lost.
    pub replies_sent_unmatched: AtomicU64,
}

/// A thread serving a set of services until dropped.
pub struct ServiceServer {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    stats: Arc<ServiceStats>,
    /// (request reader, reply writer) of each service, for `ros_discovery_info`
    endpoint_guids: Vec<(GUID, GUID)>,
}

/// The QoS of service topics (`rmw_qos_profile_services_default`): reliable, volatile, keep last 10.
pub fn service_qos() -> rustdds::QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(100),
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
        .build()
}

impl ServiceServer {
    pub fn start(
        participant: &DomainParticipant,
        defs: Vec<ServiceDef>,
    ) -> Result<Self, ServiceError> {
        let create = |what: String| move |source| ServiceError::Create { what, source };
        let qos = service_qos();
        let publisher = participant
            .create_publisher(&qos)
            .map_err(create("service publisher".into()))?;
        let subscriber = participant
            .create_subscriber(&qos)
            .map_err(create("service subscriber".into()))?;
        let mut endpoints = Vec::new();
        let mut endpoint_guids = Vec::new();
        for def in defs {
            let rq = participant
                .create_topic(
                    format!("rq{}Request", def.name),
                    def.request_type.clone(),
                    &qos,
                    TopicKind::NoKey,
                )
                .map_err(create(format!("{}: request topic", def.name)))?;
            let rr = participant
                .create_topic(
                    format!("rr{}Reply", def.name),
                    def.response_type.clone(),
                    &qos,
                    TopicKind::NoKey,
                )
                .map_err(create(format!("{}: reply topic", def.name)))?;
            let reader = subscriber
                .create_simple_datareader_no_key::<RawSample, RawAdapter>(&rq, Some(qos.clone()))
                .map_err(create(format!("{}: request reader", def.name)))?;
            let writer = publisher
                .create_datawriter_no_key::<RawBody, RawAdapter>(&rr, Some(qos.clone()))
                .map_err(create(format!("{}: reply writer", def.name)))?;
            endpoint_guids.push((reader.guid(), writer.guid()));
            endpoints.push(Endpoint {
                def,
                reader,
                writer,
                matched_readers: BTreeSet::new(),
            });
        }
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(ServiceStats::default());
        let (stop2, stats2) = (stop.clone(), stats.clone());
        let thread = std::thread::Builder::new()
            .name("ros-services".into())
            .spawn(move || serve(endpoints, &stop2, &stats2))
            .map_err(ServiceError::Thread)?;
        Ok(Self {
            stop,
            thread: Some(thread),
            stats,
            endpoint_guids,
        })
    }

    pub fn stats(&self) -> &ServiceStats {
        &self.stats
    }

    /// The (request reader, reply writer) GUIDs of every service, in the order served.
    pub fn endpoint_guids(&self) -> &[(GUID, GUID)] {
        &self.endpoint_guids
    }
}

impl Drop for ServiceServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn serve(mut endpoints: Vec<Endpoint>, stop: &AtomicBool, stats: &ServiceStats) {
    use rustdds::mio1::{Events, Interest, Poll, Token};
    let mut poll = match Poll::new() {
        Ok(p) => Some(p),
        Err(e) => {
            log::warn!("services: no poller ({e}); polling every {MATCH_POLL:?} instead");
            None
        }
    };
    if let Some(p) = poll.as_mut() {
        for (i, ep) in endpoints.iter_mut().enumerate() {
            if let Err(e) = p
                .registry()
                .register(&mut ep.reader, Token(i), Interest::READABLE)
            {
                log::warn!(
                    "{}: cannot register the request reader with the poller: {e}",
                    ep.def.name
                );
                poll = None;
                break;
            }
        }
    }
    let mut events = Events::with_capacity(16);
    let mut pending: VecDeque<Pending> = VecDeque::new();
    while !stop.load(Ordering::Relaxed) {
        let wait = if pending.is_empty() {
            IDLE_WAIT
        } else {
            MATCH_POLL
        };
        match poll.as_mut() {
            Some(p) => {
                if let Err(e) = p.poll(&mut events, Some(wait)) {
                    if e.kind() != std::io::ErrorKind::Interrupted {
                        log::warn!("services: poll failed: {e}");
                        std::thread::sleep(MATCH_POLL);
                    }
                }
            }
            None => std::thread::sleep(MATCH_POLL),
        }
        for ep in endpoints.iter_mut() {
            while let Some(status) = ep.writer.try_recv_status() {
                if let DataWriterStatus::PublicationMatched {
                    current, reader, ..
                } = status
                {
                    if current.count_change() > 0 {
                        ep.matched_readers.insert(reader);
                    } else if current.count_change() < 0 {
                        ep.matched_readers.remove(&reader);
                    }
                }
            }
        }
        for (i, ep) in endpoints.iter().enumerate() {
            ep.reader.drain_read_notifications();
            loop {
                let sample = match ep.reader.try_take_one() {
                    Ok(Some(s)) => s,
                    Ok(None) => break,
                    Err(e) => {
                        log::warn!("{}: cannot read request: {e}", ep.def.name);
                        break;
                    }
                };
                let writer_guid = sample.writer_guid();
                let dds_seq = i64::from(sample.sequence_number);
                let related = sample.related_sample_identity();
                let raw = sample.into_value();
                match answer(&ep.def, &raw, related, writer_guid, dds_seq) {
                    Ok((style, body, related)) => {
                        match style {
                            RequestStyle::FastDds => {
                                stats.fast_dds_requests.fetch_add(1, Ordering::Relaxed)
                            }
                            RequestStyle::Cyclone => {
                                stats.cyclone_requests.fetch_add(1, Ordering::Relaxed)
                            }
                        };
                        pending.push_back(Pending {
                            endpoint: i,
                            body,
                            related,
                            client: writer_guid,
                            deadline: Instant::now() + REPLY_MATCH_WAIT,
                        });
                    }
                    Err(e) => {
                        stats.undecodable_requests.fetch_add(1, Ordering::Relaxed);
                        log::warn!(
                            "{}: request from {writer_guid:?} not answered: {e}",
                            ep.def.name
                        );
                    }
                }
            }
        }
        let now = Instant::now();
        pending.retain(|p| {
            let ep = &endpoints[p.endpoint];
            let matched = ep.matched_readers.iter().any(|r| r.prefix == p.client.prefix);
            if !matched && now < p.deadline {
                return true; // keep waiting
            }
            if matched {
                stats.replies_sent_matched.fetch_add(1, Ordering::Relaxed);
            } else {
                stats.replies_sent_unmatched.fetch_add(1, Ordering::Relaxed);
                log::warn!("{}: client's reply reader not matched after {REPLY_MATCH_WAIT:?}; replying anyway", ep.def.name);
            }
            let mut opts = WriteOptionsBuilder::new().source_timestamp(Timestamp::now());
            if let Some(r) = p.related {
                opts = opts.related_sample_identity(r);
            }
            if let Err(e) = ep.writer.write_with_options(RawBody(p.body.clone()), opts.build()) {
                log::warn!("{}: cannot send reply: {e}", ep.def.name);
            }
            false
        });
    }
}

const CYCLONE_HEADER_LEN: usize = 16;

fn header_seq(body: &[u8], le: bool) -> Option<i64> {
    let b: [u8; 8] = body.get(8..16)?.try_into().ok()?;
    Some(if le {
        i64::from_le_bytes(b)
    } else {
        i64::from_be_bytes(b)
    })
}

/// Decides the style, runs the handler and builds the reply body and correlation.
fn answer(
    def: &ServiceDef,
    raw: &RawSample,
    related: Option<SampleIdentity>,
    writer: GUID,
    dds_seq: i64,
) -> Result<(RequestStyle, Vec<u8>, Option<SampleIdentity>), ServiceError> {
    let fast = |body: Vec<u8>| {
        // Fast DDS sends SEQUENCENUMBER_UNKNOWN in related_sample_identity: use the sample's own.
        let rsi = match related {
            Some(r) if r.sequence_number != SequenceNumber::UNKNOWN => r,
            Some(r) => SampleIdentity {
                writer_guid: r.writer_guid,
                sequence_number: SequenceNumber::new(dds_seq),
            },
            None => SampleIdentity {
                writer_guid: writer,
                sequence_number: SequenceNumber::new(dds_seq),
            },
        };
        (RequestStyle::FastDds, body, Some(rsi))
    };
    let cyclone = || -> Result<(RequestStyle, Vec<u8>, Option<SampleIdentity>), ServiceError> {
        let header: [u8; CYCLONE_HEADER_LEN] = raw
            .body
            .get(..CYCLONE_HEADER_LEN)
            .and_then(|h| h.try_into().ok())
            .ok_or(ServiceError::ShortHeader(raw.body.len()))?;
        let response = (def.handler)(&raw.body[CYCLONE_HEADER_LEN..], raw.little_endian)?;
        let mut body = header.to_vec();
        if !raw.little_endian {
            // our replies are little-endian: re-encode the echoed header fields
            let (mut client, mut seq) = ([0u8; 8], [0u8; 8]);
            client.copy_from_slice(&header[..8]);
            seq.copy_from_slice(&header[8..]);
            let (client, seq) = (u64::from_be_bytes(client), i64::from_be_bytes(seq));
            body = [client.to_le_bytes(), seq.to_le_bytes()].concat();
        }
        body.extend_from_slice(&response);
        Ok((RequestStyle::Cyclone, body, None))
    };
    if related.is_some() {
        return (def.handler)(&raw.body, raw.little_endian).map(fast);
    }
    if header_seq(&raw.body, raw.little_endian) == Some(dds_seq) {
        return cyclone();
    }
    match (def.handler)(&raw.body, raw.little_endian) {
        Ok(body) => Ok(fast(body)),
        Err(plain) => cyclone().map_err(|cyclone| ServiceError::NeitherLayout {
            plain: Box::new(plain),
            cyclone: Box::new(cyclone),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbact_msgs::rcl_interfaces::{
        GetParametersRequest, GetParametersResponse, ParameterValue,
    };

    fn def() -> ServiceDef {
        ServiceDef::new("/n/get_parameters", |r: &GetParametersRequest| {
            GetParametersResponse {
                values: r
                    .names
                    .iter()
                    .map(|n| ParameterValue {
                        type_: 4,
                        string_value: n.to_uppercase(),
                        ..Default::default()
                    })
                    .collect(),
            }
        })
    }

    fn guid() -> GUID {
        GUID::from_bytes([7; 16])
    }

    #[test]
    fn cyclone_header_is_echoed_before_the_response() {
        let req = cdr::to_body(&GetParametersRequest {
            names: vec!["kp".into()],
        })
        .unwrap();
        let mut body = 0xABCDu64.to_le_bytes().to_vec();
        body.extend_from_slice(&5i64.to_le_bytes());
        body.extend_from_slice(&req);
        let (style, reply, rsi) = answer(
            &def(),
            &RawSample {
                body: body.clone(),
                little_endian: true,
            },
            None,
            guid(),
            5,
        )
        .unwrap();
        assert_eq!(style, RequestStyle::Cyclone);
        assert!(rsi.is_none());
        assert_eq!(&reply[..16], &body[..16]);
        let (resp, _) = cdr::from_body::<GetParametersResponse>(&reply[16..], true).unwrap();
        assert_eq!(resp.values[0].string_value, "KP");
    }

    #[test]
    fn fast_dds_requests_get_related_sample_identity() {
        let req = cdr::to_body(&GetParametersRequest {
            names: vec!["kp".into()],
        })
        .unwrap();
        let reader = GUID::from_bytes([9; 16]);
        let unknown = SampleIdentity {
            writer_guid: reader,
            sequence_number: SequenceNumber::UNKNOWN,
        };
        let (style, reply, rsi) = answer(
            &def(),
            &RawSample {
                body: req.clone(),
                little_endian: true,
            },
            Some(unknown),
            guid(),
            3,
        )
        .unwrap();
        assert_eq!(style, RequestStyle::FastDds);
        assert_eq!(
            rsi,
            Some(SampleIdentity {
                writer_guid: reader,
                sequence_number: SequenceNumber::new(3)
            })
        );
        let (resp, _) = cdr::from_body::<GetParametersResponse>(&reply, true).unwrap();
        assert_eq!(resp.values.len(), 1);
        // ros2-client clients send no related_sample_identity: the sample's own identity is used
        let (style, _, rsi) = answer(
            &def(),
            &RawSample {
                body: req,
                little_endian: true,
            },
            None,
            guid(),
            3,
        )
        .unwrap();
        assert_eq!(style, RequestStyle::FastDds);
        assert_eq!(
            rsi,
            Some(SampleIdentity {
                writer_guid: guid(),
                sequence_number: SequenceNumber::new(3)
            })
        );
    }

    #[test]
    fn garbage_is_refused_with_both_reasons() {
        let e = answer(
            &def(),
            &RawSample {
                body: vec![0xff; 7],
                little_endian: true,
            },
            None,
            guid(),
            1,
        )
        .unwrap_err();
        assert!(e.to_string().contains("neither layout decodes"), "{e}");
    }
}
