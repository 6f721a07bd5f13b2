//! `limbact-sim ethercat`: the emulated EtherCAT segment of the reference rig on a raw socket
//! (libs/ethercat_sim). Commands on stdin inject faults (`drop N`, `drop-every N`, `silent`,
//! `answer`, `leave-op SLOT`, `corrupt-wkc N`, `reset`, `status`, `quit`); events go to stdout.

use limbact_ethercat_layout::BusLayout;
use limbact_ethercat_sim::{segment::Faults, Control, EmulatorConfig};
use limbact_hydraulics::{LoadCondition, Mechanics, PlantParams};
use std::io::BufRead;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct EthercatArgs {
    /// network interface to answer on (a veth end inside a network namespace for a dry run)
    #[arg(long)]
    interface: String,
    /// ROS 2 parameter files: the `bus` group of the joint_driver section and the plant_sim section
    /// (later files win); default params/joint_driver.yaml and params/plant_sim.yaml
    #[arg(long = "params")]
    params: Vec<PathBuf>,
    /// mechanics of the plant behind the terminals (default: the parameter file's)
    #[arg(long)]
    mechanics: Option<Mechanics>,
    /// load condition (default: the parameter file's)
    #[arg(long)]
    load: Option<LoadCondition>,
    /// drop every Nth frame from the start
    #[arg(long, default_value_t = 0)]
    drop_every: u64,
    /// plant period on the emulator's clock, s
    #[arg(long, default_value_t = 1.0e-3)]
    period_s: f64,
}

fn repo_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../params")
        .join(name)
}

pub fn run(args: EthercatArgs) -> Result<(), String> {
    let paths = if args.params.is_empty() {
        vec![repo_file("joint_driver.yaml"), repo_file("plant_sim.yaml")]
    } else {
        args.params.clone()
    };
    let files = paths
        .iter()
        .map(limbact_params::ParamsFile::load)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    let bus_file = files
        .iter()
        .rev()
        .find(|f| f.applies_to("/joint_driver") && f.for_node("/joint_driver").contains_key("bus"))
        .ok_or("no parameter file has a bus group for node joint_driver")?;
    let bus = BusLayout::from_params_file(bus_file, "/joint_driver")?;
    let mut plant = PlantParams::default();
    for f in files.iter().filter(|f| f.applies_to("/plant_sim")) {
        plant = f
            .deserialize_node("/plant_sim")
            .map_err(|e| e.to_string())?;
    }
    if let Some(m) = args.mechanics {
        plant.mechanics = m;
    }
    if let Some(l) = args.load {
        plant.load = l;
    }
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if line.trim().is_empty() {
                continue;
            }
            match Control::parse(&line) {
                Ok(c) => {
                    if tx.send(c).is_err() {
                        break;
                    }
                }
                Err(e) => eprintln!("limbact-sim ethercat: {e}"),
            }
        }
    });
    let cfg = EmulatorConfig {
        interface: args.interface,
        bus,
        plant,
        period_s: args.period_s,
        faults: Faults {
            drop_every: args.drop_every,
            ..Faults::default()
        },
    };
    let mut out = std::io::stdout();
    limbact_ethercat_sim::run(cfg, rx, &mut LineFlush(&mut out)).map_err(|e| e.to_string())
}

/// Flushes after every line so a test reading the pipe sees events when they happen.
struct LineFlush<'a>(&'a mut std::io::Stdout);

impl std::io::Write for LineFlush<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.0.write(buf)?;
        if buf.contains(&b'\n') {
            self.0.flush()?;
        }
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}
