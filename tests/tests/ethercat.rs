//! The EtherCAT joint driver against the emulated segment (issue 14 item 5), each test inside a
//! loopback-only namespace of its own holding one veth pair (`ecm` ↔ `ecs`) and nothing else:
//!
//! - the closed loop: `joint_driver` + emulator + the real controllers run a 50 N·m MB torque
//!   chirp and a 50 mrad MBFF step on the rigid plant in realtime, compared with `plant_sim` run in
//!   realtime the same way (gain at 5 Hz within 1 dB, rise time within 10 %);
//! - faults: frames dropped, a wrong working counter, a SubDevice forced out of OP, the link
//!   down, the emulator killed, an identity mismatch at configure, and the driver killed (the
//!   emulated terminals' SM watchdog). Each prints its measured time to the safe state (0 V and
//!   enable off) in cycles and ms; the assertions leave generous slack for this shared VM (stalls
//!   up to 70 ms), the figures are printed.

use limbact_experiments::metrics::{chirp_bode, step_metrics};
use limbact_experiments::reference::LinearChirp;
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::sensor_msgs::JointState;
use limbact_node::TimeMode;
use limbact_tests::ethercat::{ip, wall_ns, Emulator, DRIVER_IF, VETH_SETUP};
use limbact_tests::graph::params_file;
use limbact_tests::netns::isolate_with;
use limbact_tests::probe::{Reference, Seen};
use limbact_tests::{Graph, Probe};
use std::time::{Duration, Instant};

/// Realtime runs judge wall-clock behaviour: one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

const NS: &str = "/t";
const PERIOD_MS: f64 = 1.0;
/// The driver's shipped frame deadline (frame_deadline_s): a frame not back within it is lost.
const FRAME_DEADLINE_MS: f64 = 0.9;
/// The closed-loop comparison's relaxed timeouts (the same on both backends): with the shipped
/// ones (0.9 ms frame deadline, 20 ms command timeout) a stall of this VM ends a 10 s run in the
/// safe state (decision 0009, "The comparison's timeouts").
const COMPARISON_COMMAND_TIMEOUT_S: f64 = 0.2;
const COMPARISON_FRAME_DEADLINE_S: f64 = 0.05;

fn ns_of(t: &Time) -> u64 {
    t.sec as u64 * 1_000_000_000 + t.nanosec as u64
}

fn args(file: &str, overrides: &[(&str, String)]) -> Vec<String> {
    let mut a = vec![
        "--params-file".to_string(),
        params_file(file),
        "-r".into(),
        format!("__ns:={NS}"),
    ];
    for (k, v) in overrides {
        a.push("-p".into());
        a.push(format!("{k}:={v}"));
    }
    a
}

fn start(graph: &mut Graph, exe: &str, args: &[String]) {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    graph.start(exe, &refs);
}

/// The actuator under test: the simulator, or the driver on the emulated segment.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Backend {
    PlantSim,
    Driver,
}

impl Backend {
    fn label(self) -> &'static str {
        match self {
            Backend::PlantSim => "plant_sim",
            Backend::Driver => "joint_driver + emulator",
        }
    }
}

/// Starts the actuator (and, for the driver, the emulator behind it) on the rigid plant with
/// `load`. `command_timeout_s`: the guard's command timeout on both sides (the comparison runs
/// with a longer one than shipped, the same for both backends, so that a VM stall does not end a
/// run); `frame_deadline_s` only for the driver.
fn start_actuator(
    graph: &mut Graph,
    backend: Backend,
    load: &str,
    command_timeout_s: f64,
    frame_deadline_s: f64,
) -> Option<Emulator> {
    match backend {
        Backend::PlantSim => {
            start(
                graph,
                "plant_sim",
                &args(
                    "plant_sim.yaml",
                    &[
                        ("time_mode", "realtime".into()),
                        ("mechanics", "rigid".into()),
                        ("load", load.into()),
                        ("safety.command_timeout_s", command_timeout_s.to_string()),
                    ],
                ),
            );
            None
        }
        Backend::Driver => {
            let emulator = Emulator::start(&["--mechanics", "rigid", "--load", load]);
            start(
                graph,
                "joint_driver",
                &args(
                    "joint_driver.yaml",
                    &[
                        ("interface", DRIVER_IF.into()),
                        ("mechanics", "rigid".into()),
                        ("frame_deadline_s", frame_deadline_s.to_string()),
                        ("safety.command_timeout_s", command_timeout_s.to_string()),
                    ],
                ),
            );
            Some(emulator)
        }
    }
}

