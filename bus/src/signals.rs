//! Signal types on the wire.
//!
//! Every signal is `#[repr(C)]`, `Copy`, [`ZeroCopySend`], with an explicit versioned type name
//! so that clients written against the official iceoryx2 C, C++ or Python bindings can join a run:
//! they declare a struct with the same layout and the same type name. All fields are
//! little-endian (the host's), naturally aligned, with no implicit padding: every struct is a
//! sequence of 8-byte fields followed by pairs of 4-byte fields.
//!
//! Every sample starts with the same 16-byte header:
//!
//! | offset | type | field     | meaning                                                  |
//! |-------:|------|-----------|----------------------------------------------------------|
//! | 0      | u64  | `step`    | sample index k the value belongs to (t = k * Ts)         |
//! | 8      | u64  | `sent_ns` | CLOCK_MONOTONIC at send, ns (one clock for all processes)|
//!
//! The per-signal tables below list the fields after the header.

use iceoryx2::prelude::ZeroCopySend;

/// Reference speed v_ref(k), sent by the disturbance ECU (it only depends on time).
///
/// | offset | type | field       |
/// |-------:|------|-------------|
/// | 16     | f64  | `t_s`       |
/// | 24     | f64  | `v_ref_mps` |
///
/// Size 32 bytes, type name `cosim::Reference/v1`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("cosim::Reference/v1")]
#[repr(C)]
pub struct Reference {
    pub step: u64,
    pub sent_ns: u64,
    pub t_s: f64,
    pub v_ref_mps: f64,
}

/// Environment disturbance d(k): wind (positive = head wind) and road slope (positive = uphill).
///
/// | offset | type | field       |
/// |-------:|------|-------------|
/// | 16     | f64  | `t_s`       |
/// | 24     | f64  | `wind_mps`  |
/// | 32     | f64  | `slope_rad` |
///
/// Size 40 bytes, type name `cosim::Disturbance/v1`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("cosim::Disturbance/v1")]
#[repr(C)]
pub struct Disturbance {
    pub step: u64,
    pub sent_ns: u64,
    pub t_s: f64,
    pub wind_mps: f64,
    pub slope_rad: f64,
}

/// Plant measurement y(k) at t_k, plus the command the plant actually applied over the previous
/// sample and who sent it (so standby controllers can track the loop).
///
/// | offset | type | field                  |
/// |-------:|------|------------------------|
/// | 16     | f64  | `t_s`                  |
/// | 24     | f64  | `v_mps`                |
/// | 32     | f64  | `a_mps2`               |
/// | 40     | f64  | `wheel_speed_radps`    |
/// | 48     | f64  | `x_m`                  |
/// | 56     | f64  | `soc`                  |
/// | 64     | f64  | `battery_current_a`    |
/// | 72     | f64  | `battery_voltage_v`    |
/// | 80     | f64  | `motor_torque_nm`      |
/// | 88     | f64  | `brake_torque_nm`      |
/// | 96     | f64  | `throttle_pct`         |
/// | 104    | f64  | `brake_pct`            |
/// | 112    | f64  | `u_applied_pct`        |
/// | 120    | f64  | `battery_energy_j`     |
/// | 128    | f64  | `v_meas_mps`           |
/// | 136    | u64  | `command_recv_ns`      |
/// | 144    | u32  | `applied_controller`   |
/// | 148    | u32  | `status`               |
///
/// Size 152 bytes, type name `cosim::PlantOutput/v1`. `applied_controller` is the index of the
/// controller instance (scenario order) whose command was applied, [`NO_CONTROLLER`] before the
/// first command. `u_applied_pct` is the command in effect at the plant at t_k. `v_meas_mps` is
/// the speed measurement controllers must use: `v_mps` after the scenario's simulated
/// plant-to-controller link fault (equal to `v_mps` on an ideal link). `command_recv_ns` is
/// CLOCK_MONOTONIC when the plant received that command (0 before the first), so the controller-to-plant latency is measured from the messages themselves.
/// `status` is a bit set of [`plant_status`] flags; in realtime, y(k+1) carries the flags of
/// what happened to the command of sample k.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("cosim::PlantOutput/v1")]
#[repr(C)]
pub struct PlantOutput {
    pub step: u64,
    pub sent_ns: u64,
    pub t_s: f64,
    pub v_mps: f64,
    pub a_mps2: f64,
    pub wheel_speed_radps: f64,
    pub x_m: f64,
    pub soc: f64,
    pub battery_current_a: f64,
    pub battery_voltage_v: f64,
    pub motor_torque_nm: f64,
    pub brake_torque_nm: f64,
    pub throttle_pct: f64,
    pub brake_pct: f64,
    pub u_applied_pct: f64,
    /// Net energy drawn from the battery since the start (regeneration subtracts).
    pub battery_energy_j: f64,
    /// The speed controllers use (after the simulated link fault, see the table above).
    pub v_meas_mps: f64,
    /// When the applied command arrived (CLOCK_MONOTONIC ns), 0 before the first command.
    pub command_recv_ns: u64,
    pub applied_controller: u32,
    pub status: u32,
}

