//! Plant parameters: one field per entry of the reference table in `shared/design/plant-model.md`,
//! unit in the name. The `Default` is the reference parameter set. The serde layout is the
//! `ros__parameters` mapping of `params/plant_sim.yaml` (nested groups become dotted ROS names such as
//! `valve.underlap_m`).

pub use crate::arm::ArmParams;
pub use crate::param_error::ParamError;
use limbact_param_doc::ParamDoc;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// SEHA: actuator and load are two bodies joined by the torsion spring. Rigid: one body (MB controller).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ParamDoc)]
#[serde(rename_all = "lowercase")]
pub enum Mechanics {
    Seha,
    Rigid,
}

/// Free: the load moves. Blocked: q_load held at 0 (and, for rigid mechanics, q_act too). Arm: the
/// load moves with a human forearm strapped to it (group `arm`, [`crate::arm`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ParamDoc)]
#[serde(rename_all = "lowercase")]
pub enum LoadCondition {
    Free,
    Blocked,
    Arm,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct FluidParams {
    /// ρ, oil density
    #[param(unit = "kg/m³")]
    pub density_kg_m3: f64,
    /// μ, dynamic viscosity of the oil
    #[param(unit = "Pa·s")]
    pub viscosity_pa_s: f64,
    /// β_eff, oil bulk modulus reduced by hose wall compliance
    #[param(unit = "Pa")]
    pub bulk_modulus_pa: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct ValveParams {
    /// K_ux, spool position per volt of input
    #[param(unit = "m/V")]
    pub gain_m_per_v: f64,
    /// u_max, largest valve input; the spool stroke in the flow law is ±K_ux·u_max
    #[param(unit = "V")]
    pub u_max_v: f64,
    /// natural frequency of the built-in spool loop (2nd-order low-pass)
    #[param(unit = "Hz")]
    pub spool_natural_frequency_hz: f64,
    /// damping ratio of the built-in spool loop
    #[param(min = 0.0, max = 10.0)]
    pub spool_damping_ratio: f64,
    /// h, port opening height (eq. 7)
    #[param(unit = "m")]
    pub port_height_m: f64,
    /// C_d, discharge coefficient of the ports (eq. 7)
    #[param(min = 0.0, max = 1.0)]
    pub discharge_coefficient: f64,
    /// d_1..d_4 (eqs. 3–6), underlaps of P→A, A→T, B→T, P→B; positive = open at x_v = 0
    #[param(unit = "m")]
    pub underlap_m: [f64; 4],
    /// p_lam, half-width of the laminar region of the regularised orifice root
    #[param(unit = "Pa")]
    pub laminar_pressure_pa: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionParams {
    /// T_s, breakaway (static) torque of the Stribeck law (eq. 13)
    #[param(unit = "N·m")]
    pub static_torque_nm: f64,
    /// T_c, Coulomb torque (eq. 13)
    #[param(unit = "N·m")]
    pub coulomb_torque_nm: f64,
    /// q̇_s, Stribeck velocity (eq. 13)
    #[param(unit = "rad/s")]
    pub stribeck_velocity_rad_s: f64,
    /// f_v, viscous friction coefficient (eq. 13)
    #[param(unit = "N·m·s/rad")]
    pub viscous_nm_s_per_rad: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorParams {
    /// V_r, volume the vane displaces per radian
    #[param(unit = "m³/rad")]
    pub displacement_m3_per_rad: f64,
    /// S, half stroke; the vane end stops are at ±S
    #[param(unit = "rad", min = 0.0, max = PI)]
    pub half_stroke_rad: f64,
    /// K_L, internal leakage coefficient across the vane (eqs. 8–9)
    #[param(unit = "m³/(s·Pa)")]
    pub leakage_m3_per_s_pa: f64,
    /// V_dead, dead volume of each chamber
    #[param(unit = "m³")]
    pub dead_volume_m3: f64,
    /// J_act, inertia of vane and shaft
    #[param(unit = "kg·m²")]
    pub inertia_kg_m2: f64,
    /// Stribeck friction of the vane actuator (eq. 13)
    pub friction: FrictionParams,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct HoseParams {
    /// length of each hose (A and B are equal)
    #[param(unit = "m")]
    pub length_m: f64,
    /// inner diameter of each hose
    #[param(unit = "m")]
    pub bore_m: f64,
    /// n_seg, lumped segments per hose
    #[param(min = 1, max = 256)]
    pub segments: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct LoadBodyParams {
    /// J_load, exoskeleton and human forearm about the elbow
    #[param(unit = "kg·m²")]
    pub inertia_kg_m2: f64,
    /// Stribeck friction of the load (eq. 13)
    pub friction: FrictionParams,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct SpringParams {
    /// k, stiffness of the SEHA torsion spring
    #[param(unit = "N·m/rad")]
    pub stiffness_nm_per_rad: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// counts per revolution of the encoders on q_act and q_load (2^16)
    pub encoder_counts_per_rev: u64,
    /// resolution of the chamber pressure sensors; 0 = not quantised
    #[param(unit = "Pa")]
    pub pressure_resolution_pa: f64,
    /// seeded Gaussian sensor noise on or off (off by default); applied at the next reset
    #[param(live)]
    pub noise_enabled: bool,
    /// seed of the sensor noise (the same seed gives the same noise)
    pub noise_seed: u64,
    /// standard deviation of the encoder noise
    #[param(unit = "rad")]
    pub encoder_noise_sd_rad: f64,
    /// standard deviation of the pressure sensor noise
    #[param(unit = "Pa")]
    pub pressure_noise_sd_pa: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct IntegrationParams {
    /// step of the fixed-step RK4 integration (at most one controller period)
    #[param(unit = "s")]
    pub step_s: f64,
}

/// Everything the plant needs. `PlantParams::default()` is the reference set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ParamDoc)]
#[serde(deny_unknown_fields, default)]
pub struct PlantParams {
    /// seha (two bodies and the torsion spring) or rigid (one body, for the MB controller); applied at the next reset
    #[param(live)]
    pub mechanics: Mechanics,
    /// free, blocked (q_load held at 0; rigid: both held) or arm (a human forearm strapped to the
    /// load, group arm); applied at the next reset
    #[param(live)]
    pub load: LoadCondition,
    /// P_S, supply (accumulator) pressure, gauge
    #[param(unit = "Pa")]
    pub supply_pressure_pa: f64,
    /// P_T, tank pressure, gauge
    #[param(unit = "Pa")]
    pub tank_pressure_pa: f64,
    /// the hydraulic oil
    pub fluid: FluidParams,
    /// the proportional valve
    pub valve: ValveParams,
    /// the rotary vane actuator
    pub actuator: ActuatorParams,
    /// each of the two hoses between valve and actuator
    pub hose: HoseParams,
    /// the load: exoskeleton and forearm
    pub load_body: LoadBodyParams,
    /// the SEHA torsion spring between actuator and load
    pub spring: SpringParams,
    /// the sensors
    pub sensors: SensorParams,
    /// the numerical integration
    pub integration: IntegrationParams,
    /// the human forearm of load: arm (docs/diagnostic-measurement.md; ignored otherwise); applied
    /// at the next reset
    #[param(live)]
    pub arm: ArmParams,
}

impl Default for FluidParams {
    fn default() -> Self {
        Self {
            density_kg_m3: 870.0,
            viscosity_pa_s: 0.028,
            bulk_modulus_pa: 2.2e8,
        }
    }
}
impl Default for ValveParams {
    fn default() -> Self {
        Self {
            gain_m_per_v: 5.0e-5,
            u_max_v: 10.0,
            spool_natural_frequency_hz: 300.0,
            spool_damping_ratio: 0.7,
            port_height_m: 3.0e-3,
            discharge_coefficient: 0.61,
            underlap_m: [5.0e-6; 4],
            laminar_pressure_pa: 1.0e4,
        }
    }
}
impl FrictionParams {
    pub fn actuator_reference() -> Self {
        Self {
            static_torque_nm: 3.0,
            coulomb_torque_nm: 2.0,
            stribeck_velocity_rad_s: 0.05,
            viscous_nm_s_per_rad: 0.10,
        }
    }
    pub fn load_reference() -> Self {
        Self {
            static_torque_nm: 0.5,
            coulomb_torque_nm: 0.3,
            stribeck_velocity_rad_s: 0.05,
            viscous_nm_s_per_rad: 0.02,
        }
    }
    /// Friction of the rigid body: the two frictions summed (plant-model.md, Mechanics).
    pub fn summed(&self, other: &Self) -> SummedFriction {
        SummedFriction {
            parts: [self.clone(), other.clone()],
        }
    }
}
impl Default for FrictionParams {
    fn default() -> Self {
        Self::actuator_reference()
    }
}
/// Two Stribeck laws acting on the same body.
#[derive(Debug, Clone, PartialEq)]
pub struct SummedFriction {
    pub parts: [FrictionParams; 2],
}
impl Default for ActuatorParams {
    fn default() -> Self {
        Self {
            displacement_m3_per_rad: 1.0e-5,
            half_stroke_rad: 1.4,
            leakage_m3_per_s_pa: 2.0e-13,
            dead_volume_m3: 2.0e-6,
            inertia_kg_m2: 2.0e-3,
            friction: FrictionParams::actuator_reference(),
        }
    }
}
impl Default for HoseParams {
    fn default() -> Self {
        Self {
            length_m: 4.0,
            bore_m: 4.0e-3,
            segments: 8,
        }
    }
}
impl Default for LoadBodyParams {
    fn default() -> Self {
        Self {
            inertia_kg_m2: 0.10,
            friction: FrictionParams::load_reference(),
        }
    }
}
impl Default for SpringParams {
    fn default() -> Self {
        Self {
            stiffness_nm_per_rad: 250.0,
        }
    }
}
impl Default for SensorParams {
    fn default() -> Self {
        Self {
            encoder_counts_per_rev: 1 << 16,
            pressure_resolution_pa: 1.0e3,
            noise_enabled: false,
            noise_seed: 1,
            encoder_noise_sd_rad: 2.0 * PI / 65536.0,
            pressure_noise_sd_pa: 2.0e3,
        }
    }
}
impl Default for IntegrationParams {
    fn default() -> Self {
        Self { step_s: 1.0e-4 }
    }
}
impl Default for PlantParams {
    fn default() -> Self {
        Self {
            mechanics: Mechanics::Seha,
            load: LoadCondition::Blocked,
            supply_pressure_pa: 7.0e6,
            tank_pressure_pa: 0.0,
            fluid: FluidParams::default(),
            valve: ValveParams::default(),
            actuator: ActuatorParams::default(),
            hose: HoseParams::default(),
            load_body: LoadBodyParams::default(),
            spring: SpringParams::default(),
            sensors: SensorParams::default(),
            integration: IntegrationParams::default(),
            arm: ArmParams::default(),
        }
    }
}

fn err(field: &str, reason: impl Into<String>) -> ParamError {
    ParamError {
        field: field.to_string(),
        reason: reason.into(),
    }
}

fn finite(field: &str, v: f64) -> Result<f64, ParamError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(err(field, format!("must be a finite number, got {v}")))
    }
}

fn positive(field: &str, v: f64) -> Result<(), ParamError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(err(field, format!("must be > 0, got {v}")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ParamError> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(err(field, format!("must be ≥ 0, got {v}")))
    }
}

impl FrictionParams {
    pub fn validate(&self, group: &str) -> Result<(), ParamError> {
        let f = |n: &str| format!("{group}.friction.{n}");
        non_negative(&f("coulomb_torque_nm"), self.coulomb_torque_nm)?;
        non_negative(&f("static_torque_nm"), self.static_torque_nm)?;
        if self.static_torque_nm < self.coulomb_torque_nm {
            return Err(err(
                &f("static_torque_nm"),
                format!(
                    "breakaway torque {} must be ≥ coulomb_torque_nm {}",
                    self.static_torque_nm, self.coulomb_torque_nm
                ),
            ));
        }
        positive(&f("stribeck_velocity_rad_s"), self.stribeck_velocity_rad_s)?;
        non_negative(&f("viscous_nm_s_per_rad"), self.viscous_nm_s_per_rad)
    }
}

/// RK4's stability interval on the negative real axis is about 2.785; keep a margin.
pub const RK4_STABILITY_LIMIT: f64 = 2.7;

impl PlantParams {
    /// Checks every field; the first problem found is returned with its dotted name.
    pub fn validate(&self) -> Result<(), ParamError> {
        finite("supply_pressure_pa", self.supply_pressure_pa)?;
        finite("tank_pressure_pa", self.tank_pressure_pa)?;
        if self.supply_pressure_pa <= self.tank_pressure_pa {
            return Err(err(
                "supply_pressure_pa",
                format!(
                    "must exceed tank_pressure_pa ({} ≤ {})",
                    self.supply_pressure_pa, self.tank_pressure_pa
                ),
            ));
        }
        positive("fluid.density_kg_m3", self.fluid.density_kg_m3)?;
        positive("fluid.viscosity_pa_s", self.fluid.viscosity_pa_s)?;
        positive("fluid.bulk_modulus_pa", self.fluid.bulk_modulus_pa)?;

        let v = &self.valve;
        positive("valve.gain_m_per_v", v.gain_m_per_v)?;
        positive("valve.u_max_v", v.u_max_v)?;
        positive(
            "valve.spool_natural_frequency_hz",
            v.spool_natural_frequency_hz,
        )?;
        positive("valve.spool_damping_ratio", v.spool_damping_ratio)?;
        positive("valve.port_height_m", v.port_height_m)?;
        positive("valve.discharge_coefficient", v.discharge_coefficient)?;
        if v.discharge_coefficient > 1.0 {
            return Err(err(
                "valve.discharge_coefficient",
                format!("must be ≤ 1, got {}", v.discharge_coefficient),
            ));
        }
        positive("valve.laminar_pressure_pa", v.laminar_pressure_pa)?;
        let stroke_m = v.gain_m_per_v * v.u_max_v;
        for (i, d) in v.underlap_m.iter().enumerate() {
            let field = format!("valve.underlap_m[{i}]");
            finite(&field, *d)?;
            // Port i opens at x_v = −d_i (eqs. 3, 5) or x_v = d_i (eqs. 4, 6); an overlap as large as
            // the stroke means the port can never open.
            if *d <= -stroke_m {
                return Err(err(
                    &field,
                    format!("d_{} = {d} m is an overlap of at least the spool stroke {stroke_m} m: the port could never open", i + 1),
                ));
            }
        }

        let a = &self.actuator;
        positive(
            "actuator.displacement_m3_per_rad",
            a.displacement_m3_per_rad,
        )?;
        positive("actuator.half_stroke_rad", a.half_stroke_rad)?;
        if a.half_stroke_rad >= PI {
            return Err(err(
                "actuator.half_stroke_rad",
                format!(
                    "a rotary vane cannot exceed ±π rad, got {}",
                    a.half_stroke_rad
                ),
            ));
        }
        non_negative("actuator.leakage_m3_per_s_pa", a.leakage_m3_per_s_pa)?;
        positive("actuator.dead_volume_m3", a.dead_volume_m3)?;
        positive("actuator.inertia_kg_m2", a.inertia_kg_m2)?;
        a.friction.validate("actuator")?;

        positive("hose.length_m", self.hose.length_m)?;
        positive("hose.bore_m", self.hose.bore_m)?;
        if !(1..=256).contains(&self.hose.segments) {
            return Err(err(
                "hose.segments",
                format!("must be in 1..=256, got {}", self.hose.segments),
            ));
        }
        positive("load_body.inertia_kg_m2", self.load_body.inertia_kg_m2)?;
        self.load_body.friction.validate("load_body")?;
        positive(
            "spring.stiffness_nm_per_rad",
            self.spring.stiffness_nm_per_rad,
        )?;

        let s = &self.sensors;
        if s.encoder_counts_per_rev < 2 {
            return Err(err(
                "sensors.encoder_counts_per_rev",
                format!("must be ≥ 2, got {}", s.encoder_counts_per_rev),
            ));
        }
        non_negative("sensors.pressure_resolution_pa", s.pressure_resolution_pa)?;
        non_negative("sensors.encoder_noise_sd_rad", s.encoder_noise_sd_rad)?;
        non_negative("sensors.pressure_noise_sd_pa", s.pressure_noise_sd_pa)?;

        self.arm.validate()?;

        positive("integration.step_s", self.integration.step_s)?;
        if self.integration.step_s > 1.0e-3 {
            return Err(err(
                "integration.step_s",
                format!(
                    "must be ≤ 1e-3 s (one controller period), got {}",
                    self.integration.step_s
                ),
            ));
        }
        let (mode, lambda) = self.stiffest_mode();
        if self.integration.step_s * lambda > RK4_STABILITY_LIMIT {
            return Err(err(
                "integration.step_s",
                format!(
                    "{} s is unstable for RK4: the {mode} mode is at ≈ {:.3e} 1/s (with {} hose segments, J_act {} kg·m²); use ≤ {:.2e} s",
                    self.integration.step_s,
                    lambda,
                    self.hose.segments,
                    self.actuator.inertia_kg_m2,
                    RK4_STABILITY_LIMIT / lambda
                ),
            ));
        }
        Ok(())
    }

    /// K_c = h·C_d·√(2/ρ) (eq. 7).
    pub fn orifice_coefficient(&self) -> f64 {
        self.valve.port_height_m
            * self.valve.discharge_coefficient
            * (2.0 / self.fluid.density_kg_m3).sqrt()
    }

    /// Spool stroke limit ±K_ux·u_max.
    pub fn spool_stroke_m(&self) -> f64 {
        self.valve.gain_m_per_v * self.valve.u_max_v
    }

    pub fn hose_cross_section_m2(&self) -> f64 {
        PI * self.hose.bore_m * self.hose.bore_m / 4.0
    }

    /// Volume of one whole hose.
    pub fn hose_volume_m3(&self) -> f64 {
        self.hose_cross_section_m2() * self.hose.length_m
    }

    /// √(β_eff/ρ)
    pub fn wave_speed_m_s(&self) -> f64 {
        (self.fluid.bulk_modulus_pa / self.fluid.density_kg_m3).sqrt()
    }

    /// The symmetric null pressure (P_S + P_T)/2 of the initial state.
    pub fn null_pressure_pa(&self) -> f64 {
        0.5 * (self.supply_pressure_pa + self.tank_pressure_pa)
    }

    /// Fastest rate |λ| of the model, for the RK4 step check: the largest of [`Self::stiff_modes`].
    pub fn stiffest_eigenvalue_estimate_per_s(&self) -> f64 {
        self.stiffest_mode().1
    }

    /// The stiff mode that limits the RK4 step, with its name.
    pub fn stiffest_mode(&self) -> (&'static str, f64) {
        self.stiff_modes()
            .into_iter()
            .fold(("none", 0.0), |a, b| if b.1 > a.1 { b } else { a })
    }

    /// Estimates of |λ| (1/s) of every fast mode of the model, each at its worst operating point:
    /// - `orifice`: the laminar slope (1.25/√p_lam per unit conductance) of a fully open port
    ///   discharging into the first hose node (real);
    /// - `hose LC`: the highest mode of the lumped line, 2/√(L_seg·C_seg) (imaginary);
    /// - `vane`: the vane inertia on the chambers' oil springs with the vane at an end stop,
    ///   √(β·V_r²·(1/V_dead + 1/(V_dead + 2·S·V_r))/J_act) (eqs. 8–10);
    /// - `chamber node`: the smallest chamber (V_dead) between the last hose inertance and the vane,
    ///   √(β/V_dead·(1/L_seg + V_r²/J_act));
    /// - `spool`: ω_s (complex pair) or the fast real root ω_s·(ζ + √(ζ² − 1)) when overdamped;
    /// - `spring`: √(k·(1/J_act + 1/J_load)) (eqs. 14–15);
    /// - `viscous`: f_v/J of each body.
    pub fn stiff_modes(&self) -> Vec<(&'static str, f64)> {
        let beta = self.fluid.bulk_modulus_pa;
        let n = self.hose.segments.max(1) as f64;
        let seg_capacitance = self.hose_volume_m3() / n / beta;
        let d_max = self
            .valve
            .underlap_m
            .iter()
            .cloned()
            .fold(0.0_f64, f64::max);
        let conductance = self.orifice_coefficient() * (self.spool_stroke_m() + d_max);
        let laminar_slope = 1.25 / self.valve.laminar_pressure_pa.sqrt();
        let orifice_rate = conductance * laminar_slope / seg_capacitance;
        let inertance =
            self.fluid.density_kg_m3 * self.hose.length_m / n / self.hose_cross_section_m2();
        let lc_rate = 2.0 / (inertance * seg_capacitance).sqrt();
        let a = &self.actuator;
        let vr2 = a.displacement_m3_per_rad * a.displacement_m3_per_rad;
        let v_min = a.dead_volume_m3;
        let v_max = a.dead_volume_m3 + 2.0 * a.half_stroke_rad * a.displacement_m3_per_rad;
        let vane = (beta * vr2 * (1.0 / v_min + 1.0 / v_max) / a.inertia_kg_m2).sqrt();
        let chamber_node = (beta / v_min * (1.0 / inertance + vr2 / a.inertia_kg_m2)).sqrt();
        let w = 2.0 * PI * self.valve.spool_natural_frequency_hz;
        let z = self.valve.spool_damping_ratio;
        let spool = w * (z + (z * z - 1.0).max(0.0).sqrt()).max(1.0);
        let j_load = self.load_body.inertia_kg_m2;
        let spring =
            (self.spring.stiffness_nm_per_rad * (1.0 / a.inertia_kg_m2 + 1.0 / j_load)).sqrt();
        let viscous = (a.friction.viscous_nm_s_per_rad / a.inertia_kg_m2)
            .max(self.load_body.friction.viscous_nm_s_per_rad / j_load);
        vec![
            ("orifice", orifice_rate),
            ("hose LC", lc_rate),
            ("vane", vane),
            ("chamber node", chamber_node),
            ("spool", spool),
            ("spring", spring),
            ("viscous", viscous),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_set_is_valid_and_matches_the_table() {
        let p = PlantParams::default();
        p.validate().unwrap();
        assert!((p.orifice_coefficient() - 8.77e-5).abs() < 0.01e-5);
        assert!((p.wave_speed_m_s() - 503.0).abs() < 1.0);
        assert!((p.hose_volume_m3() - 50.3e-6).abs() < 0.1e-6);
        assert!((p.hose.length_m / p.wave_speed_m_s() - 7.95e-3).abs() < 0.02e-3);
    }

    #[test]
    fn invalid_values_are_refused_naming_the_field() {
        let mut p = PlantParams::default();
        p.fluid.bulk_modulus_pa = f64::NAN;
        assert_eq!(p.validate().unwrap_err().field, "fluid.bulk_modulus_pa");
        let mut p = PlantParams::default();
        p.actuator.inertia_kg_m2 = 0.0;
        assert_eq!(p.validate().unwrap_err().field, "actuator.inertia_kg_m2");
        let mut p = PlantParams::default();
        p.valve.underlap_m[2] = -1.0e-3;
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "valve.underlap_m[2]");
        assert!(e.reason.contains("never open"), "{e}");
        let mut p = PlantParams::default();
        p.load_body.friction.static_torque_nm = 0.1;
        assert_eq!(
            p.validate().unwrap_err().field,
            "load_body.friction.static_torque_nm"
        );
        let p = PlantParams {
            supply_pressure_pa: -1.0,
            ..PlantParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "supply_pressure_pa");
        let mut p = PlantParams::default();
        p.hose.segments = 0;
        assert_eq!(p.validate().unwrap_err().field, "hose.segments");
    }

    #[test]
    fn too_large_a_step_for_the_segment_count_is_refused() {
        let mut p = PlantParams::default();
        p.hose.segments = 16;
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "integration.step_s");
        p.integration.step_s = 5.0e-5;
        p.validate().unwrap();
        p.hose.segments = 8;
        p.integration.step_s = 1.0e-4;
        p.validate().unwrap();
    }

    #[test]
    fn a_small_actuator_inertia_is_refused_for_the_vane_mode() {
        // J_act = 1e-5 kg·m²: the vane on the dead volume's oil spring is at ≈ 3.4e4 1/s, so the
        // reference step of 1e-4 s gives h·|λ| ≈ 3.4 > 2.7 (the hose modes alone pass)
        let mut p = PlantParams::default();
        p.actuator.inertia_kg_m2 = 1.0e-5;
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, "integration.step_s");
        assert!(
            e.reason.contains("vane") || e.reason.contains("chamber node"),
            "{e}"
        );
        let (mode, rate) = p.stiffest_mode();
        println!("J_act 1e-5: stiffest mode {mode} at {rate:.3e} 1/s");
        // a step that resolves it is accepted
        p.integration.step_s = 2.0e-5;
        p.validate().unwrap();
        // the reference set: the orifice limits, every mode is listed
        let p = PlantParams::default();
        let modes = p.stiff_modes();
        for name in [
            "orifice",
            "hose LC",
            "vane",
            "chamber node",
            "spool",
            "spring",
            "viscous",
        ] {
            assert!(modes.iter().any(|m| m.0 == name), "{name}");
        }
        assert_eq!(p.stiffest_mode().0, "orifice");
        let vane = modes.iter().find(|m| m.0 == "vane").unwrap().1;
        assert!((vane - 2.42e3).abs() < 0.01e3, "{vane}");
    }
}