fn torque_controller(graph: &mut Graph, mode: &str) {
    start(
        graph,
        "torque_controller",
        &args(
            "torque_controller.yaml",
            &[("time_mode", "realtime".into()), ("mode", mode.into())],
        ),
    );
}

/// Follows with `reference` until the controllers answer (discovery done both ways), at most 20 s.
fn warm_up(
    probe: &mut Probe,
    graph: &mut Graph,
    mut reference: impl FnMut(f64, &JointState) -> Option<Reference>,
) {
    for _ in 0..200 {
        let (_, commands) = probe.follow(Duration::from_millis(100), &mut reference);
        if !commands.is_empty() {
            return;
        }
        if let Err(e) = graph.check_alive() {
            panic!("{e}");
        }
    }
    panic!("the controllers never answered\n{}", graph.logs());
}

/// One realtime run's samples: (t from the first stamp, reference, measured output).
#[derive(Default)]
struct Trace {
    t: Vec<f64>,
    r: Vec<f64>,
    y: Vec<f64>,
}

const CHIRP: LinearChirp = LinearChirp {
    amplitude: 50.0,
    start_frequency_hz: 1.0,
    end_frequency_hz: 10.0,
    duration_s: 10.0,
};

/// The 50 N·m MB chirp (T-MB-50) on the blocked rigid plant: the gain and phase of the measured
/// actuator torque V_r·(p_A − p_B) (`joint_states` effort) against the reference at 5 Hz.
fn chirp_run(backend: Backend) -> (f64, f64, usize) {
    let mut graph = Graph::new(&format!("chirp-{backend:?}"));
    let _emu = start_actuator(
        &mut graph,
        backend,
        "blocked",
        COMPARISON_COMMAND_TIMEOUT_S,
        COMPARISON_FRAME_DEADLINE_S,
    );
    torque_controller(&mut graph, "mb");
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    probe.wait_for_plant(Duration::from_secs(30));
    warm_up(&mut probe, &mut graph, |_, _| {
        Some(Reference::Torque {
            torque_nm: 0.0,
            rate_nm_s: 0.0,
        })
    });
    let mut trace = Trace::default();
    let mut t0: Option<u64> = None;
    probe.follow(Duration::from_secs_f64(CHIRP.duration_s + 0.3), |_, js| {
        let ns = ns_of(&js.header.stamp);
        let t = (ns - *t0.get_or_insert(ns)) as f64 * 1e-9;
        trace.t.push(t);
        trace.r.push(CHIRP.value(t));
        trace.y.push(js.effort[0]);
        Some(Reference::Torque {
            torque_nm: CHIRP.value(t),
            rate_nm_s: CHIRP.rate(t),
        })
    });
    graph
        .check_alive()
        .unwrap_or_else(|e| panic!("{e}\n{}", graph.logs()));
    // the answer to the reference of period k is measured in a later period: y against r as
    // they were stamped, like the scenario's recordings
    let b = chirp_bode(&trace.t, &trace.r, &trace.y, &CHIRP, &[5.0]);
    let p = b.first().unwrap_or_else(|| {
        panic!(
            "{}: no 5 Hz estimate ({} samples)",
            backend.label(),
            trace.t.len()
        )
    });
    (p.gain_db, p.phase_deg, trace.t.len())
}

