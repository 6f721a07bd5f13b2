//! The driver's per-cycle behaviour without DDS or sockets: decode the input images into SI
//! signals, judge the exchange (working counter, lost frame, SubDevice not in OP → latched bus
//! fault), run the valve command through the `ActuatorGuard`, encode the outputs (0 V and enable
//! off whenever the guard or a bus fault says safe).

use crate::bus::{Exchange, ExchangeError};
use limbact_ethercat_layout::{joint, BusLayout, Entry, LayoutError};
use limbact_safety::{ActuatorGuard, GuardInputs, GuardParams};

#[derive(Debug, Clone)]
struct Bound {
    slot: usize,
    entry: Entry,
}

impl Bound {
    fn read(&self, images: &[Vec<u8>]) -> f64 {
        let raw = images
            .get(self.slot)
            .and_then(|i| self.entry.read_raw(i))
            .unwrap_or(0);
        self.entry
            .signal
            .as_ref()
            .map(|s| s.si_from_raw(raw))
            .unwrap_or(f64::NAN)
    }
    fn write(&self, images: &mut [Vec<u8>], si: f64) {
        if let (Some(img), Some(s)) = (images.get_mut(self.slot), self.entry.signal.as_ref()) {
            self.entry
                .write_raw(img, s.raw_from_si(self.entry.data_type, si));
        }
    }
}

/// Where every signal of the joint is on the bus.
#[derive(Debug, Clone)]
pub struct Signals {
    valve: Bound,
    enable: Bound,
    chamber_a: Bound,
    chamber_b: Bound,
    supply: Bound,
    spool: Option<Bound>,
    q_act: Bound,
    q_load: Bound,
}

impl Signals {
    pub fn new(layout: &BusLayout) -> Result<Self, LayoutError> {
        layout.require(joint::OUTPUTS, joint::INPUTS)?;
        let out = |n: &str| {
            let (slot, e) = layout.find_output(n).expect("checked by require");
            Bound {
                slot,
                entry: e.clone(),
            }
        };
        let inp = |n: &str| {
            layout.find_input(n).map(|(slot, e)| Bound {
                slot,
                entry: e.clone(),
            })
        };
        let req = |n: &str| inp(n).expect("checked by require");
        Ok(Self {
            valve: out(joint::VALVE_COMMAND_V),
            enable: out(joint::VALVE_ENABLE),
            chamber_a: req(joint::CHAMBER_A_PA),
            chamber_b: req(joint::CHAMBER_B_PA),
            supply: req(joint::SUPPLY_PA),
            spool: inp(joint::SPOOL_M),
            q_act: req(joint::Q_ACT_RAD),
            q_load: req(joint::Q_LOAD_RAD),
        })
    }
}

/// One period's measurement in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reading {
    pub q_act_rad: f64,
    pub q_load_rad: f64,
    pub qd_act_rad_s: f64,
    pub qd_load_rad_s: f64,
    pub chamber_pressure_a_pa: f64,
    pub chamber_pressure_b_pa: f64,
    pub supply_pressure_pa: f64,
    pub spool_position_m: Option<f64>,
}

/// Why the bus is in its safe state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BusFault {
    #[error("working counter {got}, expected {expected}")]
    WorkingCounter { expected: u16, got: u16 },
    #[error("process-data frame lost: {0}")]
    LostFrame(ExchangeError),
    #[error("SubDevice {slot} left OP ({state})")]
    NotOp { slot: String, state: String },
}

/// Counters for `/diagnostics`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BusCounters {
    pub cycles: u64,
    pub lost_frames: u64,
    pub working_counter_errors: u64,
    pub not_op_cycles: u64,
    pub bus_faults: u64,
}

/// What one cycle decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleOutput {
    pub u_v: f64,
    pub enable: bool,
    pub safe_state: bool,
    /// a new bus fault latched in this cycle
    pub new_bus_fault: bool,
}

pub struct DriverCore {
    pub guard: ActuatorGuard,
    signals: Signals,
    names: Vec<String>,
    expected_wkc: u16,
    /// first-order low-pass of the backward difference (cutoff in Hz; 0 = plain difference)
    velocity_cutoff_hz: f64,
    previous: Option<(u64, f64, f64)>,
    velocity: (f64, f64),
    pub bus_fault: Option<BusFault>,
    pub counters: BusCounters,
    /// actuator torque V_r·(p_A − p_B) needs V_r
    pub displacement_m3_per_rad: f64,
}

impl DriverCore {
    pub fn new(
        layout: &BusLayout,
        guard: GuardParams,
        velocity_cutoff_hz: f64,
        displacement_m3_per_rad: f64,
    ) -> Result<Self, LayoutError> {
        Ok(Self {
            guard: ActuatorGuard::new(guard),
            signals: Signals::new(layout)?,
            names: layout.slots.iter().map(|s| s.name.clone()).collect(),
            expected_wkc: crate::bus::expected_working_counter(layout),
            velocity_cutoff_hz,
            previous: None,
            velocity: (0.0, 0.0),
            bus_fault: None,
            counters: BusCounters::default(),
            displacement_m3_per_rad,
        })
    }

