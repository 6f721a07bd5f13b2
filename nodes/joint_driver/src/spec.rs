//! The driver's parameters: its own, the `safety.*` group of the `ActuatorGuard` and the read-only
//! `bus.*` layout, which is read from the `--params-file` before the node starts (its names depend
//! on the rig).

use crate::error::OrMsg;
use anyhow::{anyhow, Context as _};
use limbact_ethercat_layout::BusLayout;
use limbact_hydraulics::Mechanics;
use limbact_node::spec::FieldMeta;
use limbact_node::TimeMode;
use limbact_param_doc::ParamChoice;
use limbact_params::ParamValue;
use limbact_ros::spec::{ParamSpec, ParamSpecSet, RuleError};
use limbact_safety::GuardParams;

/// The `bus.*` parameters of the file, declared read-only as they are.
pub type BusValues = Vec<(String, ParamValue)>;

/// The `--params-file` arguments and the namespace, read before the node starts: the `bus` group's
/// names depend on the rig, so they are declared from the file (read-only). `None` when no file
/// has a bus group and the node only prints its parameters (`--print-params`).
pub fn bus_from_args(args: &[String]) -> anyhow::Result<Option<(BusLayout, BusValues)>> {
    let mut files = Vec::new();
    let mut ns = "/".to_string();
    let mut it = args.iter();
    let print_only = args.iter().any(|a| a.starts_with("--print-params"));
    while let Some(a) = it.next() {
        if a == "--params-file" {
            let p = it.next().context("--params-file needs a file")?;
            files.push(limbact_params::ParamsFile::load(p).or_msg()?);
        } else if let Some(n) = a.strip_prefix("__ns:=") {
            ns = n.to_string();
        }
    }
    let fq = format!("{}/joint_driver", ns.trim_end_matches('/'));
    let Some(file) = files
        .iter()
        .rev()
        .find(|f| f.for_node(&fq).contains_key("bus"))
    else {
        if print_only {
            return Ok(None);
        }
        return Err(anyhow!(
            "no --params-file has a bus group for {fq} (see params/joint_driver.yaml)"
        ));
    };
    let layout = BusLayout::from_params_file(file, &fq).or_msg()?;
    let typed = file.typed_for_node(&fq).or_msg()?;
    let bus_values = typed
        .into_iter()
        .filter(|(k, _)| k.starts_with("bus."))
        .collect();
    Ok(Some((layout, bus_values)))
}

pub fn spec(bus_values: &[(String, ParamValue)]) -> anyhow::Result<ParamSpecSet> {
    // the spellings come from the enums (their ParamDoc/serde names), not typed here again
    let realtime = TimeMode::Realtime.serde_name();
    let mechanics = Mechanics::choices();
    let mechanics: Vec<&str> = mechanics.iter().map(String::as_str).collect();
    let mut set = ParamSpecSet::new()
        .param(ParamSpec::string("interface", "eth0").read_only().describe("network interface of the EtherCAT segment (raw socket: CAP_NET_RAW)"))
        .param(ParamSpec::string("time_mode", realtime.clone()).choices(&[realtime.as_str()]).read_only().describe("realtime only: the driver runs on the wall clock (the parameter exists so that a launch file passing time_mode works unchanged)"))
        .param(limbact_node::realtime::thread_priority_spec())
        .param(ParamSpec::double("period_s", 1.0e-3).unit("s").range(2.5e-4, 0.01).read_only().describe("process-data cycle"))
        .param(ParamSpec::double("frame_deadline_s", 0.9e-3).unit("s").range(1e-4, 1.0).read_only().describe("a process-data frame not back within this is a lost frame: bus fault; below period_s, the very next frame carries 0 V and enable off (Stop 0 within 2 cycles, docs/decisions/0009)"))
        .param(ParamSpec::double("frame_timeout_s", 0.1).unit("s").range(1e-3, 5.0).read_only().describe("how long a frame of the scan and configure is waited for before it is sent again (a lost cyclic frame is judged by frame_deadline_s)"))
        .param(ParamSpec::integer("frame_resends", 3).int_range(0, 100).read_only().describe("how many times a frame of the scan and configure is sent again before that scan fails"))
        .param(ParamSpec::integer("scan_attempts", 4).int_range(1, 100).read_only().describe("whole scans (INIT → OP) tried at configure and ~/reset before the bus is refused (a frame lost beyond its resends, a state change late)"))
        .param(ParamSpec::double("configure_timeout_s", 8.0).unit("s").range(0.1, 60.0).read_only().describe("all scan attempts of one configure or ~/reset end within this; leaving OP gets a quarter of it"))
        .param(ParamSpec::double("velocity_filter_hz", 250.0).unit("Hz").range(0.0, 5000.0).read_only().describe("velocities: backward difference of the encoder angles, then a first-order low-pass at this cutoff (0 = none)"))
        .param(ParamSpec::string("joint_prefix", "elbow_").read_only().describe("joint names in joint_states are <prefix>actuator and <prefix>load"))
        .param(ParamSpec::string("mechanics", Mechanics::Seha.serde_name()).choices(&mechanics).read_only().describe("seha: load torque k·(q_act − q_load); rigid: load torque = V_r·(p_A − p_B)"))
        .param(ParamSpec::double("actuator.displacement_m3_per_rad", 1.0e-5).unit("m³/rad").range(1e-9, 1e-2).read_only().describe("V_r, for the actuator torque V_r·(p_A − p_B) (eq. 11)"))
        .param(ParamSpec::double("spring.stiffness_nm_per_rad", 250.0).unit("N·m/rad").range(0.0, 1e6).read_only().describe("k of the SEHA spring (eq. 14)"))
        .param(ParamSpec::bool("autostart", true).read_only().describe("configure and activate at start and re-arm on ~/reset; false: wait for `ros2 lifecycle set … configure/activate`"))
        .param(limbact_node::description::spec());
    for s in
        limbact_node::spec::group_specs("safety", &GuardParams::default(), &FieldMeta::default())
            .or_msg()?
    {
        set = set.param(s);
    }
    for (name, value) in bus_values {
        set = set.param(
            ParamSpec::new(name.clone(), value.clone())
                .read_only()
                .describe("bus layout (docs/decisions/0009)"),
        );
    }
    // a process-data frame is abandoned at its deadline, before ethercrab would send it again
    let set = set.rule_less_than("frame_deadline_s", "frame_timeout_s");
    Ok(set.rule("safety limits consistent", |v| {
        v.deserialize_group::<GuardParams>("safety")?
            .validate()
            .map_err(RuleError::refused)
    }))
}
