//! The reference rig behind the emulated terminals: the hydraulic plant (`limbact_hydraulics`, the
//! same sensor model as `plant_sim`) reads the valve command and enable from the output terminals'
//! applied outputs and writes its measurements into the input terminals, once per plant period of
//! the emulator's clock.

use crate::segment::Segment;
use crate::EmulatorError;
use limbact_ethercat_layout::{joint, BusLayout, Entry};
use limbact_hydraulics::{Plant, PlantParams};

#[derive(Debug, Clone)]
struct Binding {
    slot: usize,
    entry: Entry,
}

/// What the valve sees and what the plant does, for logs and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RigSample {
    /// the command written by the MainDevice (V), before the enable
    pub commanded_v: f64,
    pub enabled: bool,
    /// what reaches the valve: the command if enabled, else 0 V
    pub valve_v: f64,
    pub q_load_rad: f64,
    pub torque_act_nm: f64,
}

pub struct Rig {
    pub plant: Plant,
    pub period_s: f64,
    valve: Binding,
    enable: Binding,
    inputs: Vec<(Binding, Source)>,
    pub last: RigSample,
}

#[derive(Debug, Clone, Copy)]
enum Source {
    ChamberA,
    ChamberB,
    Supply,
    Spool,
    QAct,
    QLoad,
}

fn bind(bus: &BusLayout, name: &str, output: bool) -> Option<Binding> {
    let found = if output {
        bus.find_output(name)
    } else {
        bus.find_input(name)
    };
    found.map(|(slot, e)| Binding {
        slot,
        entry: e.clone(),
    })
}

impl Rig {
    pub fn new(bus: &BusLayout, params: PlantParams, period_s: f64) -> Result<Self, EmulatorError> {
        bus.require(joint::OUTPUTS, joint::INPUTS)?;
        let plant = Plant::new(params)?;
        let valve = bind(bus, joint::VALVE_COMMAND_V, true)
            .ok_or(EmulatorError::MissingSignal(joint::VALVE_COMMAND_V))?;
        let enable = bind(bus, joint::VALVE_ENABLE, true)
            .ok_or(EmulatorError::MissingSignal(joint::VALVE_ENABLE))?;
        let mut inputs = Vec::new();
        for (name, src) in [
            (joint::CHAMBER_A_PA, Source::ChamberA),
            (joint::CHAMBER_B_PA, Source::ChamberB),
            (joint::SUPPLY_PA, Source::Supply),
            (joint::SPOOL_M, Source::Spool),
            (joint::Q_ACT_RAD, Source::QAct),
            (joint::Q_LOAD_RAD, Source::QLoad),
        ] {
            if let Some(b) = bind(bus, name, false) {
                inputs.push((b, src));
            }
        }
        Ok(Self {
            plant,
            period_s,
            valve,
            enable,
            inputs,
            last: RigSample::default(),
        })
    }

    fn output_value(seg: &Segment, b: &Binding) -> f64 {
        let image = seg.escs[b.slot].applied_outputs();
        let raw = b.entry.read_raw(&image).unwrap_or(0);
        let s = b
            .entry
            .signal
            .as_ref()
            .map(|s| s.si_from_output_raw(b.entry.data_type, raw));
        s.unwrap_or(0.0)
    }

    /// The valve command the outputs carry now (V) and the enable.
    pub fn outputs(&self, seg: &Segment) -> (f64, bool) {
        let u = Self::output_value(seg, &self.valve);
        let en = Self::output_value(seg, &self.enable) != 0.0;
        (u, en)
    }

    /// Writes the current measurement into the input terminals (called at start and each period).
    pub fn publish_inputs(&mut self, seg: &mut Segment) {
        let m = self.plant.measure();
        let truth = self.plant.outputs();
        let mut images: Vec<Vec<u8>> = seg
            .escs
            .iter()
            .map(|e| vec![0u8; e.slot.inputs.bytes()])
            .collect();
        for (b, src) in &self.inputs {
            let si = match src {
                Source::ChamberA => m.chamber_pressure_a_pa,
                Source::ChamberB => m.chamber_pressure_b_pa,
                Source::Supply => m.supply_pressure_pa,
                Source::Spool => truth.spool_position_m,
                Source::QAct => m.q_act_rad,
                Source::QLoad => m.q_load_rad,
            };
            if let Some(s) = &b.entry.signal {
                let raw = s.raw_for_input(b.entry.data_type, si);
                b.entry.write_raw(&mut images[b.slot], raw);
            }
        }
        for (esc, image) in seg.escs.iter_mut().zip(images) {
            if !image.is_empty() {
                esc.set_inputs(&image);
            }
        }
    }

    /// One plant period with the outputs as they are now, then new inputs.
    pub fn step(&mut self, seg: &mut Segment) -> Result<(), EmulatorError> {
        let (u, en) = self.outputs(seg);
        let valve_v = if en && u.is_finite() { u } else { 0.0 };
        self.plant.advance(valve_v, self.period_s)?;
        let truth = self.plant.outputs();
        self.last = RigSample {
            commanded_v: u,
            enabled: en,
            valve_v,
            q_load_rad: truth.q_load_rad,
            torque_act_nm: truth.torque_act_nm,
        };
        self.publish_inputs(seg);
        Ok(())
    }
}
