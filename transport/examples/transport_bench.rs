//! Runs the transport benchmark: `cargo run --release -p transport --example transport_bench [-- --json]`.
//!
//! What `forkflow bench transport [--json]` does; `main` calls `transport::bench::main_hook()`
//! first, so the re-executed child (the subscriber side) works from this binary too.

fn main() {
    transport::bench::main_hook();
    let json = std::env::args().skip(1).any(|a| a == "--json");
    std::process::exit(transport::bench::run_cli(json) as i32);
}
