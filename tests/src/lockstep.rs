//! Lockstep runs over DDS against the in-process closed loop (`limbact_experiments::ClosedLoop`),
//! bit for bit: shared by the graph's tests (separate processes) and the container's.

use crate::graph::params_file;
use crate::probe::{Recording, Reference};
use crate::Graph;
use limbact_experiments::{ClosedLoop, LoopKind, Setup};

/// The parameters of `params/*.yaml` as the in-process loop takes them.
pub fn reference_setup() -> Setup {
    let files: Vec<_> = [
        "plant_sim.yaml",
        "torque_controller.yaml",
        "position_controller.yaml",
    ]
    .iter()
    .map(|f| limbact_params::ParamsFile::load(params_file(f)).unwrap())
    .collect();
    Setup::load(&files).unwrap()
}

/// The same run in-process: (valve command, true chamber pressure A, measured q_load) per period.
pub fn in_process(
    setup: &Setup,
    kind: LoopKind,
    periods: usize,
    reference: impl Fn(usize) -> Reference,
) -> Vec<(f64, f64, f64)> {
    let mut cl = ClosedLoop::new(setup, kind).unwrap();
    (0..periods)
        .map(|k| {
            let (r, rate) = match reference(k) {
                Reference::Torque {
                    torque_nm,
                    rate_nm_s,
                } => (torque_nm, rate_nm_s),
                Reference::Position { position_rad } => (position_rad, 0.0),
            };
            let s = cl.step(r, rate).unwrap();
            (s.u_v, s.truth.chamber_pressure_a_pa, s.measured.q_load_rad)
        })
        .collect()
}

pub fn assert_bit_identical(rec: &Recording, expected: &[(f64, f64, f64)], graph: &Graph) {
    assert_eq!(rec.valve_v.len(), expected.len());
    for (k, (u, pa, ql)) in expected.iter().enumerate() {
        assert_eq!(
            rec.valve_v[k].to_bits(),
            u.to_bits(),
            "valve command differs at period {k}: graph {} vs in-process {u}\n{}",
            rec.valve_v[k],
            graph.logs()
        );
        assert_eq!(
            rec.hydraulic[k].chamber_pressure_a_pa.to_bits(),
            pa.to_bits(),
            "P_A differs at period {k}"
        );
        assert_eq!(
            rec.joints[k].position[1].to_bits(),
            ql.to_bits(),
            "measured q_load differs at period {k}"
        );
    }
}

pub fn torque_step(k: usize) -> Reference {
    Reference::Torque {
        torque_nm: if k >= 5 { 10.0 } else { 0.0 },
        rate_nm_s: 0.0,
    }
}