/// The 50 mrad MBFF step (P-MBFF-50) on the free rigid plant: rise time (10 → 90 %) of the
/// measured q_load.
fn step_run(backend: Backend) -> (f64, f64, usize) {
    let mut graph = Graph::new(&format!("step-{backend:?}"));
    let _emu = start_actuator(
        &mut graph,
        backend,
        "free",
        COMPARISON_COMMAND_TIMEOUT_S,
        COMPARISON_FRAME_DEADLINE_S,
    );
    torque_controller(&mut graph, "mb_feedforward");
    start(
        &mut graph,
        "position_controller",
        &args(
            "position_controller.yaml",
            &[
                ("time_mode", "realtime".into()),
                ("mode", "mb_trajectory".into()),
            ],
        ),
    );
    let mut probe = Probe::new(NS, TimeMode::Realtime);
    probe.wait_for_plant(Duration::from_secs(30));
    let mut q0 = 0.0;
    warm_up(&mut probe, &mut graph, |_, js| {
        q0 = js.position[1];
        Some(Reference::Position {
            position_rad: js.position[1],
        })
    });
    let step_at_s = 0.2;
    let mut trace = Trace::default();
    let mut t0: Option<u64> = None;
    probe.follow(Duration::from_millis(800), |_, js| {
        let ns = ns_of(&js.header.stamp);
        let t = (ns - *t0.get_or_insert(ns)) as f64 * 1e-9;
        let r = if t >= step_at_s { 0.05 } else { 0.0 };
        trace.t.push(t);
        trace.r.push(r);
        trace.y.push(js.position[1] - q0);
        Some(Reference::Position {
            position_rad: q0 + r,
        })
    });
    graph
        .check_alive()
        .unwrap_or_else(|e| panic!("{e}\n{}", graph.logs()));
    let m = step_metrics(&trace.t, &trace.y, 0.05, step_at_s);
    let rise = m.rise_time_s.unwrap_or_else(|| {
        panic!(
            "{}: the 50 mrad step never rose: {m:?}, last q_load − q0 {:?}\n{}",
            backend.label(),
            trace.y.last(),
            graph.logs()
        )
    });
    (rise, m.overshoot_ratio, trace.t.len())
}

#[test]
fn driver_and_emulator_match_plant_sim_on_the_mb_chirp_and_the_mbff_step_in_realtime() {
    let _serial = serial();
    if !isolate_with(
        "driver_and_emulator_match_plant_sim_on_the_mb_chirp_and_the_mbff_step_in_realtime",
        VETH_SETUP,
    ) {
        return;
    }
    let (g_sim, ph_sim, n_sim) = chirp_run(Backend::PlantSim);
    let (g_drv, ph_drv, n_drv) = chirp_run(Backend::Driver);
    let (mut r_sim, mut os_sim, mut m_sim) = step_run(Backend::PlantSim);
    let (mut r_drv, mut os_drv, mut m_drv) = step_run(Backend::Driver);
    if (r_drv / r_sim - 1.0).abs() > 0.10 {
        // a realtime step on this VM: a stall during one 20 ms rise moves it; one more pair, said
        eprintln!(
            "rise times {:.1} ms (plant_sim) and {:.1} ms (driver) differ by more than 10 %: one more pair",
            r_sim * 1e3,
            r_drv * 1e3
        );
        (r_sim, os_sim, m_sim) = step_run(Backend::PlantSim);
        (r_drv, os_drv, m_drv) = step_run(Backend::Driver);
    }
    eprintln!(
        "FIGURE closed loop in realtime, rigid plant (driver frame deadline {} ms and command timeout {} ms on both, so a VM stall does not end a run; shipped: {FRAME_DEADLINE_MS} ms and 20 ms)",
        COMPARISON_FRAME_DEADLINE_S * 1e3,
        COMPARISON_COMMAND_TIMEOUT_S * 1e3
    );
    eprintln!("| run | metric | plant_sim | joint_driver + emulator | difference |");
    eprintln!("| --- | --- | --- | --- | --- |");
    eprintln!(
        "| T-MB-50 chirp | gain at 5 Hz | {g_sim:+.2} dB | {g_drv:+.2} dB | {:+.2} dB |",
        g_drv - g_sim
    );
    eprintln!(
        "| T-MB-50 chirp | phase at 5 Hz | {ph_sim:+.1}° | {ph_drv:+.1}° | {:+.1}° |",
        ph_drv - ph_sim
    );
    eprintln!("| T-MB-50 chirp | samples | {n_sim} | {n_drv} | |");
    eprintln!(
        "| P-MBFF-50 step | rise time | {:.1} ms | {:.1} ms | {:+.1} % |",
        r_sim * 1e3,
        r_drv * 1e3,
        (r_drv / r_sim - 1.0) * 100.0
    );
    eprintln!("| P-MBFF-50 step | overshoot | {os_sim:.3} | {os_drv:.3} | |");
    eprintln!("| P-MBFF-50 step | samples | {m_sim} | {m_drv} | |");
    assert!(
        (g_drv - g_sim).abs() <= 1.0,
        "gain at 5 Hz: driver {g_drv:.2} dB, plant_sim {g_sim:.2} dB"
    );
    assert!(
        (r_drv / r_sim - 1.0).abs() <= 0.10,
        "rise time: driver {r_drv} s, plant_sim {r_sim} s"
    );
}

