//! Two DDS participants on loopback: a node built on the glue crate and clients calling its
//! parameter services, Fast-DDS style (a ros2-client client) and rmw_cyclonedds style (raw
//! requests with the 16-byte header), plus `/parameter_events`.

mod common;

use limbact_msgs::rcl_interfaces::*;
use limbact_msgs::{cdr, RosMessage};
use limbact_ros::args::RosArgs;
use limbact_ros::qos::TopicQos;
use limbact_ros::services::service_qos;
use limbact_ros::spec::{ParamSpec, ParamSpecSet, RuleError};
use limbact_ros::wire::{RawAdapter, RawBody, RawSample};
use limbact_ros::RosNode;
use ros2_client::{Context, Name, NodeName, NodeOptions, ServiceMapping, ServiceTypeName};
use rustdds::TopicKind;
use std::time::{Duration, Instant};

fn spec() -> ParamSpecSet {
    ParamSpecSet::new()
        .param(
            ParamSpec::double("gain", 0.5)
                .unit("V/(N·m)")
                .range(0.0, 10.0)
                .live()
                .describe("loop gain"),
        )
        .param(
            ParamSpec::double("u_min_v", -10.0)
                .unit("V")
                .live()
                .describe("lowest valve command"),
        )
        .param(
            ParamSpec::double("u_max_v", 10.0)
                .unit("V")
                .live()
                .describe("highest valve command"),
        )
        .param(
            ParamSpec::integer("rate_hz", 100)
                .read_only()
                .describe("loop rate"),
        )
        .rule("u_min_v < u_max_v", |v| {
            if v.f64("u_min_v")? < v.f64("u_max_v")? {
                Ok(())
            } else {
                Err(RuleError::refused(std::io::Error::other(
                    "u_min_v must be below u_max_v",
                )))
            }
        })
}

fn demo_node(domain: u16, extra_args: &str) -> RosNode {
    let args = format!("--ros-args -r __ns:=/t {extra_args}");
    let (args, _) = RosArgs::parse(args.split_whitespace()).expect("args");
    RosNode::new("demo", "/", spec(), args, common::loopback_env(domain)).expect("node starts")
}

fn double(name: &str, x: f64) -> Parameter {
    Parameter {
        name: name.into(),
        value: ParameterValue {
            type_: parameter_type::DOUBLE,
            double_value: x,
            ..Default::default()
        },
    }
}

/// Calls a ros2-client (Fast-DDS style) client until answered or `timeout` passes; resends every
/// 500 ms, because a request sent before the client matched the server is lost (volatile).
fn call_fast<Req: RosMessage, Resp: RosMessage>(
    client: &ros2_client::Client<Req, Resp>,
    req: Req,
    timeout: Duration,
) -> Resp {
    let start = Instant::now();
    while start.elapsed() < timeout {
        let id = client.send_request(req.clone()).expect("send");
        let sent = Instant::now();
        while sent.elapsed() < Duration::from_millis(500) {
            match client.receive_response() {
                Ok(Some((rid, resp))) if rid == id => return resp,
                Ok(_) => std::thread::sleep(Duration::from_millis(2)),
                Err(e) => panic!("bad response: {e:?}"),
            }
        }
    }
    panic!("no answer from {} within {timeout:?}", Req::ROS_TYPE);
}

