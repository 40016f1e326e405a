//! The plant ECU as a standalone process (see `bus::process` for its contract).
fn main() -> std::process::ExitCode {
    plant::ecu::main(std::env::args().skip(1))
}