// ---------------------------------------------------------------------------------------------
// faults

/// How many bus faults of the VM's own (a stall beyond the 0.9 ms frame deadline before any
/// injection, each a real fault the driver handles) one injection may wait through: 9 before the
/// first injection were seen on an idle VM. The bound only keeps a driver that never drives from
/// looping for ever.
const VM_FAULTS_PER_INJECTION: usize = 25;

/// The driver on the emulated blocked rigid plant with the MB torque loop following a 10 N·m,
/// 2 Hz sine, with the shipped frame deadline; the guard's command timeout is longer than
/// shipped (200 ms) so that only the bus fault under test makes the safe state.
struct FaultRig {
    graph: Graph,
    emulator: Emulator,
    probe: Probe,
    t_start: Instant,
    /// bus faults of the VM's own (no injection) that had to be reset
    spurious: usize,
}

fn sine(t: f64) -> Option<Reference> {
    let w = 2.0 * std::f64::consts::PI * 2.0;
    Some(Reference::Torque {
        torque_nm: 10.0 * (w * t).sin(),
        rate_nm_s: 10.0 * w * (w * t).cos(),
    })
}

impl FaultRig {
    fn start(label: &str) -> Self {
        let mut graph = Graph::new(label);
        let emulator = start_actuator(
            &mut graph,
            Backend::Driver,
            "blocked",
            0.2,
            FRAME_DEADLINE_MS * 1e-3,
        )
        .expect("emulator");
        torque_controller(&mut graph, "mb");
        let mut probe = Probe::new(NS, TimeMode::Realtime);
        probe.wait_for_plant(Duration::from_secs(30));
        let t_start = Instant::now();
        let mut rig = Self {
            graph,
            emulator,
            probe,
            t_start,
            spurious: 0,
        };
        rig.running();
        rig
    }

    fn follow(&mut self, d: Duration) -> Vec<Seen> {
        let t0 = self.t_start;
        self.probe
            .follow(d, |_, _| sine(t0.elapsed().as_secs_f64()))
            .0
    }

    /// Follows until the loop drives the valve (non-zero output frames). A driver that does not
    /// drive for 2 s had a bus fault of the VM's own (a stall beyond the frame deadline before
    /// any injection): it is reset, counted in `spurious`, at most [`VM_FAULTS_PER_INJECTION`]
    /// times.
    fn running(&mut self) {
        let t0 = self.t_start;
        warm_up(&mut self.probe, &mut self.graph, |_, _| {
            sine(t0.elapsed().as_secs_f64())
        });
        for attempt in 0..=VM_FAULTS_PER_INJECTION {
            for _ in 0..8 {
                let seen = self.follow(Duration::from_millis(250));
                if seen.len() > 100 && seen.iter().rev().take(50).all(|s| s.applied_u_v != 0.0) {
                    return;
                }
            }
            if attempt < VM_FAULTS_PER_INJECTION {
                self.spurious += 1;
                eprintln!("the driver does not drive (a bus fault of this VM's own stalls before any injection); reset and again");
                self.reset_and_rescan();
            }
        }
        panic!(
            "the driver never drove the valve\n{}\n--- emulator\n{}",
            self.graph.logs(),
            self.emulator.text()
        );
    }

    /// Injects a fault with `inject` and measures from the driver's own output frames (the
    /// `valve_command_v` of `hydraulic_state`: what each cycle's frame carried): the first frame
    /// at 0 V (all later ones too: latched) after the injection. A bus fault of the VM's own
    /// before the injection (a stall beyond the frame deadline) is reset and the measurement
    /// retried, at most 3 times; their count is printed.
    fn measure(&mut self, what: &str, inject: impl FnOnce(&mut Self)) -> SafeState {
        eprintln!("{what}: waiting until the valve is driven");
        self.driving();
        let log_from = self.emulator.lines().len();
        let t_before = wall_ns();
        inject(self);
        let t_after = wall_ns();
        let after = self.follow(Duration::from_millis(400));
        let after: Vec<&Seen> = after.iter().filter(|s| s.stamp_ns > t_before).collect();
        let _ = t_after;
        let first_safe = after
            .iter()
            .rposition(|s| s.applied_u_v != 0.0)
            .map_or(0, |i| i + 1);
        let safe = after.get(first_safe).unwrap_or_else(|| {
            panic!(
                "{what}: never reached the safe state ({} frames after the fault, last {:?})\n{}\n--- emulator\n{}",
                after.len(),
                after.last().map(|s| s.applied_u_v),
                self.graph.logs(),
                self.emulator.text()
            )
        });
        SafeState {
            what: what.to_string(),
            driver_cycles: first_safe + 1,
            driver_ms: (safe.stamp_ns - t_before) as f64 * 1e-6,
            inject_ms: (t_after - t_before) as f64 * 1e-6,
            log_from,
            spurious: self.spurious,
        }
    }

