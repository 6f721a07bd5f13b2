//! Scan a segment, check it against params/joint_driver.yaml, go to OP and run N cycles:
//! `bus_check IFACE [CYCLES]` (root; only on a veth end inside a network namespace).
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
        match b.exchange(Duration::from_millis(50)) {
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
    println!(
        "cycles {cycles} bad {bad} rtt p50 {:.0} us p99 {:.0} us inputs {:?}",
        rtt[rtt.len() / 2],
        rtt[rtt.len() * 99 / 100],
        b.inputs
    );
}
