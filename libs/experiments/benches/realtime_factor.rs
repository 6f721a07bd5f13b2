//! Simulated seconds per wall-clock second of a 10 s chirp (1 → 10 Hz, 50 N·m), one core, for
//! n_seg = 8 (RK4 step 100 µs) and n_seg = 16 (50 µs): the plant open loop on a recorded-like valve
//! chirp, and the whole closed loop (MB and SEHA torque controllers). Real time (1×) is the
//! baseline; the target is ≥ 200× at n_seg 8. Best of `LIMBACT_BENCH_REPEATS` (default 3) runs.
//!
//! `cargo bench -p limbact_experiments --bench realtime_factor`

use limbact_experiments::{run_experiment, MatrixConfig, Setup};
use limbact_hydraulics::{LoadCondition, Mechanics, Plant};
use std::time::Instant;

fn best_of(repeats: usize, mut f: impl FnMut() -> f64) -> f64 {
    (0..repeats).map(|_| f()).fold(f64::INFINITY, f64::min)
}

fn main() {
    let repeats: usize = std::env::var("LIMBACT_BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let matrix = MatrixConfig::default();
    let sim_s = matrix.chirp_duration_s;
    println!("realtime factor (simulated s / wall s), 10 s chirp, best of {repeats}; baseline real time = 1x, target >= 200x at n_seg 8");
    println!(
        "{:<28} {:>6} {:>9} {:>12} {:>10}",
        "case", "n_seg", "step us", "wall ms", "factor"
    );
    for (segments, step_s) in [(8usize, 1.0e-4), (16, 5.0e-5)] {
        let mut setup = Setup::default();
        setup.plant.hose.segments = segments;
        setup.plant.integration.step_s = step_s;

        let mut p = setup.plant.clone();
        p.mechanics = Mechanics::Rigid;
        p.load = LoadCondition::Blocked;
        let wall = best_of(repeats, || {
            let mut plant = Plant::new(p.clone()).expect("reference plant is valid");
            let chirp = limbact_experiments::reference::LinearChirp {
                amplitude: 0.05,
                start_frequency_hz: 1.0,
                end_frequency_hz: 10.0,
                duration_s: sim_s,
            };
            let start = Instant::now();
            for k in 0..(sim_s * 1000.0) as usize {
                plant
                    .advance(chirp.value(k as f64 * 1e-3), 1e-3)
                    .expect("finite input");
                std::hint::black_box(plant.measure());
            }
            start.elapsed().as_secs_f64()
        });
        println!(
            "{:<28} {:>6} {:>9.0} {:>12.1} {:>9.0}x",
            "plant open loop",
            segments,
            step_s * 1e6,
            wall * 1e3,
            sim_s / wall
        );

        for id in ["T-MB-50", "T-SEHA-50"] {
            let spec = matrix.find(id).expect("matrix id");
            let wall = best_of(repeats, || {
                let start = Instant::now();
                let run = run_experiment(&spec, &setup, |_, _| {}).expect("run");
                std::hint::black_box(run.result);
                start.elapsed().as_secs_f64()
            });
            println!(
                "{:<28} {:>6} {:>9.0} {:>12.1} {:>9.0}x",
                format!("closed loop {id}"),
                segments,
                step_s * 1e6,
                wall * 1e3,
                sim_s / wall
            );
        }
    }
}
