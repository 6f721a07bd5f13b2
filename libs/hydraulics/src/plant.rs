//! The whole plant: spool loop → valve flows (eqs. 1–7) → two lumped hoses → chambers (eqs. 8–9)
//! → mechanics (eqs. 10–15) with stick/slip friction and vane end stops, integrated with classical
//! RK4 at a fixed step. Everything is deterministic: the same inputs give bit-identical outputs.

use crate::arm::{ArmOutputs, ReflexHistory};
use crate::friction::{stribeck_torque_nm, StickSlip};
use crate::outputs::PlantOutputs;
use crate::params::{LoadCondition, Mechanics, ParamError, PlantParams};
use crate::sensors::{quantise, Measurement, Sensors, SplitMix64};
use crate::valve::{ValveFlowLaw, ValveFlows};
use std::f64::consts::PI;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("invalid plant parameter {0}")]
    Param(#[from] ParamError),
    #[error("valve command must be finite, got {0} V")]
    NonFiniteCommand(f64),
    #[error("duration must be finite and ≥ 0, got {0} s")]
    BadDuration(f64),
}

/// Index layout of the state vector for `n` segments per hose:
/// `[x_v, ẋ_v, p_A[0..n], f_A[0..n], p_B[0..n], f_B[0..n], P_A, P_B, q_act, q̇_act, q_load, q̇_load]`.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
}

impl Layout {
    const SPOOL_X: usize = 0;
    const SPOOL_V: usize = 1;
    fn hose_a_p(&self) -> usize {
        2
    }
    fn hose_a_f(&self) -> usize {
        2 + self.n
    }
    fn hose_b_p(&self) -> usize {
        2 + 2 * self.n
    }
    fn hose_b_f(&self) -> usize {
        2 + 3 * self.n
    }
    fn chamber_a(&self) -> usize {
        2 + 4 * self.n
    }
    fn chamber_b(&self) -> usize {
        3 + 4 * self.n
    }
    fn q_act(&self) -> usize {
        4 + 4 * self.n
    }
    fn qd_act(&self) -> usize {
        5 + 4 * self.n
    }
    fn q_load(&self) -> usize {
        6 + 4 * self.n
    }
    fn qd_load(&self) -> usize {
        7 + 4 * self.n
    }
    fn len(&self) -> usize {
        8 + 4 * self.n
    }
}

/// Constants derived once from the parameters.
#[derive(Debug, Clone)]
struct Model {
    p: PlantParams,
    layout: Layout,
    law: ValveFlowLaw,
    /// V_seg/β_eff, m³/Pa
    seg_capacitance: f64,
    /// 1/capacitance, 1/inertance (ρ·L_seg/A) and resistance (128·μ·L_seg/(π·d⁴)) over inertance:
    /// the hot loop multiplies instead of dividing
    inv_seg_capacitance: f64,
    inv_seg_inertance: f64,
    resistance_over_inertance: f64,
    spool_omega_rad_s: f64,
}

/// Which mechanical bodies move: SEHA free (actuator + load), SEHA blocked (actuator), rigid free
/// (one body), rigid blocked (none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bodies {
    TwoBody,
    ActuatorOnly,
    Rigid,
    None,
}

impl Model {
    fn new(p: PlantParams) -> Result<Self, ParamError> {
        p.validate()?;
        let n = p.hose.segments;
        let seg_len = p.hose.length_m / n as f64;
        let area = p.hose_cross_section_m2();
        let law = ValveFlowLaw {
            orifice_coefficient: p.orifice_coefficient(),
            underlap_m: p.valve.underlap_m,
            stroke_m: p.spool_stroke_m(),
            laminar_pressure_pa: p.valve.laminar_pressure_pa,
            supply_pressure_pa: p.supply_pressure_pa,
            tank_pressure_pa: p.tank_pressure_pa,
        };
        let seg_capacitance = area * seg_len / p.fluid.bulk_modulus_pa;
        let seg_inertance = p.fluid.density_kg_m3 * seg_len / area;
        let seg_resistance =
            128.0 * p.fluid.viscosity_pa_s * seg_len / (PI * p.hose.bore_m.powi(4));
        Ok(Self {
            layout: Layout { n },
            law,
            seg_capacitance,
            inv_seg_capacitance: 1.0 / seg_capacitance,
            inv_seg_inertance: 1.0 / seg_inertance,
            resistance_over_inertance: seg_resistance / seg_inertance,
            spool_omega_rad_s: 2.0 * PI * p.valve.spool_natural_frequency_hz,
            p,
        })
    }