#[test]
fn fast_dds_style_client_lists_gets_sets_and_is_refused_with_reason() {
    if !common::isolate("fast_dds_style_client_lists_gets_sets_and_is_refused_with_reason") {
        return;
    }
    let node = demo_node(41, "-p gain:=1.5");
    let ctx = Context::from_domain_participant(
        common::loopback_env(41)
            .build_participant()
            .expect("participant"),
    )
    .expect("context");
    let mut client_node = ctx
        .new_node(
            NodeName::new("/", "client").expect("name"),
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .expect("node");
    let qos = TopicQos::StatePublisher.profile();
    macro_rules! client {
        ($req:ty, $resp:ty, $srv:literal, $ty:literal) => {
            client_node
                .create_client::<$req, $resp>(
                    ServiceMapping::Enhanced,
                    &Name::new("/t/demo", $srv).expect("name"),
                    &ServiceTypeName::new("rcl_interfaces", $ty),
                    qos.clone(),
                    qos.clone(),
                )
                .expect("client")
        };
    }
    let list = client!(
        ListParametersRequest,
        ListParametersResponse,
        "list_parameters",
        "ListParameters"
    );
    let get = client!(
        GetParametersRequest,
        GetParametersResponse,
        "get_parameters",
        "GetParameters"
    );
    let set = client!(
        SetParametersRequest,
        SetParametersResponse,
        "set_parameters",
        "SetParameters"
    );
    let describe = client!(
        DescribeParametersRequest,
        DescribeParametersResponse,
        "describe_parameters",
        "DescribeParameters"
    );
    let t = Duration::from_secs(15);

    let names = call_fast(&list, ListParametersRequest::default(), t)
        .result
        .names;
    assert!(
        names.contains(&"gain".to_string()) && names.contains(&"use_sim_time".to_string()),
        "{names:?}"
    );
    let v = call_fast(
        &get,
        GetParametersRequest {
            names: vec!["gain".into()],
        },
        t,
    );
    assert_eq!(v.values[0].double_value, 1.5, "-p took effect");

    let ok = call_fast(
        &set,
        SetParametersRequest {
            parameters: vec![double("gain", 2.5)],
        },
        t,
    );
    assert!(ok.results[0].successful, "{ok:?}");
    assert_eq!(node.params().f64("gain").unwrap(), 2.5);

    let refused = call_fast(
        &set,
        SetParametersRequest {
            parameters: vec![double("gain", 50.0)],
        },
        t,
    );
    assert!(!refused.results[0].successful);
    assert_eq!(
        refused.results[0].reason,
        "parameter 'gain' 50.0 is outside [0.0, 10.0] V/(N·m)"
    );
    assert_eq!(
        node.params().f64("gain").unwrap(),
        2.5,
        "refused set changed nothing"
    );

    let d = call_fast(
        &describe,
        DescribeParametersRequest {
            names: vec!["gain".into(), "rate_hz".into()],
        },
        t,
    );
    assert_eq!(d.descriptors[0].description, "loop gain [V/(N·m)]");
    assert_eq!(d.descriptors[0].floating_point_range[0].to_value, 10.0);
    assert!(d.descriptors[1].read_only);
    assert!(
        node.service_stats()
            .fast_dds_requests
            .load(std::sync::atomic::Ordering::Relaxed)
            >= 5
    );
}

/// A raw rmw_cyclonedds-style client: request writer + reply reader on the service topics.
struct CycloneClient {
    writer: rustdds::no_key::DataWriter<RawBody, RawAdapter>,
    reader: rustdds::no_key::SimpleDataReader<RawSample, RawAdapter>,
    client_id: u64,
    seq: i64,
    matched: bool,
}

impl CycloneClient {
    fn new<Req: RosMessage, Resp: RosMessage>(
        dp: &rustdds::DomainParticipant,
        service: &str,
        client_id: u64,
    ) -> Self {
        let qos = service_qos();
        let rq = dp
            .create_topic(
                format!("rq{service}Request"),
                Req::dds_type_name(),
                &qos,
                TopicKind::NoKey,
            )
            .expect("topic");
        let rr = dp
            .create_topic(
                format!("rr{service}Reply"),
                Resp::dds_type_name(),
                &qos,
                TopicKind::NoKey,
            )
            .expect("topic");
        let writer = dp
            .create_publisher(&qos)
            .expect("pub")
            .create_datawriter_no_key::<RawBody, RawAdapter>(&rq, None)
            .expect("writer");
        let reader = dp
            .create_subscriber(&qos)
            .expect("sub")
            .create_simple_datareader_no_key::<RawSample, RawAdapter>(&rr, None)
            .expect("reader");
        Self {
            writer,
            reader,
            client_id,
            seq: 0,
            matched: false,
        }
    }

    /// Waits for the server's request reader to match (as rmw's service_is_available does), sends
    /// one request, and waits for its reply. `None` if no reply came within `timeout`.
    fn call<Req: RosMessage, Resp: RosMessage>(
        &mut self,
        req: &Req,
        timeout: Duration,
    ) -> Option<Resp> {
        use rustdds::StatusEvented;
        let start = Instant::now();
        while !self.matched && start.elapsed() < timeout {
            while let Some(s) = self.writer.try_recv_status() {
                if let rustdds::DataWriterStatus::PublicationMatched { .. } = s {
                    self.matched = true;
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        assert!(self.matched, "service request reader never matched");
        self.seq += 1;
        let mut body = self.client_id.to_le_bytes().to_vec();
        body.extend_from_slice(&self.seq.to_le_bytes());
        body.extend_from_slice(&cdr::to_body(req).expect("encode"));
        self.writer.write(RawBody(body), None).expect("write");
        while start.elapsed() < timeout {
            self.reader.drain_read_notifications();
            if let Ok(Some(s)) = self.reader.try_take_one() {
                let raw = s.into_value();
                let id = u64::from_le_bytes(raw.body[..8].try_into().expect("8"));
                let seq = i64::from_le_bytes(raw.body[8..16].try_into().expect("8"));
                if id == self.client_id && seq == self.seq {
                    return Some(
                        cdr::from_body::<Resp>(&raw.body[16..], raw.little_endian)
                            .expect("decode reply")
                            .0,
                    );
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }
}

#[test]
fn cyclone_style_requests_are_answered_with_the_header_echoed_even_by_fresh_clients() {
    if !common::isolate(
        "cyclone_style_requests_are_answered_with_the_header_echoed_even_by_fresh_clients",
    ) {
        return;
    }
    let node = demo_node(42, "");
    let dp = common::loopback_env(42)
        .build_participant()
        .expect("participant");
    let t = Duration::from_secs(10);
    let mut set = CycloneClient::new::<SetParametersRequest, SetParametersResponse>(
        &dp,
        "/t/demo/set_parameters",
        0x1234_5678_9abc_def0,
    );
    let ok: SetParametersResponse = set
        .call(
            &SetParametersRequest {
                parameters: vec![double("u_max_v", 5.0)],
            },
            t,
        )
        .expect("answered");
    assert!(ok.results[0].successful);
    let refused: SetParametersResponse = set
        .call(
            &SetParametersRequest {
                parameters: vec![double("u_min_v", 6.0)],
            },
            t,
        )
        .expect("answered");
    assert!(!refused.results[0].successful);
    assert!(
        refused.results[0]
            .reason
            .contains("u_min_v must be below u_max_v"),
        "{refused:?}"
    );
    assert_eq!(node.params().f64("u_min_v").unwrap(), -10.0);

    // fresh clients, each calling once right after discovery: every one must be answered
    let mut answered = 0;
    let fresh = 20;
    for i in 0..fresh {
        let mut get = CycloneClient::new::<GetParametersRequest, GetParametersResponse>(
            &dp,
            "/t/demo/get_parameters",
            1000 + i,
        );
        let r: Option<GetParametersResponse> = get.call(
            &GetParametersRequest {
                names: vec!["u_max_v".into()],
            },
            Duration::from_secs(5),
        );
        if let Some(r) = r {
            assert_eq!(r.values[0].double_value, 5.0);
            answered += 1;
        }
    }
    assert_eq!(answered, fresh, "every fresh client gets its answer");
    let stats = node.service_stats();
    assert_eq!(
        stats
            .fast_dds_requests
            .load(std::sync::atomic::Ordering::Relaxed),
        0,
        "all detected as Cyclone style"
    );
    assert_eq!(
        stats
            .cyclone_requests
            .load(std::sync::atomic::Ordering::Relaxed),
        2 + fresh
    );
    assert_eq!(
        stats
            .replies_sent_unmatched
            .load(std::sync::atomic::Ordering::Relaxed),
        0,
        "every reply waited for its client's reader"
    );
}

#[test]
fn parameter_events_are_published_on_every_accepted_change() {
    if !common::isolate("parameter_events_are_published_on_every_accepted_change") {
        return;
    }
    let node = demo_node(43, "");
    let ctx = Context::from_domain_participant(
        common::loopback_env(43)
            .build_participant()
            .expect("participant"),
    )
    .expect("context");
    let mut listener = ctx
        .new_node(
            NodeName::new("/", "listener").expect("name"),
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .expect("node");
    let topic = ctx
        .create_topic(
            "rt/parameter_events".into(),
            ros2_client::MessageTypeName::new("rcl_interfaces", "ParameterEvent"),
            &TopicQos::ParameterEvents.profile(),
        )
        .expect("topic");
    let sub = listener
        .create_subscription::<ParameterEvent>(&topic, Some(TopicQos::ParameterEvents.profile()))
        .expect("sub");
    let start = Instant::now();
    let mut seen = None;
    let mut value = 1.0;
    while seen.is_none() && start.elapsed() < Duration::from_secs(10) {
        // keep changing until the subscription has matched and one event arrives
        value += 0.25;
        node.params()
            .set(
                &[(
                    "gain".to_string(),
                    limbact_ros::spec::ParamValue::Double(value),
                )],
                limbact_ros::spec::ValueSource::Service,
            )
            .expect("set");
        std::thread::sleep(Duration::from_millis(50));
        while let Ok(Some((e, _))) = sub.take() {
            if !e.changed_parameters.is_empty() {
                seen = Some(e);
            }
        }
    }
    let e = seen.expect("a parameter event");
    assert_eq!(e.node, "/t/demo");
    assert_eq!(e.changed_parameters[0].name, "gain");
    assert_eq!(e.changed_parameters[0].value.type_, parameter_type::DOUBLE);
}