/// The plant's energy ledger at t_k, beside y(k): every energy flow of the vehicle since the
/// start of the run, in J (the plant model's `plant::EnergyLedger`, field for field). A
/// plant-to-supervisor signal on its own service (`plant_energy`), read only by the supervisor
/// for the run's energy audit, so controllers and the controller-facing contract do not
/// change. A plant without a ledger (an FMU) does not publish it.
///
/// | offset | type | field                     | | offset | type | field               |
/// |-------:|------|---------------------------|-|-------:|------|---------------------|
/// | 16     | f64  | `battery_chemical_j`      | | 80     | f64  | `traction_j`        |
/// | 24     | f64  | `battery_terminal_j`      | | 88     | f64  | `regen_braking_j`   |
/// | 32     | f64  | `battery_loss_j`          | | 96     | f64  | `friction_brake_j`  |
/// | 40     | f64  | `auxiliary_j`             | | 104    | f64  | `aero_j`            |
/// | 48     | f64  | `motor_drawn_j`           | | 112    | f64  | `rolling_j`         |
/// | 56     | f64  | `regen_recovered_j`       | | 120    | f64  | `grade_j`           |
/// | 64     | f64  | `motor_loss_motoring_j`   | | 128    | f64  | `tyre_slip_j`       |
/// | 72     | f64  | `motor_loss_generating_j` | | 136    | f64  | `kinetic_j`         |
///
/// Size 144 bytes, type name `cosim::PlantEnergy/v1`. `step` is the k of the y(k) it belongs
/// to; the plant publishes it right after y(k).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("cosim::PlantEnergy/v1")]
#[repr(C)]
pub struct PlantEnergy {
    pub step: u64,
    pub sent_ns: u64,
    pub battery_chemical_j: f64,
    pub battery_terminal_j: f64,
    pub battery_loss_j: f64,
    pub auxiliary_j: f64,
    pub motor_drawn_j: f64,
    pub regen_recovered_j: f64,
    pub motor_loss_motoring_j: f64,
    pub motor_loss_generating_j: f64,
    pub traction_j: f64,
    pub regen_braking_j: f64,
    pub friction_brake_j: f64,
    pub aero_j: f64,
    pub rolling_j: f64,
    pub grade_j: f64,
    pub tyre_slip_j: f64,
    pub kinetic_j: f64,
}

/// Index meaning "no controller" in [`PlantOutput::applied_controller`].
pub const NO_CONTROLLER: u32 = u32::MAX;