    fn bodies(&self) -> Bodies {
        match (self.p.mechanics, self.p.load) {
            (Mechanics::Seha, LoadCondition::Free | LoadCondition::Arm) => Bodies::TwoBody,
            (Mechanics::Seha, LoadCondition::Blocked) => Bodies::ActuatorOnly,
            (Mechanics::Rigid, LoadCondition::Free | LoadCondition::Arm) => Bodies::Rigid,
            (Mechanics::Rigid, LoadCondition::Blocked) => Bodies::None,
        }
    }

    fn has_arm(&self) -> bool {
        self.p.load == LoadCondition::Arm
    }

    /// Inertia strapped to the load body: the forearm's J_arm with `load: arm`, else 0.
    fn arm_inertia(&self) -> f64 {
        if self.has_arm() {
            self.p.arm.inertia_kg_m2
        } else {
            0.0
        }
    }

    /// τ_muscle on the load (intrinsic about the moving equilibrium + the frozen reflex torque);
    /// 0 without the arm.
    fn muscle_torque(&self, t_s: f64, y: &[f64], reflex_nm: f64) -> f64 {
        if !self.has_arm() {
            return 0.0;
        }
        let l = self.layout;
        self.p
            .arm
            .intrinsic_torque_nm(t_s, y[l.q_load()], y[l.qd_load()])
            + reflex_nm
    }

    fn initial_state(&self) -> Vec<f64> {
        let l = self.layout;
        let mut y = vec![0.0; l.len()];
        let p0 = self.p.null_pressure_pa();
        for i in 0..l.n {
            y[l.hose_a_p() + i] = p0;
            y[l.hose_b_p() + i] = p0;
        }
        y[l.chamber_a()] = p0;
        y[l.chamber_b()] = p0;
        y
    }

    /// T_act = V_r·(P_A − P_B) (eq. 11)
    fn actuator_torque(&self, y: &[f64]) -> f64 {
        self.p.actuator.displacement_m3_per_rad
            * (y[self.layout.chamber_a()] - y[self.layout.chamber_b()])
    }

    /// T_spring = k·(q_act − q_load) (eq. 14); zero for rigid mechanics.
    fn spring_torque(&self, y: &[f64]) -> f64 {
        match self.p.mechanics {
            Mechanics::Seha => {
                self.p.spring.stiffness_nm_per_rad
                    * (y[self.layout.q_act()] - y[self.layout.q_load()])
            }
            Mechanics::Rigid => 0.0,
        }
    }

    /// Net torque on each moving body except friction: [actuator (or rigid body), load].
    /// `muscle_nm` is the arm's torque on the load (0 without the arm).
    fn driving_torques(&self, y: &[f64], muscle_nm: f64) -> [f64; 2] {
        let t_act = self.actuator_torque(y);
        match self.bodies() {
            Bodies::TwoBody | Bodies::ActuatorOnly => {
                let spring = self.spring_torque(y);
                [t_act - spring, spring + muscle_nm] // eqs. 10 and 15
            }
            Bodies::Rigid => [t_act + muscle_nm, 0.0],
            Bodies::None => [0.0, 0.0],
        }
    }

    /// Breakaway torques [actuator (or rigid body), load].
    fn breakaway_torques(&self) -> [f64; 2] {
        let a = self.p.actuator.friction.static_torque_nm;
        let l = self.p.load_body.friction.static_torque_nm;
        match self.bodies() {
            Bodies::Rigid => [a + l, l],
            _ => [a, l],
        }
    }

    fn valve_flows(&self, y: &[f64]) -> ValveFlows {
        let l = self.layout;
        self.law
            .flows(y[Layout::SPOOL_X], y[l.hose_a_p()], y[l.hose_b_p()])
    }