    fn reset_driver(&mut self) {
        self.reset_and_rescan();
        self.running();
    }

    /// `~/reset` of the driver: it must be answered and succeed the first time (the driver scans
    /// the bus again, sending a lost frame again and repeating a failed scan itself).
    fn reset_and_rescan(&mut self) {
        let t0 = Instant::now();
        let r = self.probe.reset(&format!("{NS}/joint_driver"));
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        assert!(
            r.success,
            "reset refused after {ms:.0} ms: {}\n{}\n--- emulator\n{}",
            r.message,
            self.graph.logs(),
            self.emulator.text()
        );
        eprintln!("reset answered in {ms:.0} ms: {}", r.message);
    }

    /// Follows until the last 20 frames drove the valve (resetting a bus fault of the VM's own
    /// first, as [`Self::running`]), at most [`VM_FAULTS_PER_INJECTION`] times in one call: the
    /// faults of the VM's own before each injection are counted apart (a loaded VM had 18 over the
    /// whole test), they do not add up to a failure.
    fn driving(&mut self) {
        let spurious_before = self.spurious;
        loop {
            let before = self.follow(Duration::from_millis(200));
            if before.len() > 20 && before.iter().rev().take(20).all(|s| s.applied_u_v != 0.0) {
                return;
            }
            assert!(
                self.spurious - spurious_before <= VM_FAULTS_PER_INJECTION,
                "the valve was not driven ({} resets before this injection, {} in all)\n{}",
                self.spurious - spurious_before,
                self.spurious,
                self.graph.logs()
            );
            self.running();
        }
    }
}

struct SafeState {
    what: String,
    /// the driver's output frames after the injection began, up to the first one at 0 V
    driver_cycles: usize,
    /// from the start of the injection to the stamp of that frame
    driver_ms: f64,
    /// how long the injection itself took (a process start for `ip`, a kill)
    inject_ms: f64,
    log_from: usize,
    spurious: usize,
}

impl SafeState {
    /// The emulator's view where it sees the faulty frame itself: from the log line of the first
    /// frame the fault hit (`marker`) to the first frame that sets the valve enable off (the
    /// terminals apply a frame's outputs also when its answer is then dropped), on its own clock:
    /// how many frames (one per cycle) later, and how many ms.
    fn at_the_terminals(&self, emu: &Emulator, marker: &str) -> Option<Terminals> {
        // the first "frame N …<marker>" line (not the echo of the fault command)
        let started = Instant::now();
        let (idx, hit) = loop {
            let found = emu
                .lines()
                .into_iter()
                .enumerate()
                .skip(self.log_from)
                .find(|(_, l)| l.text.contains(marker) && frame_number(&l.text).is_some());
            match found {
                Some(f) => break f,
                None if started.elapsed() > Duration::from_secs(2) => return None,
                None => std::thread::sleep(Duration::from_millis(2)),
            }
        };
        let off = emu.wait_for_from(idx, "outputs enable off", Duration::from_secs(2))?;
        Some(Terminals {
            ms: (off.t_s? - hit.t_s?) * 1e3,
            frames: frame_number(&off.text)?.checked_sub(frame_number(&hit.text)?)?,
        })
    }

