//! Runs the transport benchmark: `cargo run --release -p stack --example transport_bench [-- --json]`.
//!
//! What `forkflow bench transport [--json]` does; `main` calls `stack::bench::transport::main_hook()`
//! first, so the re-executed child (the subscriber side) works from this binary too.

fn main() {
    stack::bench::transport::main_hook();
    let json = std::env::args().skip(1).any(|a| a == "--json");
    std::process::exit(stack::bench::transport::run_cli(json) as i32);
}