    /// dy/dt at time `t_s` for valve command `u_v` (already clamped) with the stick/slip modes and
    /// the arm's reflex torque frozen. Returns the power the friction torques deliver to the bodies
    /// at this state, W (≤ 0 where friction opposes the motion, as it must).
    fn derivatives(
        &self,
        t_s: f64,
        y: &[f64],
        u_v: f64,
        friction: &[StickSlip; 2],
        reflex_nm: f64,
        dy: &mut [f64],
    ) -> f64 {
        let l = self.layout;
        let n = l.n;
        let p = &self.p;

        // spool loop: 2nd-order low-pass towards K_ux·u
        let w = self.spool_omega_rad_s;
        dy[Layout::SPOOL_X] = y[Layout::SPOOL_V];
        dy[Layout::SPOOL_V] = w * w * (p.valve.gain_m_per_v * u_v - y[Layout::SPOOL_X])
            - 2.0 * p.valve.spool_damping_ratio * w * y[Layout::SPOOL_V];

        // valve at the valve-port nodes (eqs. 1–2); line B's inflow is −Q_B
        let flows = self.valve_flows(y);
        let chamber = [y[l.chamber_a()], y[l.chamber_b()]];
        let hose_end_flow = [
            self.hose_derivatives(
                y,
                dy,
                l.hose_a_p(),
                l.hose_a_f(),
                flows.q_a_m3_s,
                chamber[0],
            ),
            self.hose_derivatives(
                y,
                dy,
                l.hose_b_p(),
                l.hose_b_f(),
                -flows.q_b_m3_s,
                chamber[1],
            ),
        ];
        debug_assert_eq!(l.hose_b_f() + n, l.chamber_a());

        // chambers (eqs. 8–9), hose end flows as inflow
        let a = &p.actuator;
        let q_act = y[l.q_act()];
        let qd_act = y[l.qd_act()];
        let volume_a = a.displacement_m3_per_rad * (a.half_stroke_rad + q_act) + a.dead_volume_m3;
        let volume_b = a.displacement_m3_per_rad * (a.half_stroke_rad - q_act) + a.dead_volume_m3;
        let leak = a.leakage_m3_per_s_pa * (chamber[0] - chamber[1]);
        let displacement_flow = a.displacement_m3_per_rad * qd_act;
        let beta = p.fluid.bulk_modulus_pa;
        dy[l.chamber_a()] = beta / volume_a * (hose_end_flow[0] - displacement_flow - leak); // eq. 8
        dy[l.chamber_b()] = beta / volume_b * (hose_end_flow[1] + displacement_flow + leak); // eq. 9

        // mechanics (eqs. 10–15)
        let drive = self.driving_torques(y, self.muscle_torque(t_s, y, reflex_nm));
        let fa = &p.actuator.friction;
        let fl = &p.load_body.friction;
        let accel = |stuck: bool, drive: f64, friction_nm: f64, inertia: f64| {
            if stuck {
                0.0
            } else {
                (drive - friction_nm) / inertia
            }
        };
        // power of a friction torque on a sliding body (a stuck body does not move)
        let power = |stuck: bool, friction_nm: f64, velocity: f64| {
            if stuck {
                0.0
            } else {
                -friction_nm * velocity
            }
        };
        dy[l.q_act()] = 0.0;
        dy[l.qd_act()] = 0.0;
        dy[l.q_load()] = 0.0;
        dy[l.qd_load()] = 0.0;
        match self.bodies() {
            Bodies::TwoBody => {
                let qd_load = y[l.qd_load()];
                let friction_act = stribeck_torque_nm(fa, qd_act, friction[0].direction);
                let friction_load = stribeck_torque_nm(fl, qd_load, friction[1].direction);
                dy[l.q_act()] = qd_act;
                dy[l.qd_act()] = accel(friction[0].stuck, drive[0], friction_act, a.inertia_kg_m2);
                dy[l.q_load()] = qd_load;
                dy[l.qd_load()] = accel(
                    friction[1].stuck,
                    drive[1],
                    friction_load,
                    p.load_body.inertia_kg_m2 + self.arm_inertia(),
                );
                power(friction[0].stuck, friction_act, qd_act)
                    + power(friction[1].stuck, friction_load, qd_load)
            }
            Bodies::ActuatorOnly => {
                let friction_act = stribeck_torque_nm(fa, qd_act, friction[0].direction);
                dy[l.q_act()] = qd_act;
                dy[l.qd_act()] = accel(friction[0].stuck, drive[0], friction_act, a.inertia_kg_m2);
                power(friction[0].stuck, friction_act, qd_act)
            }
            Bodies::Rigid => {
                let dir = friction[0].direction;
                let friction_nm =
                    stribeck_torque_nm(fa, qd_act, dir) + stribeck_torque_nm(fl, qd_act, dir);
                let acc = accel(
                    friction[0].stuck,
                    drive[0],
                    friction_nm,
                    a.inertia_kg_m2 + p.load_body.inertia_kg_m2 + self.arm_inertia(),
                );
                dy[l.q_act()] = qd_act;
                dy[l.qd_act()] = acc;
                dy[l.q_load()] = qd_act;
                dy[l.qd_load()] = acc;
                power(friction[0].stuck, friction_nm, qd_act)
            }
            Bodies::None => 0.0,
        }
    }

