#!/usr/bin/env python3
"""A speed controller written in Python that joins the co-simulated ECU network.

It speaks the wire contract of the `bus` crate (bus/src/signals.rs) through the official
iceoryx2 Python package (`pip install iceoryx2==0.10.0`, the version of the Rust crate) and
follows the lockstep protocol of bus/src/lockstep.rs:

  READY heartbeat -> wait for START -> for every plant output y(k): read r(k), answer Command(k),
  wake the plant -> after the FINAL plant output: DONE heartbeat -> wait for STOP -> exit.

The supervisor starts it with the environment described in bus/src/process.rs (COSIM_RUN_ID,
COSIM_CONTROLLER_INDEX, COSIM_CONFIG, ...). The control law is the velocity-form PID of the paper
(eq 9), adding its increment to the command the plant actually applied (`u_applied_pct`).
"""

import ctypes
import json
import os
import signal
import sys
import time

import iceoryx2 as iox2

u64, u32, f64 = ctypes.c_uint64, ctypes.c_uint32, ctypes.c_double


def wire(name, fields):
    """A #[repr(C)] struct of the wire contract with its versioned iceoryx2 type name."""
    cls = type(name, (ctypes.Structure,), {"_fields_": fields})
    cls.type_name = staticmethod(lambda: f"cosim::{name}/v1")
    return cls


HEADER = [("step", u64), ("sent_ns", u64)]
Reference = wire("Reference", HEADER + [("t_s", f64), ("v_ref_mps", f64)])
PlantOutput = wire("PlantOutput", HEADER + [
    (n, f64) for n in (
        "t_s", "v_mps", "a_mps2", "wheel_speed_radps", "x_m", "soc", "battery_current_a",
        "battery_voltage_v", "motor_torque_nm", "brake_torque_nm", "throttle_pct", "brake_pct",
        "u_applied_pct", "battery_energy_j", "v_meas_mps")
] + [("command_recv_ns", u64), ("applied_controller", u32), ("status", u32)])
Command = wire("Command", HEADER + [("u_pct", f64), ("kp", f64), ("ki", f64), ("kd", f64),
                                    ("input_recv_ns", u64), ("controller", u32), ("status", u32)])
RunControl = wire("RunControl", HEADER + [("swap_at_step", u64), ("kind", u32),
                                          ("active_controller", u32)])
Heartbeat = wire("Heartbeat", HEADER + [("ecu", u32), ("pid", u32), ("state", u32),
                                        ("reserved", u32)])

START, STOP = 1, 2                   # RunControl.kind
READY, RUNNING, DONE = 1, 2, 3       # Heartbeat.state
FINAL = 1 << 3                       # PlantOutput.status: y(N), the run is over
TICK = iox2.Duration.from_millis(50)

stop_requested = False


def on_sigterm(_sig, _frame):
    global stop_requested
    stop_requested = True


class Stopped(Exception):
    pass