    /// Decodes the input images (velocities: backward difference of the encoder angles over the
    /// time between the two samples, then a first-order low-pass at `velocity_cutoff_hz`).
    pub fn decode(&mut self, inputs: &[Vec<u8>], now_ns: u64) -> Reading {
        let s = &self.signals;
        let q_act = s.q_act.read(inputs);
        let q_load = s.q_load.read(inputs);
        if let Some((t, qa, ql)) = self.previous {
            if now_ns > t {
                let dt = (now_ns - t) as f64 * 1e-9;
                let raw = ((q_act - qa) / dt, (q_load - ql) / dt);
                let a = if self.velocity_cutoff_hz > 0.0 {
                    let tau = 1.0 / (2.0 * std::f64::consts::PI * self.velocity_cutoff_hz);
                    dt / (dt + tau)
                } else {
                    1.0
                };
                self.velocity.0 += a * (raw.0 - self.velocity.0);
                self.velocity.1 += a * (raw.1 - self.velocity.1);
            }
        }
        self.previous = Some((now_ns, q_act, q_load));
        Reading {
            q_act_rad: q_act,
            q_load_rad: q_load,
            qd_act_rad_s: self.velocity.0,
            qd_load_rad_s: self.velocity.1,
            chamber_pressure_a_pa: s.chamber_a.read(inputs),
            chamber_pressure_b_pa: s.chamber_b.read(inputs),
            supply_pressure_pa: s.supply.read(inputs),
            spool_position_m: s.spool.as_ref().map(|b| b.read(inputs)),
        }
    }

    /// Judges one exchange; a fault latches until `reset_bus`.
    pub fn judge(&mut self, exchange: &Result<Exchange, ExchangeError>) -> bool {
        self.counters.cycles += 1;
        let fault = match exchange {
            Err(e) => {
                self.counters.lost_frames += 1;
                Some(BusFault::LostFrame(e.clone()))
            }
            Ok(x) if x.working_counter != self.expected_wkc => {
                self.counters.working_counter_errors += 1;
                Some(BusFault::WorkingCounter {
                    expected: self.expected_wkc,
                    got: x.working_counter,
                })
            }
            Ok(x) if !x.all_op => {
                self.counters.not_op_cycles += 1;
                let (slot, state) = x
                    .not_op
                    .map(|(i, s)| {
                        (
                            self.names.get(i).cloned().unwrap_or_else(|| i.to_string()),
                            format!("{s:?}"),
                        )
                    })
                    .unwrap_or_else(|| ("?".into(), "state unknown".into()));
                Some(BusFault::NotOp { slot, state })
            }
            Ok(_) => None,
        };
        match fault {
            Some(f) if self.bus_fault.is_none() => {
                self.counters.bus_faults += 1;
                self.bus_fault = Some(f);
                true
            }
            _ => false,
        }
    }

    /// Clears a latched bus fault (`~/reset`).
    pub fn reset_bus(&mut self) {
        self.bus_fault = None;
    }

    pub fn guard_inputs(&self, r: &Reading) -> GuardInputs {
        GuardInputs {
            torque_nm: self.displacement_m3_per_rad
                * (r.chamber_pressure_a_pa - r.chamber_pressure_b_pa),
            q_act_rad: r.q_act_rad,
            q_load_rad: r.q_load_rad,
            qd_act_rad_s: r.qd_act_rad_s,
            qd_load_rad_s: r.qd_load_rad_s,
            chamber_pressure_a_pa: r.chamber_pressure_a_pa,
            chamber_pressure_b_pa: r.chamber_pressure_b_pa,
        }
    }

    /// Before a frame: ask the guard about the newest reading and write the outputs the frame
    /// carries (0 V and enable off when the guard or a latched bus fault says safe).
    pub fn command(
        &mut self,
        reading: &Reading,
        outputs: &mut [Vec<u8>],
        now_ns: u64,
    ) -> CycleOutput {
        let x = self.guard_inputs(reading);
        let applied = self.guard.applied(now_ns, &x);
        let safe = applied.safe_state || self.bus_fault.is_some();
        let (u, en) = if safe {
            (0.0, false)
        } else {
            (applied.u_v, true)
        };
        self.write_outputs(outputs, u, en);
        CycleOutput {
            u_v: u,
            enable: en,
            safe_state: safe,
            new_bus_fault: false,
        }
    }

    /// One cycle as a test sees it: judge the exchange, decode, then the outputs of the next frame.
    pub fn cycle(
        &mut self,
        exchange: &Result<Exchange, ExchangeError>,
        inputs: &[Vec<u8>],
        outputs: &mut [Vec<u8>],
        now_ns: u64,
    ) -> (Reading, CycleOutput) {
        let new_bus_fault = self.judge(exchange);
        let reading = self.decode(inputs, now_ns);
        let mut out = self.command(&reading, outputs, now_ns);
        out.new_bus_fault = new_bus_fault;
        (reading, out)
    }