    /// One hose: node i (capacitance) then flow element i (inertance + laminar resistance) towards
    /// node i+1, the last one into the chamber at `end_pressure_pa`. Writes the derivatives and returns
    /// the flow entering the chamber.
    #[inline]
    fn hose_derivatives(
        &self,
        y: &[f64],
        dy: &mut [f64],
        p0: usize,
        f0: usize,
        inflow_m3_s: f64,
        end_pressure_pa: f64,
    ) -> f64 {
        let n = self.layout.n;
        let inv_c = self.inv_seg_capacitance;
        let inv_i = self.inv_seg_inertance;
        let r_over_i = self.resistance_over_inertance;
        let pressures = &y[p0..p0 + n];
        let flows = &y[f0..f0 + n];
        let mut upstream = inflow_m3_s;
        {
            let dp = &mut dy[p0..p0 + n];
            for i in 0..n {
                dp[i] = (upstream - flows[i]) * inv_c;
                upstream = flows[i];
            }
        }
        let df = &mut dy[f0..f0 + n];
        for i in 0..n {
            let downstream_p = if i + 1 < n {
                pressures[i + 1]
            } else {
                end_pressure_pa
            };
            df[i] = (pressures[i] - downstream_p) * inv_i - r_over_i * flows[i];
        }
        upstream
    }
}

