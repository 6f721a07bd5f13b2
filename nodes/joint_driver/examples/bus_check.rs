//! Scan a segment, check it against params/joint_driver.yaml, go to OP and run N cycles:
//! `bus_check IFACE [CYCLES] [DEADLINE_MS]` (root; only on a veth end inside a network namespace).
//! Prints the round trips and how many frames missed the deadline (default 50 ms).
use joint_driver::bus;
use limbact_ethercat_layout::BusLayout;
use std::time::{Duration, Instant};

fn main() {
    let mut args = std::env::args().skip(1);
    let iface = args.next().expect("interface");
    let cycles: u64 = args
        .next()
        .map(|s| s.parse().expect("cycles"))
        .unwrap_or(1000);
    let deadline_ms: f64 = args
        .next()
        .map(|s| s.parse().expect("deadline in ms"))
        .unwrap_or(50.0);
    let f = limbact_params::ParamsFile::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../params/joint_driver.yaml"
    ))
    .unwrap();
    let layout = BusLayout::from_params_file(&f, "/joint_driver").unwrap();
    let t0 = Instant::now();
    let mut b = match bus::configure(&iface, &layout, &bus::ScanPolicy::default()) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("configure: {e}");
            std::process::exit(2);
        }
    };
    println!(
        "OP after {:.1} ms, expected wkc {}",
        t0.elapsed().as_secs_f64() * 1e3,
        b.expected_wkc
    );
    let mut rtt = Vec::new();
    let mut bad = 0;
    for _ in 0..cycles {
        match b.exchange(Duration::from_secs_f64(deadline_ms * 1e-3)) {
            Ok(x) => {
                rtt.push(x.round_trip.as_secs_f64() * 1e6);
                if x.working_counter != b.expected_wkc || !x.all_op {
                    bad += 1;
                }
            }
            Err(e) => {
                eprintln!("exchange: {e}");
                bad += 1;
            }
        }
        std::thread::sleep(Duration::from_micros(900));
    }
    rtt.sort_by(f64::total_cmp);
    let over = |us: f64| rtt.iter().filter(|&&r| r > us).count();
    println!(
        "cycles {cycles} bad (lost at a {deadline_ms} ms deadline, wrong wkc, not OP) {bad} rtt p50 {:.0} us p99 {:.0} us p99.9 {:.0} us max {:.0} us; replies later than 0.9 ms: {}, 1.5 ms: {}, 5 ms: {}",
        rtt[rtt.len() / 2],
        rtt[rtt.len() * 99 / 100],
        rtt[rtt.len() * 999 / 1000],
        rtt.last().copied().unwrap_or(f64::NAN),
        over(900.0),
        over(1500.0),
        over(5000.0),
    );
}
