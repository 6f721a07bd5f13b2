//! The node-graph benchmark program (`benches/graph.rs`) as an example, so that `cargo test` and CI
//! build it and `tests/bench_smoke.rs` can run it in quick mode. Run it with
//! `cargo bench --workspace --bench graph` instead.

#[path = "../benches/graph.rs"]
mod graph;

fn main() -> std::process::ExitCode {
    graph::main()
}