    pub fn write_outputs(&self, outputs: &mut [Vec<u8>], u_v: f64, enable: bool) {
        self.signals.valve.write(outputs, u_v);
        self.signals
            .enable
            .write(outputs, if enable { 1.0 } else { 0.0 });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ethercrab::SubDeviceState;
    use std::time::Duration;

    fn layout() -> BusLayout {
        let f = limbact_params::ParamsFile::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../params/joint_driver.yaml"
        ))
        .unwrap();
        BusLayout::from_params_file(&f, "/joint_driver").unwrap()
    }

    fn ok(wkc: u16) -> Result<Exchange, ExchangeError> {
        Ok(Exchange {
            working_counter: wkc,
            round_trip: Duration::from_micros(300),
            all_op: true,
            not_op: None,
        })
    }

    fn images(l: &BusLayout) -> (Vec<Vec<u8>>, Vec<Vec<u8>>) {
        (
            l.slots.iter().map(|s| vec![0; s.inputs.bytes()]).collect(),
            l.slots.iter().map(|s| vec![0; s.outputs.bytes()]).collect(),
        )
    }

    fn armed() -> (BusLayout, DriverCore) {
        let l = layout();
        let mut c = DriverCore::new(&l, GuardParams::default(), 0.0, 1e-5).unwrap();
        c.guard.activate(1_000_000).unwrap();
        (l, c)
    }

    #[test]
    fn a_valid_command_reaches_the_outputs_with_enable() {
        let (l, mut c) = armed();
        let (mut inp, mut out) = images(&l);
        // encoders at mid-scale: q = 0
        for s in [0usize, 1] {
            let (slot, e) = l
                .find_input([joint::Q_ACT_RAD, joint::Q_LOAD_RAD][s])
                .unwrap();
            e.write_raw(&mut inp[slot], 32768);
        }
        c.guard.offer(2_000_000, 2_000_000, 5.0).unwrap();
        let (r, o) = c.cycle(&ok(7), &inp, &mut out, 2_000_000);
        assert_eq!(r.q_act_rad, 0.0);
        assert!(!o.safe_state && o.enable && o.u_v == 5.0, "{o:?}");
        let (slot, e) = l.find_output(joint::VALVE_COMMAND_V).unwrap();
        assert_eq!(e.read_raw(&out[slot]), Some(16384));
        let (slot, e) = l.find_output(joint::VALVE_ENABLE).unwrap();
        assert_eq!(e.read_raw(&out[slot]), Some(1));
    }

    #[test]
    fn bus_faults_latch_the_safe_state_in_the_same_cycle_and_count() {
        for (bad, what) in [
            (ok(6), "wkc"),
            (
                Err(ExchangeError::Deadline {
                    deadline_ms: 0.9,
                    cause: String::new(),
                }),
                "lost",
            ),
            (
                Ok(Exchange {
                    working_counter: 7,
                    round_trip: Duration::ZERO,
                    all_op: false,
                    not_op: Some((3, SubDeviceState::SafeOp)),
                }),
                "not op",
            ),
        ] {
            let (l, mut c) = armed();
            let (inp, mut out) = images(&l);
            c.guard.offer(2_000_000, 2_000_000, 5.0).unwrap();
            let (_, o) = c.cycle(&ok(7), &inp, &mut out, 2_000_000);
            assert!(o.enable, "{what}");
            let (_, o) = c.cycle(&bad, &inp, &mut out, 3_000_000);
            assert!(
                o.new_bus_fault && o.safe_state && !o.enable && o.u_v == 0.0,
                "{what}"
            );
            let (slot, e) = l.find_output(joint::VALVE_COMMAND_V).unwrap();
            assert_eq!(e.read_raw(&out[slot]), Some(0), "{what}");
            // latched: a good exchange does not clear it
            c.guard.offer(4_000_000, 4_000_000, 5.0).unwrap();
            let (_, o) = c.cycle(&ok(7), &inp, &mut out, 4_000_000);
            assert!(o.safe_state && !o.new_bus_fault, "{what}");
            assert_eq!(c.counters.bus_faults, 1);
            c.reset_bus();
            c.guard.offer(5_000_000, 5_000_000, 5.0).unwrap();
            let (_, o) = c.cycle(&ok(7), &inp, &mut out, 5_000_000);
            assert!(!o.safe_state, "{what}: after reset");
        }
        let (l, c) = armed();
        assert_eq!(crate::bus::expected_working_counter(&l), 7);
        drop(c);
    }

    #[test]
    fn velocity_is_a_filtered_difference() {
        let l = layout();
        let mut c = DriverCore::new(&l, GuardParams::default(), 250.0, 1e-5).unwrap();
        let (mut inp, _) = images(&l);
        let (slot, e) = l.find_input(joint::Q_LOAD_RAD).unwrap();
        let res = 2.0 * std::f64::consts::PI / 65536.0;
        let mut last = 0.0;
        for k in 0..200u64 {
            e.write_raw(&mut inp[slot], 32768 + k as i64); // one count per ms
            last = c.decode(&inp, k * 1_000_000).qd_load_rad_s;
        }
        assert!((last - res * 1000.0).abs() < 1e-9, "{last}");
    }
}