class Ecu:
    def __init__(self, run_id, index):
        self.index = index
        self.node = (iox2.NodeBuilder.new()
                     .name(iox2.NodeName.new(f"cosim/{run_id}/controller/{index}"))
                     .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
                     .create(iox2.ServiceType.Ipc))
        svc = lambda s: iox2.ServiceName.new(f"cosim/{run_id}/{s}")
        # The supervisor created every service with its QoS; we only open them.
        pubsub = lambda s, t: self.node.service_builder(svc(s)).publish_subscribe(t).open()
        event = lambda s: self.node.service_builder(svc(s)).event().open()
        self.plant = pubsub("plant_output", PlantOutput).subscriber_builder().buffer_size(4096).create()
        self.reference = pubsub("reference", Reference).subscriber_builder().buffer_size(4096).create()
        self.control = pubsub("run_control", RunControl).subscriber_builder().buffer_size(64).create()
        self.command = (pubsub(f"command/{index}", Command).publisher_builder()
                        .backpressure_strategy(iox2.BackpressureStrategy.RetryUntilDelivered).create())
        self.heartbeat = pubsub("heartbeat", Heartbeat).publisher_builder().create()
        self.inbox = event(f"controller/{index}/inbox").listener_builder().create()
        self.wake_plant = event("plant/inbox").notifier_builder().create()
        self.last_beat = 0
        self.step = 0

    def beat(self, state):
        self.last_beat = time.monotonic_ns()
        self.heartbeat.send_copy(Heartbeat(step=self.step, sent_ns=self.last_beat, ecu=2 + self.index,
                                           pid=os.getpid(), state=state))

    def poll_control(self):
        """True once START arrived; raises Stopped on STOP."""
        started = False
        while (s := self.control.receive()) is not None:
            kind = s.payload().contents.kind
            if kind == STOP:
                raise Stopped()
            started |= kind == START
        return started

    def wait(self, poll):
        """Blocks on the inbox until poll() returns something; heartbeats every 50 ms."""
        while True:
            if stop_requested:
                raise Stopped()
            value = poll()
            if value is not None:
                return value
            self.inbox.timed_wait(TICK)
            if time.monotonic_ns() - self.last_beat > 50_000_000:
                self.beat(RUNNING)


def take(sub, cls):
    """The next sample as a copy (the shared-memory sample is released at once), or None."""
    s = sub.receive()
    if s is None:
        return None
    value = cls.from_buffer_copy(s.payload().contents)
    s.delete()
    return value


def main():
    signal.signal(signal.SIGTERM, on_sigterm)
    iox2.set_log_level_from_env_or(iox2.LogLevel.Fatal)
    run_id = os.environ["COSIM_RUN_ID"]
    index = int(os.environ["COSIM_CONTROLLER_INDEX"])
    with open(os.environ["COSIM_CONFIG"]) as f:
        cfg = json.load(f)
    ts = cfg["ts_s"]
    spec = cfg["spec"]
    kp, ki, kd = (spec.get(k, 0.0) for k in ("kp", "ki", "kd")) if spec["kind"] == "pid" else (20.0, 2.0, 0.0)
    # eq 9 coefficients: trapezoidal integral, backward-difference derivative.
    alpha = kp + kd / ts + ki * ts / 2.0
    beta = ki * ts / 2.0 - 2.0 * kd / ts - kp
    gamma = kd / ts

    ecu = Ecu(run_id, index)
    ecu.beat(READY)
    try:
        ecu.wait(lambda: True if ecu.poll_control() else None)
        e1 = e2 = last_u = 0.0
        while True:
            def inputs():
                ecu.poll_control()
                return take(ecu.plant, PlantOutput)
            y = ecu.wait(inputs)
            recv_ns = time.monotonic_ns()
            if y.status & FINAL:
                break
            r = ecu.wait(lambda: take(ecu.reference, Reference))
            if r.step != y.step:
                sys.exit(f"error: python controller: reference step {r.step} != plant step {y.step}")
            e = r.v_ref_mps - y.v_meas_mps
            # Base command: our own last output if we were the applied controller, else what
            # the plant had in effect (bumpless takeover from standby).
            base = last_u if y.step > 0 and y.applied_controller == index else y.u_applied_pct
            u = base + (alpha * e + beta * e1 + gamma * e2)
            u = 0.0 if u != u else max(-100.0, min(100.0, u))
            e2, e1, last_u = e1, e, u
            ecu.step = y.step
            ecu.command.send_copy(Command(step=y.step, sent_ns=time.monotonic_ns(), u_pct=u, kp=kp, ki=ki,
                                          kd=kd, input_recv_ns=recv_ns, controller=index))
            ecu.wake_plant.notify()
            if recv_ns - ecu.last_beat > 50_000_000:
                ecu.beat(RUNNING)
        ecu.beat(DONE)
        ecu.wait(lambda: ecu.poll_control() and None)
    except Stopped:
        pass


if __name__ == "__main__":
    main()