/// Flags of [`PlantOutput::status`].
pub mod plant_status {
    /// The command for this sample missed its deadline; the previous one was held.
    pub const HELD: u32 = 1 << 0;
    /// The plant is in safe stop (full brake) after a fault.
    pub const SAFE_STOP: u32 = 1 << 1;
    /// The command of this sample was rejected (NaN, infinite or out of range).
    pub const REJECTED: u32 = 1 << 2;
    /// The run is over: this is y(N), after the last step; no command answers it.
    pub const FINAL: u32 = 1 << 3;
    /// Realtime: the plant switched to a standby controller (deadline policy `failover`).
    pub const FAILOVER: u32 = 1 << 4;
    /// Realtime: a swap requested at run time (`supervisor swap`) took effect.
    pub const USER_SWAP: u32 = 1 << 5;
    /// Realtime: the active command of the sample missed its deadline.
    pub const MISSED: u32 = 1 << 6;
}

/// Controller command u(k) in percent of full pedal (positive accelerator, negative brake) and
/// the gains that produced it.
///
/// | offset | type | field           |
/// |-------:|------|-----------------|
/// | 16     | f64  | `u_pct`         |
/// | 24     | f64  | `kp`            |
/// | 32     | f64  | `ki`            |
/// | 40     | f64  | `kd`            |
/// | 48     | u64  | `input_recv_ns` |
/// | 56     | u32  | `controller`    |
/// | 60     | u32  | `status`        |
///
/// Size 64 bytes, type name `cosim::Command/v1`. `controller` is the sender's instance index,
/// `input_recv_ns` is CLOCK_MONOTONIC when the sender received the plant output of this step (so
/// the plant-to-controller latency is measured from the messages), `status` is 0.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("cosim::Command/v1")]
#[repr(C)]
pub struct Command {
    pub step: u64,
    pub sent_ns: u64,
    pub u_pct: f64,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// When the plant output this command answers arrived (CLOCK_MONOTONIC ns).
    pub input_recv_ns: u64,
    pub controller: u32,
    pub status: u32,
}

/// Supervisor to ECUs: start, stop, swap the active controller at a step.
///
/// | offset | type | field               |
/// |-------:|------|---------------------|
/// | 16     | u64  | `swap_at_step`      |
/// | 24     | u32  | `kind`              |
/// | 28     | u32  | `active_controller` |
///
/// Size 32 bytes, type name `cosim::RunControl/v1`. `kind` is one of [`run_control`]. In a
/// realtime run, `START` carries in `swap_at_step` the CLOCK_MONOTONIC instant (ns) of step 0.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("cosim::RunControl/v1")]
#[repr(C)]
pub struct RunControl {
    pub step: u64,
    pub sent_ns: u64,
    pub swap_at_step: u64,
    pub kind: u32,
    pub active_controller: u32,
}

/// Values of [`RunControl::kind`].
pub mod run_control {
    pub const START: u32 = 1;
    pub const STOP: u32 = 2;
    pub const SWAP: u32 = 3;
}

/// Liveness beacon every ECU sends.
///
/// | offset | type | field       |
/// |-------:|------|-------------|
/// | 16     | u32  | `ecu`       |
/// | 20     | u32  | `pid`       |
/// | 24     | u32  | `state`     |
/// | 28     | u32  | `reserved`  |
///
/// Size 32 bytes, type name `cosim::Heartbeat/v1`. `step` is the last step the ECU handled,
/// `ecu` its id (0 plant, 1 disturbance, 2 + i controller i), `state` one of [`ecu_state`].
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("cosim::Heartbeat/v1")]
#[repr(C)]
pub struct Heartbeat {
    pub step: u64,
    pub sent_ns: u64,
    pub ecu: u32,
    pub pid: u32,
    pub state: u32,
    pub reserved: u32,
}

/// Values of [`Heartbeat::state`].
pub mod ecu_state {
    /// Every port is open; waiting for `START`.
    pub const READY: u32 = 1;
    /// Stepping.
    pub const RUNNING: u32 = 2;
    /// Finished its last step; about to exit.
    pub const DONE: u32 = 3;
}