    fn print(&self, terminals: Option<Terminals>) {
        let t = terminals
            .map(|t| {
                format!(
                    "; at the terminals: 0 V and enable off {} frame(s) = {} cycle(s) and {:.2} ms = {:.2} periods after the first faulty frame (target: 2 cycles{})",
                    t.frames,
                    t.frames,
                    t.ms,
                    t.ms / PERIOD_MS,
                    if t.ms <= 2.0 * PERIOD_MS { ", met in time too" } else { "; in time not met: this VM delayed the frames" }
                )
            })
            .unwrap_or_default();
        eprintln!(
            "FIGURE fault '{}': driver's first 0 V / enable-off frame {:.1} ms = {} cycles after the injection began (the injection itself took {:.1} ms; period {PERIOD_MS} ms, frame deadline {FRAME_DEADLINE_MS} ms; bus faults of the VM's own reset so far: {}){t}",
            self.what, self.driver_ms, self.driver_cycles, self.inject_ms, self.spurious
        );
    }
}

/// The terminals' view of one fault.
#[derive(Debug, Clone, Copy)]
struct Terminals {
    /// frames from the faulty one to the first with 0 V and enable off (the driver sends one
    /// frame per cycle, so this is in cycles of the driver's own schedule)
    frames: u64,
    /// the same on the emulator's clock
    ms: f64,
}

/// Stop 0 within 2 cycles (issue 14): the faulty frame's cycle and the next, i.e. at most 2
/// frames after the faulty one carry 0 V and enable off. Counted in frames, it holds whatever
/// this VM does to the timing; the time is printed next to it.
fn assert_two_cycles(s: &SafeState, at: Option<Terminals>, emu: &Emulator) {
    let t = at.unwrap_or_else(|| {
        panic!(
            "{}: the terminals did not see 0 V and enable off\n{}",
            s.what,
            emu.text()
        )
    });
    assert!(
        t.frames <= 2,
        "{}: 0 V and enable off reached the terminals {} frames after the faulty one\n{}",
        s.what,
        t.frames,
        emu.text()
    );
}

