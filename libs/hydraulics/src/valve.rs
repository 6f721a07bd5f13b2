//! The 4/3 proportional valve: spool loop and the orifice flow law (eqs. 1–7).

/// The orifice root √Δp, regularised so that reverse flow and the zero crossing are smooth
/// (plant-model.md): `sign(Δp)·√|Δp|` for |Δp| ≥ p_lam, below it the odd cubic
/// `√p_lam·(1.25 r − 0.25 r³)` with `r = Δp/p_lam`; value and slope match at |Δp| = p_lam.
#[inline]
pub fn regularised_root(delta_p_pa: f64, laminar_pressure_pa: f64) -> f64 {
    if delta_p_pa.abs() >= laminar_pressure_pa {
        delta_p_pa.signum() * delta_p_pa.abs().sqrt()
    } else {
        let r = delta_p_pa / laminar_pressure_pa;
        laminar_pressure_pa.sqrt() * (1.25 * r - 0.25 * r * r * r)
    }
}

/// The four port conductances K_v,1..4(x_v) (eqs. 3–6), in m³/(s·√Pa):
/// P→A and B→T open with positive x_v, A→T and P→B with negative x_v; `underlap_m[i]` = d_{i+1}.
#[inline]
pub fn port_conductances(
    spool_position_m: f64,
    orifice_coefficient: f64,
    underlap_m: &[f64; 4],
) -> [f64; 4] {
    let x = spool_position_m;
    let kc = orifice_coefficient;
    let [d1, d2, d3, d4] = *underlap_m;
    [
        if x >= -d1 { kc * (x + d1) } else { 0.0 }, // eq. 3, P → A
        if x <= d2 { kc * (d2 - x) } else { 0.0 },  // eq. 4, A → T
        if x >= -d3 { kc * (x + d3) } else { 0.0 }, // eq. 5, B → T
        if x <= d4 { kc * (d4 - x) } else { 0.0 },  // eq. 6, P → B
    ]
}

/// Geometry and fluid constants of the flow law, precomputed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveFlowLaw {
    /// K_c (eq. 7)
    pub orifice_coefficient: f64,
    pub underlap_m: [f64; 4],
    /// the spool position is limited to ±stroke in the flow law
    pub stroke_m: f64,
    pub laminar_pressure_pa: f64,
    pub supply_pressure_pa: f64,
    pub tank_pressure_pa: f64,
}

/// Flows of the valve at its two ports, m³/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ValveFlows {
    /// Q_A, into line A (eq. 1)
    pub q_a_m3_s: f64,
    /// Q_B, out of line B towards tank (eq. 2; it enters eq. 9 with a minus sign)
    pub q_b_m3_s: f64,
}

impl ValveFlowLaw {
    /// Q_A and Q_B at the valve-port pressures `p_a_pa`, `p_b_pa` (eqs. 1–2).
    #[inline]
    pub fn flows(&self, spool_position_m: f64, p_a_pa: f64, p_b_pa: f64) -> ValveFlows {
        let x = spool_position_m.clamp(-self.stroke_m, self.stroke_m);
        let [k1, k2, k3, k4] = port_conductances(x, self.orifice_coefficient, &self.underlap_m);
        let root = |dp: f64| regularised_root(dp, self.laminar_pressure_pa);
        let (ps, pt) = (self.supply_pressure_pa, self.tank_pressure_pa);
        ValveFlows {
            q_a_m3_s: k1 * root(ps - p_a_pa) - k2 * root(p_a_pa - pt), // eq. 1
            q_b_m3_s: k3 * root(p_b_pa - pt) - k4 * root(ps - p_b_pa), // eq. 2
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regularised_root_is_continuous_and_smooth_at_the_laminar_edge() {
        let p_lam = 1.0e4;
        for sign in [1.0, -1.0] {
            let below = regularised_root(sign * (p_lam - 1e-6), p_lam);
            let above = regularised_root(sign * (p_lam + 1e-6), p_lam);
            assert!((below - above).abs() < 1e-6);
            let h = 1e-3;
            let slope_below = (regularised_root(sign * (p_lam - h), p_lam)
                - regularised_root(sign * (p_lam - 2.0 * h), p_lam))
                / h;
            let slope_above = (regularised_root(sign * (p_lam + 2.0 * h), p_lam)
                - regularised_root(sign * (p_lam + h), p_lam))
                / h;
            assert!((slope_below - slope_above).abs() / slope_above.abs() < 1e-4);
        }
        assert_eq!(regularised_root(0.0, p_lam), 0.0);
        assert_eq!(regularised_root(-3.0e6, p_lam), -(3.0e6_f64).sqrt());
        // odd
        assert_eq!(
            regularised_root(-1234.0, p_lam),
            -regularised_root(1234.0, p_lam)
        );
    }

    #[test]
    fn steady_orifice_flow_equals_eq_1_at_a_known_pressure_drop() {
        let law = ValveFlowLaw {
            orifice_coefficient: 8.77e-5,
            underlap_m: [5.0e-6; 4],
            stroke_m: 5.0e-4,
            laminar_pressure_pa: 1.0e4,
            supply_pressure_pa: 7.0e6,
            tank_pressure_pa: 0.0,
        };
        // full stroke: P→A open by x + d1, A→T closed; 35 bar across P→A
        let x = 5.0e-4;
        let f = law.flows(x, 3.5e6, 3.5e6);
        let expected_qa = 8.77e-5 * (x + 5.0e-6) * (3.5e6_f64).sqrt();
        assert!((f.q_a_m3_s - expected_qa).abs() < 1e-12 * expected_qa.abs().max(1.0));
        // ≈ 5 L/min per land at full stroke and 35 bar (plant-model.md)
        assert!(
            (f.q_a_m3_s * 60_000.0 - 5.0).abs() < 0.2,
            "{} L/min",
            f.q_a_m3_s * 60_000.0
        );
        assert!((f.q_b_m3_s - f.q_a_m3_s).abs() < 1e-15);
        // beyond the stroke the spool is limited
        assert_eq!(law.flows(1.0, 3.5e6, 3.5e6), f);
        // at null, equal underlaps, symmetric null pressure: no flow
        let f0 = law.flows(0.0, 3.5e6, 3.5e6);
        assert!(f0.q_a_m3_s.abs() < 1e-18 && f0.q_b_m3_s.abs() < 1e-18);
    }

    #[test]
    fn ports_close_where_eqs_3_to_6_say() {
        let d = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(port_conductances(0.0, 1.0, &d), [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(port_conductances(2.5, 1.0, &d), [3.5, 0.0, 5.5, 1.5]);
        assert_eq!(port_conductances(-3.5, 1.0, &d), [0.0, 5.5, 0.0, 7.5]);
    }
}