/// What every sample has: its step and its send time.
pub trait Stamped: Copy + core::fmt::Debug + ZeroCopySend + Send + 'static {
    fn step(&self) -> u64;
    fn sent_ns(&self) -> u64;
    fn set_sent_ns(&mut self, ns: u64);
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn step(&self) -> u64 {
                self.step
            }
            fn sent_ns(&self) -> u64 {
                self.sent_ns
            }
            fn set_sent_ns(&mut self, ns: u64) {
                self.sent_ns = ns;
            }
        }
    )*};
}
stamped!(
    Reference,
    Disturbance,
    PlantOutput,
    PlantEnergy,
    Command,
    RunControl,
    Heartbeat
);

/// CLOCK_MONOTONIC in nanoseconds: the one clock every process on a host shares, so latency is
/// the receiver's `monotonic_ns()` minus the sample's `sent_ns`.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The wire layout of every signal (type name, size, alignment) and the byte order. Builds
/// whose layouts differ cannot exchange samples: across hosts the raw bytes would be misread.
pub fn wire_layout() -> String {
    fn one<T: ZeroCopySend>() -> String {
        // SAFETY: type_name only returns the static string given in the derive.
        let name = unsafe { <T as ZeroCopySend>::type_name() };
        format!("{name}:{}:{}", size_of::<T>(), align_of::<T>())
    }
    let order = if cfg!(target_endian = "little") {
        "le"
    } else {
        "be"
    };
    [
        order.to_string(),
        one::<Reference>(),
        one::<Disturbance>(),
        one::<PlantOutput>(),
        one::<PlantEnergy>(),
        one::<Command>(),
        one::<RunControl>(),
        one::<Heartbeat>(),
    ]
    .join(";")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{offset_of, size_of};

    #[test]
    fn layouts_match_the_documented_tables() {
        assert_eq!(size_of::<Reference>(), 32);
        assert_eq!(size_of::<Disturbance>(), 40);
        assert_eq!(size_of::<PlantOutput>(), 152);
        assert_eq!(offset_of!(PlantOutput, u_applied_pct), 112);
        assert_eq!(offset_of!(PlantOutput, v_meas_mps), 128);
        assert_eq!(offset_of!(PlantOutput, command_recv_ns), 136);
        assert_eq!(offset_of!(PlantOutput, applied_controller), 144);
        assert_eq!(offset_of!(PlantOutput, status), 148);
        assert_eq!(size_of::<PlantEnergy>(), 144);
        assert_eq!(offset_of!(PlantEnergy, battery_chemical_j), 16);
        assert_eq!(offset_of!(PlantEnergy, motor_loss_generating_j), 72);
        assert_eq!(offset_of!(PlantEnergy, traction_j), 80);
        assert_eq!(offset_of!(PlantEnergy, kinetic_j), 136);
        assert_eq!(size_of::<Command>(), 64);
        assert_eq!(offset_of!(Command, input_recv_ns), 48);
        assert_eq!(offset_of!(Command, controller), 56);
        assert_eq!(offset_of!(Command, status), 60);
        assert_eq!(size_of::<RunControl>(), 32);
        assert_eq!(offset_of!(RunControl, kind), 24);
        assert_eq!(size_of::<Heartbeat>(), 32);
        assert_eq!(offset_of!(Heartbeat, state), 24);
    }

    #[test]
    fn the_wire_layout_names_every_signal_with_its_size() {
        let w = wire_layout();
        assert!(w.starts_with("le;") || w.starts_with("be;"), "{w}");
        assert!(w.contains("cosim::Command/v1:64:8"), "{w}");
        assert_eq!(w.split(';').count(), 8, "{w}");
    }

    #[test]
    fn type_names_are_versioned() {
        // SAFETY: type_name only returns the static string given in the derive.
        let names = unsafe {
            [
                Reference::type_name(),
                Disturbance::type_name(),
                PlantOutput::type_name(),
                PlantEnergy::type_name(),
                Command::type_name(),
                RunControl::type_name(),
                Heartbeat::type_name(),
            ]
        };
        for n in names {
            assert!(n.starts_with("cosim::") && n.ends_with("/v1"), "{n}");
        }
    }
}