/// `N` of the emulator's "frame N…" log lines.
fn frame_number(line: &str) -> Option<u64> {
    let rest = &line[line.find(" frame ")? + 7..];
    rest.split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

/// Frames dropped, a wrong working counter, a SubDevice forced out of OP and the link down, on
/// one rig with `~/reset` in between (each reset re-scans the bus and re-arms).
#[test]
fn bus_faults_reach_the_safe_state_within_two_cycles_and_latch_until_reset() {
    let _serial = serial();
    if !isolate_with(
        "bus_faults_reach_the_safe_state_within_two_cycles_and_latch_until_reset",
        VETH_SETUP,
    ) {
        return;
    }
    let mut rig = FaultRig::start("faults");
    // generous: the requirement is 2 cycles; this VM stalls a process up to 70 ms
    let slack_ms = 2.0 * PERIOD_MS + FRAME_DEADLINE_MS + 80.0;

    let s = rig.measure("3 frames dropped", |r| r.emulator.command("drop 3"));
    let at = s.at_the_terminals(&rig.emulator, "dropped");
    s.print(at);
    assert!(s.driver_ms <= slack_ms, "{}: {} ms", s.what, s.driver_ms);
    assert_two_cycles(&s, at, &rig.emulator);
    rig.reset_driver();

    let s = rig.measure("wrong working counter", |r| {
        r.emulator.command("corrupt-wkc 1")
    });
    let at = s.at_the_terminals(&rig.emulator, "working counter corrupted");
    s.print(at);
    assert!(s.driver_ms <= slack_ms, "{}: {} ms", s.what, s.driver_ms);
    assert_two_cycles(&s, at, &rig.emulator);
    rig.reset_driver();

    let s = rig.measure("SubDevice 'pressures' forced out of OP", |r| {
        r.emulator.command("leave-op pressures")
    });
    let at = s.at_the_terminals(&rig.emulator, "first frame answered since");
    s.print(at);
    assert!(s.driver_ms <= slack_ms, "{}: {} ms", s.what, s.driver_ms);
    assert_two_cycles(&s, at, &rig.emulator);
    rig.reset_driver();

    let s = rig.measure("link down (ip link set ecm down)", |_| {
        ip(&["link", "set", DRIVER_IF, "down"])
    });
    s.print(None);
    assert!(s.driver_ms <= slack_ms, "{}: {} ms", s.what, s.driver_ms);
    ip(&["link", "set", DRIVER_IF, "up"]);
    std::thread::sleep(Duration::from_millis(200));
    rig.reset_driver();
    rig.graph.check_alive().unwrap();
}

#[test]
fn a_killed_emulator_is_a_lost_frame_and_the_driver_goes_safe() {
    let _serial = serial();
    if !isolate_with(
        "a_killed_emulator_is_a_lost_frame_and_the_driver_goes_safe",
        VETH_SETUP,
    ) {
        return;
    }
    let mut rig = FaultRig::start("emukill");
    let s = rig.measure("emulator killed (SIGKILL)", |r| r.emulator.signal_kill());
    s.print(None);
    assert!(
        s.driver_ms <= 2.0 * PERIOD_MS + FRAME_DEADLINE_MS + 80.0,
        "{}: {} ms",
        s.what,
        s.driver_ms
    );
    rig.graph.check_alive().unwrap();
}

#[test]
fn a_killed_driver_leaves_the_valve_to_the_terminals_sm_watchdog() {
    let _serial = serial();
    if !isolate_with(
        "a_killed_driver_leaves_the_valve_to_the_terminals_sm_watchdog",
        VETH_SETUP,
    ) {
        return;
    }
    let mut rig = FaultRig::start("drvkill");
    // driving right before the kill: a bus fault of the VM's own would have switched the enable
    // off already, and the watchdog would have nothing left to zero
    rig.driving();
    let from = rig.emulator.lines().len();
    let killed = Instant::now();
    rig.graph.kill(0); // SIGKILL: no shutdown path runs
    let expired = rig
        .emulator
        .wait_for_from(from, "SM watchdog expired", Duration::from_secs(2))
        .unwrap_or_else(|| panic!("no watchdog:\n{}", rig.emulator.text()));
    let off = rig
        .emulator
        .wait_for_from(from, "enable off", Duration::from_secs(2))
        .unwrap_or_else(|| panic!("valve not off:\n{}", rig.emulator.text()));
    let wall_ms = off.arrived.duration_since(killed).as_secs_f64() * 1e3;
    eprintln!(
        "FIGURE driver killed (SIGKILL): the emulated terminals' SM watchdog (100 ms) zeroed the valve output {wall_ms:.1} ms after the kill (wall clock, as the log line arrived); emulator: '{}'",
        expired.text
    );
    assert!(
        (90.0..=100.0 + 150.0).contains(&wall_ms),
        "{wall_ms} ms\n{}",
        rig.emulator.text()
    );
}

#[test]
fn an_identity_mismatch_is_refused_at_configure_naming_the_slot_and_nothing_is_driven() {
    let _serial = serial();
    if !isolate_with(
        "an_identity_mismatch_is_refused_at_configure_naming_the_slot_and_nothing_is_driven",
        VETH_SETUP,
    ) {
        return;
    }
    // the pressures slot (position 3) expects an EL3162 (0x0C5A3052); the bus has an EL3102
    let text = std::fs::read_to_string(params_file("joint_driver.yaml")).unwrap();
    let at = text.find("      pressures:").expect("pressures slot");
    let code = at + text[at..].find("0x0C1E3052").expect("product id");
    let wrong = format!("{}0x0C5A3052{}", &text[..code], &text[code + 10..]);
    let file = std::env::temp_dir().join(format!("joint_driver-wrong-{}.yaml", std::process::id()));
    std::fs::write(&file, wrong).unwrap();

    let emulator = Emulator::start(&["--mechanics", "rigid", "--load", "blocked"]);
    let started = Instant::now();
    let out = std::process::Command::new(limbact_tests::graph::node_exe("joint_driver"))
        .args(["--ros-args", "--params-file"])
        .arg(&file)
        .args(["-r", &format!("__ns:={NS}"), "-p"])
        .arg(format!("interface:={DRIVER_IF}"))
        .output()
        .expect("run joint_driver");
    let refused_ms = started.elapsed().as_secs_f64() * 1e3;
    let _ = std::fs::remove_file(&file);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!(
        "FIGURE identity mismatch: configure refused {refused_ms:.0} ms after start (process exit {}), 0 cycles driven; driver said: {}",
        out.status,
        stderr.lines().last().unwrap_or("")
    );
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("slot 3 (pressures)")
            && stderr.contains("0x0c5a3052")
            && stderr.contains("0x0c1e3052"),
        "{stderr}"
    );
    let log = emulator.text();
    assert!(!log.contains("enable on"), "the valve was enabled:\n{log}");
    assert!(!log.contains("-> OP"), "a SubDevice reached OP:\n{log}");
}