/// One classical RK4 step of `h` from `y` (in place) with the friction modes frozen; returns the
/// work the friction torques did on the bodies over the step, J (the same quadrature of the power).
#[allow(clippy::too_many_arguments)]
fn rk4_step(
    model: &Model,
    rk: &mut Rk4,
    y: &mut [f64],
    fr: &[StickSlip; 2],
    reflex: f64,
    u: f64,
    h: f64,
    t: f64,
) -> f64 {
    fn stage(out: &mut [f64], y: &[f64], k: &[f64], factor: f64) {
        for ((o, y), k) in out.iter_mut().zip(y).zip(k) {
            *o = y + factor * k;
        }
    }
    let p1 = model.derivatives(t, y, u, fr, reflex, &mut rk.k1);
    stage(&mut rk.stage, y, &rk.k1, 0.5 * h);
    let p2 = model.derivatives(t + 0.5 * h, &rk.stage, u, fr, reflex, &mut rk.k2);
    stage(&mut rk.stage, y, &rk.k2, 0.5 * h);
    let p3 = model.derivatives(t + 0.5 * h, &rk.stage, u, fr, reflex, &mut rk.k3);
    stage(&mut rk.stage, y, &rk.k3, h);
    let p4 = model.derivatives(t + h, &rk.stage, u, fr, reflex, &mut rk.k4);
    let sixth = h / 6.0;
    for ((((y, k1), k2), k3), k4) in y.iter_mut().zip(&rk.k1).zip(&rk.k2).zip(&rk.k3).zip(&rk.k4) {
        *y += sixth * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    sixth * (p1 + 2.0 * p2 + 2.0 * p3 + p4)
}

/// A step is split at most this often at velocity reversals (a last reversal inside the step is
/// left to the end-of-step stick/slip check).
const MAX_SEGMENTS_PER_STEP: usize = 4;
/// Bisections locating a reversal: to h/2²⁴ (6 ps at the reference step of 0.1 ms).
const REVERSAL_BISECTIONS: usize = 24;

/// Scratch buffers of the RK4 step.
#[derive(Debug, Clone)]
struct Rk4 {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    stage: Vec<f64>,
    /// the state at the start of a segment, while a reversal is located
    saved: Vec<f64>,
}

impl Rk4 {
    fn new(len: usize) -> Self {
        Self {
            k1: vec![0.0; len],
            k2: vec![0.0; len],
            k3: vec![0.0; len],
            k4: vec![0.0; len],
            stage: vec![0.0; len],
            saved: vec![0.0; len],
        }
    }
}

/// The simulated hydraulic elbow.
#[derive(Debug, Clone)]
pub struct Plant {
    model: Model,
    state: Vec<f64>,
    friction: [StickSlip; 2],
    rk4: Rk4,
    time_s: f64,
    u_applied_v: f64,
    sensors: Sensors,
    end_stop_hits: u64,
    /// `load: arm`: the velocity record the delayed reflex reads, its torque over the last step and
    /// the interaction-torque sensor's noise
    reflex_history: ReflexHistory,
    reflex_nm: f64,
    arm_sensor_rng: SplitMix64,
    /// the vane is resting against an end stop (an impact is counted on arrival only)
    at_end_stop: bool,
    /// work of the friction torques on the bodies since the start, and over the last integration
    /// step, J (≤ 0: friction only dissipates)
    friction_work_j: f64,
    last_step_friction_work_j: f64,
}

impl Plant {
    /// Builds the plant in its initial state; refuses invalid parameters naming the field.
    pub fn new(params: PlantParams) -> Result<Self, PlantError> {
        let model = Model::new(params)?;
        let state = model.initial_state();
        let len = state.len();
        let sensors = Sensors::new(
            &model.p.sensors,
            model.p.spring.stiffness_nm_per_rad,
            model.p.mechanics,
        );
        Ok(Self {
            state,
            rk4: Rk4::new(len),
            friction: [StickSlip::default(); 2],
            time_s: 0.0,
            u_applied_v: 0.0,
            sensors,
            end_stop_hits: 0,
            reflex_history: ReflexHistory::default(),
            reflex_nm: 0.0,
            arm_sensor_rng: SplitMix64::new(model.p.arm.torque_sensor_seed),
            at_end_stop: false,
            friction_work_j: 0.0,
            last_step_friction_work_j: 0.0,
            model,
        })
    }

    pub fn params(&self) -> &PlantParams {
        &self.model.p
    }

    /// Back to the initial state: at rest and stuck, spool at 0, every node at the null pressure,
    /// time 0, sensor noise re-seeded.
    pub fn reset(&mut self) {
        self.state = self.model.initial_state();
        self.friction = [StickSlip::default(); 2];
        self.time_s = 0.0;
        self.u_applied_v = 0.0;
        self.sensors.reset();
        self.end_stop_hits = 0;
        self.reflex_history.clear();
        self.reflex_nm = 0.0;
        self.arm_sensor_rng = SplitMix64::new(self.model.p.arm.torque_sensor_seed);
        self.at_end_stop = false;
        self.friction_work_j = 0.0;
        self.last_step_friction_work_j = 0.0;
    }

    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Puts the joint at rest at the given angles (stuck), e.g. to start a test from a deflected
    /// spring. Positions of bodies that are held by the configuration stay at 0.
    pub fn place_at_rest(&mut self, q_act_rad: f64, q_load_rad: f64) {
        let l = self.model.layout;
        let s = self.model.p.actuator.half_stroke_rad;
        let (qa, ql) = match self.model.bodies() {
            Bodies::TwoBody => (q_act_rad.clamp(-s, s), q_load_rad),
            Bodies::ActuatorOnly => (q_act_rad.clamp(-s, s), 0.0),
            Bodies::Rigid => (q_load_rad.clamp(-s, s), q_load_rad.clamp(-s, s)),
            Bodies::None => (0.0, 0.0),
        };
        self.state[l.q_act()] = qa;
        self.state[l.q_load()] = ql;
        self.state[l.qd_act()] = 0.0;
        self.state[l.qd_load()] = 0.0;
        self.friction = [StickSlip::default(); 2];
        self.at_end_stop = false;
    }

    /// Integrates for `duration_s` with the valve command `u_v` held (zero-order hold), in fixed RK4
    /// steps of `integration.step_s` and, when `duration_s` is not a multiple of it, one shorter last
    /// step. The command is clamped to ±u_max.
    pub fn advance(&mut self, u_v: f64, duration_s: f64) -> Result<(), PlantError> {
        if !u_v.is_finite() {
            return Err(PlantError::NonFiniteCommand(u_v));
        }
        if !duration_s.is_finite() || duration_s < 0.0 {
            return Err(PlantError::BadDuration(duration_s));
        }
        let u_max = self.model.p.valve.u_max_v;
        let u = u_v.clamp(-u_max, u_max);
        self.u_applied_v = u;
        let h = self.model.p.integration.step_s;
        let ratio = duration_s / h;
        let nearest = ratio.round();
        let (full_steps, rest) = if (ratio - nearest).abs() < 1e-9 {
            (nearest as u64, 0.0)
        } else {
            (ratio.floor() as u64, duration_s - ratio.floor() * h)
        };
        let mut t = self.time_s;
        for _ in 0..full_steps {
            self.step(u, h, t);
            t += h;
        }
        if rest > 0.0 {
            self.step(u, rest, t);
        }
        self.time_s += duration_s;
        Ok(())
    }

    fn step(&mut self, u: f64, h: f64, t: f64) {
        if self.model.has_arm() {
            self.update_reflex(t);
        }
        let reflex = self.reflex_nm;
        let model = &self.model;
        let l = model.layout;
        let bodies = model.bodies();
        let breakaway = model.breakaway_torques();
        let moving: &[usize] = match bodies {
            Bodies::TwoBody => &[0, 1],
            Bodies::ActuatorOnly | Bodies::Rigid => &[0],
            Bodies::None => &[],
        };
        let drive = model.driving_torques(&self.state, model.muscle_torque(t, &self.state, reflex));
        for &b in moving {
            self.friction[b].before_step(drive[b], breakaway[b]);
        }

        // classical RK4 with the friction modes frozen. A sliding body whose velocity reverses
        // inside the step would feel the Coulomb/Stribeck part the old way after the reversal,
        // pushing along its motion (friction doing positive work): the reversal is located by
        // bisection, the step is integrated up to it, the body is stopped there and sticks or
        // slides the other way (decided by the driving torque at that instant), and the rest of
        // the step is integrated in the new mode.
        // (a body without Coulomb/Stribeck friction, T_s = 0, has nothing to point the wrong way)
        let velocity_index = [l.qd_act(), l.qd_load()];
        let reversed = |y: &[f64], fr: &[StickSlip; 2]| {
            let mut r = [false; 2];
            for &b in moving {
                r[b] = breakaway[b] > 0.0
                    && !fr[b].stuck
                    && y[velocity_index[b]] * fr[b].direction < 0.0;
            }
            r
        };
        let (mut t0, mut remaining, mut work) = (t, h, 0.0);
        for segment in 0..MAX_SEGMENTS_PER_STEP {
            let rk = &mut self.rk4;
            rk.saved.copy_from_slice(&self.state);
            let w = rk4_step(
                model,
                rk,
                &mut self.state,
                &self.friction,
                reflex,
                u,
                remaining,
                t0,
            );
            let mut reversing = reversed(&self.state, &self.friction);
            if !reversing.contains(&true) || segment + 1 == MAX_SEGMENTS_PER_STEP {
                work += w;
                break;
            }
            // lo: no body reversed yet; hi: one has (`reversing`: which)
            let (mut lo, mut hi) = (0.0, remaining);
            for _ in 0..REVERSAL_BISECTIONS {
                let mid = 0.5 * (lo + hi);
                self.state.copy_from_slice(&rk.saved);
                rk4_step(
                    model,
                    rk,
                    &mut self.state,
                    &self.friction,
                    reflex,
                    u,
                    mid,
                    t0,
                );
                let r = reversed(&self.state, &self.friction);
                if r.contains(&true) {
                    (hi, reversing) = (mid, r);
                } else {
                    lo = mid;
                }
            }
            self.state.copy_from_slice(&rk.saved);
            if lo > 0.0 {
                work += rk4_step(
                    model,
                    rk,
                    &mut self.state,
                    &self.friction,
                    reflex,
                    u,
                    lo,
                    t0,
                );
            }
            let y = &mut self.state;
            for &b in moving {
                if reversing[b] {
                    y[velocity_index[b]] = 0.0;
                    if bodies == Bodies::Rigid {
                        y[l.qd_load()] = 0.0;
                    }
                }
            }
            let drive = model.driving_torques(y, model.muscle_torque(t0 + lo, y, reflex));
            for &b in moving {
                if reversing[b] {
                    self.friction[b].stopped(drive[b], breakaway[b]);
                }
            }
            t0 += lo;
            remaining -= lo;
        }
        self.friction_work_j += work;
        self.last_step_friction_work_j = work;
        let y = &mut self.state;

        // slip → stick where the velocity reached zero and friction can hold the body
        let drive = model.driving_torques(y, model.muscle_torque(t + h, y, reflex));
        for &b in moving {
            if self.friction[b].after_step(y[velocity_index[b]], drive[b], breakaway[b]) {
                y[velocity_index[b]] = 0.0;
            }
        }

        // vane end stops at ±S: an inelastic stop
        if matches!(
            bodies,
            Bodies::TwoBody | Bodies::ActuatorOnly | Bodies::Rigid
        ) {
            let s = model.p.actuator.half_stroke_rad;
            let q = y[l.q_act()];
            if q.abs() > s {
                y[l.q_act()] = s.copysign(q);
                if y[l.qd_act()] * q > 0.0 {
                    y[l.qd_act()] = 0.0;
                }
                // an impact, not every step the vane is held pressed against the stop
                if !self.at_end_stop {
                    self.end_stop_hits += 1;
                }
                self.at_end_stop = true;
            } else if q.abs() < s {
                self.at_end_stop = false;
            }
        }
        if bodies == Bodies::Rigid {
            y[l.q_load()] = y[l.q_act()];
            y[l.qd_load()] = y[l.qd_act()];
        }
    }

    /// Records q̇ − q̇_eq at `t` and sets the reflex torque −G_v·(q̇ − q̇_eq)(t − τ_d) for the next
    /// step (held over the step).
    fn update_reflex(&mut self, t: f64) {
        let arm = &self.model.p.arm;
        let l = self.model.layout;
        let (_, qd_eq) = arm.equilibrium(t);
        let relative = self.state[l.qd_load()] - qd_eq;
        self.reflex_history
            .push(t, relative, arm.reflex_delay_s + 1.0e-3);
        let delayed = if arm.reflex_delay_s > 0.0 {
            self.reflex_history.at(t - arm.reflex_delay_s)
        } else {
            relative
        };
        self.reflex_nm = -arm.reflex_velocity_gain_nm_s_per_rad * delayed;
    }

    /// With `load: arm`, the forearm's true signals now: equilibrium, intrinsic and reflex torques and
    /// the interaction torque τ_int = J_arm·q̈ − τ_muscle of the cuff on the arm. `None` otherwise.
    pub fn arm_outputs(&self) -> Option<ArmOutputs> {
        let m = &self.model;
        if !m.has_arm() {
            return None;
        }
        let l = m.layout;
        let y = &self.state;
        let t = self.time_s;
        let mut dy = vec![0.0; l.len()];
        m.derivatives(
            t,
            y,
            self.u_applied_v,
            &self.friction,
            self.reflex_nm,
            &mut dy,
        );
        let (q_eq, qd_eq) = m.p.arm.equilibrium(t);
        let intrinsic =
            m.p.arm
                .intrinsic_torque_nm(t, y[l.q_load()], y[l.qd_load()]);
        let reflex = self.reflex_nm;
        Some(ArmOutputs {
            equilibrium_rad: q_eq,
            equilibrium_velocity_rad_s: qd_eq,
            intrinsic_torque_nm: intrinsic,
            reflex_torque_nm: reflex,
            interaction_torque_nm: m.p.arm.inertia_kg_m2 * dy[l.qd_load()] - intrinsic - reflex,
        })
    }

    /// What the cuff's interaction-torque sensor reads now (seeded noise, then quantisation);
    /// `None` without the arm. Call once per controller period.
    pub fn measure_interaction_torque_nm(&mut self) -> Option<f64> {
        let truth = self.arm_outputs()?.interaction_torque_nm;
        let arm = &self.model.p.arm;
        let noise = if arm.torque_sensor_noise_sd_nm > 0.0 {
            arm.torque_sensor_noise_sd_nm * self.arm_sensor_rng.next_gaussian()
        } else {
            0.0
        };
        Some(quantise(truth + noise, arm.torque_sensor_resolution_nm))
    }

    /// The true signals now.
    pub fn outputs(&self) -> PlantOutputs {
        let m = &self.model;
        let l = m.layout;
        let y = &self.state;
        let flows = m.valve_flows(y);
        let min_pressure_pa = y[l.hose_a_p()..l.hose_a_p() + l.n]
            .iter()
            .chain(&y[l.hose_b_p()..l.hose_b_p() + l.n])
            .chain(&y[l.chamber_a()..=l.chamber_b()])
            .cloned()
            .fold(f64::INFINITY, f64::min);
        PlantOutputs {
            time_s: self.time_s,
            u_v: self.u_applied_v,
            spool_position_m: y[Layout::SPOOL_X],
            spool_velocity_m_s: y[Layout::SPOOL_V],
            valve_flow_a_m3_s: flows.q_a_m3_s,
            valve_flow_b_m3_s: flows.q_b_m3_s,
            port_pressure_a_pa: y[l.hose_a_p()],
            port_pressure_b_pa: y[l.hose_b_p()],
            chamber_pressure_a_pa: y[l.chamber_a()],
            chamber_pressure_b_pa: y[l.chamber_b()],
            supply_pressure_pa: m.p.supply_pressure_pa,
            q_act_rad: y[l.q_act()],
            qd_act_rad_s: y[l.qd_act()],
            q_load_rad: y[l.q_load()],
            qd_load_rad_s: y[l.qd_load()],
            torque_act_nm: m.actuator_torque(y),
            torque_spring_nm: m.spring_torque(y),
            min_pressure_pa,
            cavitation: min_pressure_pa < m.p.tank_pressure_pa,
            actuator_stuck: self.friction[0].stuck,
            load_stuck: self.friction[1].stuck,
        }
    }

    /// What the sensors read now (encoders, chamber pressure sensors, spring torque from the
    /// encoders, velocity by backward difference since the previous call). Call once per
    /// controller period.
    pub fn measure(&mut self) -> Measurement {
        let out = self.outputs();
        self.sensors.measure(&out)
    }

    /// Number of stick → slip transitions of [actuator (or rigid body), load] since the start.
    pub fn breakaways(&self) -> [u64; 2] {
        [self.friction[0].breakaways, self.friction[1].breakaways]
    }

    /// Work the friction torques did on the bodies since the start (or reset), J: never positive,
    /// friction only dissipates. [`Self::last_step_friction_work_j`] is the last integration
    /// step's share.
    pub fn friction_work_j(&self) -> f64 {
        self.friction_work_j
    }

    /// Work of the friction torques over the last integration step, J (≤ 0).
    pub fn last_step_friction_work_j(&self) -> f64 {
        self.last_step_friction_work_j
    }

    /// Number of arrivals at a vane end stop (impacts) since the start; resting against a stop counts
    /// once.
    pub fn end_stop_hits(&self) -> u64 {
        self.end_stop_hits
    }

    /// Pressures of hose nodes [line A, line B], valve end first (for tests and recording).
    pub fn hose_pressures_pa(&self) -> (&[f64], &[f64]) {
        let l = self.model.layout;
        (
            &self.state[l.hose_a_p()..l.hose_a_p() + l.n],
            &self.state[l.hose_b_p()..l.hose_b_p() + l.n],
        )
    }

    /// Fluid stored in line A and chamber A as volume at zero gauge pressure Σ (V/β)·p plus the
    /// hose flow states, for mass-balance checks. Linear compressibility, as the model.
    pub fn stored_volume_a_m3(&self) -> f64 {
        let m = &self.model;
        let l = m.layout;
        let a = &m.p.actuator;
        let (pa, _) = self.hose_pressures_pa();
        let hose: f64 = pa.iter().map(|p| m.seg_capacitance * p).sum();
        let volume_a = a.displacement_m3_per_rad * (a.half_stroke_rad + self.state[l.q_act()])
            + a.dead_volume_m3;
        hose + volume_a / m.p.fluid.bulk_modulus_pa * self.state[l.chamber_a()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{LoadCondition, Mechanics};

    /// SEHA with a light vane (J_act = 1e-5 kg·m²) near the end stop, driven for 0.1 s; `step_s`
    /// is forced past validation. Returns the largest |chamber pressure| seen. The vane has no
    /// Coulomb/Stribeck friction: a reversal inside a step is then not located and split (which
    /// integrates the oscillating vane in shorter pieces and can hide the instability), so the
    /// step size alone decides.
    fn light_vane_near_the_stop(step_s: f64) -> f64 {
        let mut p = PlantParams {
            mechanics: Mechanics::Seha,
            load: LoadCondition::Free,
            ..PlantParams::default()
        };
        p.actuator.inertia_kg_m2 = 1.0e-5;
        p.actuator.friction.static_torque_nm = 0.0;
        p.actuator.friction.coulomb_torque_nm = 0.0;
        p.integration.step_s = 2.0e-5;
        let mut plant = Plant::new(p).unwrap();
        plant.model.p.integration.step_s = step_s;
        plant.place_at_rest(1.35, 1.35);
        let mut peak: f64 = 0.0;
        for k in 0..100 {
            let u = if k % 20 < 10 { 2.0 } else { -2.0 };
            plant.advance(u, 1.0e-3).unwrap();
            let o = plant.outputs();
            let m = o
                .chamber_pressure_a_pa
                .abs()
                .max(o.chamber_pressure_b_pa.abs());
            if !m.is_finite() {
                return f64::INFINITY;
            }
            peak = peak.max(m);
        }
        peak
    }

    #[test]
    fn the_light_vane_the_step_check_refuses_really_goes_unstable() {
        let refused = light_vane_near_the_stop(1.0e-4);
        let accepted = light_vane_near_the_stop(2.0e-5);
        println!("peak chamber pressure: step 1e-4 s (refused) {refused:.3e} Pa, step 2e-5 s (accepted) {accepted:.3e} Pa");
        // supply pressure is 7 MPa: the refused step produces pressures far beyond it
        assert!(accepted < 1.0e7, "{accepted}");
        assert!(refused > 5.0e7, "{refused}");
    }
}
