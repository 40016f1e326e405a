//! What a live view of a running network sees, and what it may ask: the recording thread
//! updates a [`LiveState`] behind a mutex (through the recorder's [`LiveFeed`] sink and the
//! supervision loop), a viewer on another thread copies it at its own pace and sends
//! [`UserCommand`]s back over a channel, which the supervision loop polls every tick.
//!
//! So a viewer is never on the ECUs' path: it reads what the supervisor collects anyway, and
//! the supervisor never waits for it (one short uncontended lock per row).

use crate::report::latency::{Latency, Percentiles};
use crate::report::{Event, EventKind, RecordSink};
use crate::sample::Sample;
use crate::scenario::{Scenario, TimeMode};
use std::collections::VecDeque;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, MutexGuard};

/// Rows kept for the view's plots (the newest; about the last minute at 10 ms).
pub const ROWS_KEPT: usize = 6000;
/// Events kept for the view's list.
pub const EVENTS_KEPT: usize = 200;

/// What the user asked for from the view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UserCommand {
    /// Make controller `i` (scenario order) active, as `supervisor swap` would.
    Swap(usize),
    /// Pause or resume a paced lockstep run.
    TogglePause,
    /// End the run as an interrupt does (trace kept, `complete: false`).
    Stop,
}

/// One link's latency: the last whole second and since the start.
#[derive(Default)]
pub struct LinkWindow {
    pub since_start: Latency,
    this_second: Latency,
    pub last_second: Percentiles,
    /// Whole seconds rolled so far: a view recomputes `since_start`'s percentiles only when
    /// this moves (once a second), not every frame.
    pub rolls: u64,
}

impl LinkWindow {
    fn record(&mut self, ns: Option<u64>) {
        if let Some(ns) = ns {
            self.since_start.record(ns);
            self.this_second.record(ns);
        }
    }

    fn roll(&mut self) {
        self.last_second = self.this_second.percentiles();
        self.this_second.reset();
        self.rolls += 1;
    }
}

/// An ECU as the view lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct EcuStatus {
    pub label: String,
    pub pid: i32,
    /// `None` while it runs; how it ended otherwise.
    pub exit: Option<String>,
}

/// How the run stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    Starting,
    Running,
    /// Ended: complete or not, with the reason if not.
    Ended {
        complete: bool,
    },
}

/// Everything a view shows, as of the last row.
pub struct LiveState {
    pub scenario: String,
    pub mode: TimeMode,
    pub ts_s: f64,
    pub steps: u64,
    /// The scenario's controllers (swap targets), in index order.
    pub controllers: Vec<String>,
    /// The trace's controller names (the scenario's, then realtime pseudo controllers).
    pub names: Vec<String>,
    pub rows: VecDeque<Sample>,
    pub events: VecDeque<Event>,
    pub p2c: LinkWindow,
    pub c2p: LinkWindow,
    pub s2a: LinkWindow,
    /// (count, last step) of deadline misses and of rejected commands.
    pub misses: (u64, Option<u64>),
    pub rejected: (u64, Option<u64>),
    pub ecus: Vec<EcuStatus>,
    pub phase: Phase,
    /// Real-time factor of a paced lockstep run, and whether it is paused.
    pub rtf: Option<f64>,
    pub paused: bool,
    /// Last note for the user (a refused key, a swap asked for).
    pub notice: Option<String>,
    /// Counts every change: a view redraws only when it moved.
    pub version: u64,
    second_start_ns: u64,
}

impl LiveState {
    fn new(sc: &Scenario, rtf: Option<f64>) -> Self {
        let controllers: Vec<String> = sc.controllers.iter().map(|c| c.name.clone()).collect();
        Self {
            scenario: sc.name.clone(),
            mode: sc.timing.mode,
            ts_s: sc.ts_s,
            steps: sc.steps,
            names: controllers.clone(),
            controllers,
            rows: VecDeque::with_capacity(ROWS_KEPT),
            events: VecDeque::new(),
            p2c: LinkWindow::default(),
            c2p: LinkWindow::default(),
            s2a: LinkWindow::default(),
            misses: (0, None),
            rejected: (0, None),
            ecus: Vec::new(),
            phase: Phase::Starting,
            rtf,
            paused: false,
            notice: None,
            version: 0,
            second_start_ns: 0,
        }
    }

    /// The newest row.
    pub fn last(&self) -> Option<&Sample> {
        self.rows.back()
    }

    fn add_row(&mut self, s: &Sample) {
        self.version += 1;
        if self.rows.len() == ROWS_KEPT {
            self.rows.pop_front();
        }
        self.rows.push_back(*s);
        self.phase = Phase::Running;
        // The latency windows follow the host clock of the rows' own stamps (lockstep rows come
        // far faster than realtime, so "a second" is one of wall time, not of simulation).
        let now = s.stamps.plant_sent_ns;
        if now > 0 {
            if self.second_start_ns == 0 {
                self.second_start_ns = now;
            }
            if now >= self.second_start_ns + 1_000_000_000 {
                for w in [&mut self.p2c, &mut self.c2p, &mut self.s2a] {
                    w.roll();
                }
                self.second_start_ns = now;
            }
        }
        self.p2c.record(s.stamps.plant_to_controller_ns);
        self.c2p.record(s.stamps.controller_to_plant_ns);
        self.s2a.record(s.stamps.sensor_to_actuator_ns);
    }

    fn add_event(&mut self, e: &Event) {
        self.version += 1;
        match &e.kind {
            EventKind::DeadlineMiss { .. } => self.misses = (self.misses.0 + 1, Some(e.step)),
            EventKind::Fault { what, .. } if what.contains("rejected") => {
                self.rejected = (self.rejected.0 + 1, Some(e.step));
            }
            _ => {}
        }
        // Misses can come every sample under load: count them, list only the first few.
        if matches!(e.kind, EventKind::DeadlineMiss { .. }) && self.misses.0 > 20 {
            return;
        }
        if self.events.len() == EVENTS_KEPT {
            self.events.pop_front();
        }
        self.events.push_back(e.clone());
    }
}

/// The shared state.
pub type Shared = Arc<Mutex<LiveState>>;

fn lock(s: &Shared) -> MutexGuard<'_, LiveState> {
    // A viewer that panicked while holding the lock leaves the data as it was: still usable.
    s.lock().unwrap_or_else(|e| e.into_inner())
}

/// The supervisor's side: feeds the state, takes the user's commands.
pub struct LiveHandle {
    state: Shared,
    commands: Receiver<UserCommand>,
    /// Ends the view (restoring the terminal) before the run prints its summary.
    closer: Option<Box<dyn FnOnce()>>,
}

/// A viewer's side: reads the state, sends commands.
#[derive(Clone)]
pub struct LiveView {
    pub state: Shared,
    pub commands: Sender<UserCommand>,
}

/// A connected pair for a run of `sc` (paced at `rtf` if given).
pub fn channel(sc: &Scenario, rtf: Option<f64>) -> (LiveHandle, LiveView) {
    let state = Arc::new(Mutex::new(LiveState::new(sc, rtf)));
    let (tx, rx) = mpsc::channel();
    (
        LiveHandle {
            state: state.clone(),
            commands: rx,
            closer: None,
        },
        LiveView {
            state,
            commands: tx,
        },
    )
}

impl LiveHandle {
    /// The recorder sink that feeds rows and events into the state.
    pub fn feed(&self) -> LiveFeed {
        LiveFeed(self.state.clone())
    }

    /// The next command the user gave, if any. A viewer that is gone asks for nothing.
    pub fn next_command(&self) -> Option<UserCommand> {
        self.commands.try_recv().ok()
    }

    /// Runs `close` when the run has ended, before anything is printed (the view owns the
    /// terminal until then).
    pub fn on_close(&mut self, close: impl FnOnce() + 'static) {
        self.closer = Some(Box::new(close));
    }

    /// Ends the view (see [`LiveHandle::on_close`]); later calls do nothing.
    pub fn close_view(&mut self) {
        if let Some(close) = self.closer.take() {
            close();
        }
    }

    /// Changes the state (ECU list, pause flag, notices) from the supervision loop.
    pub fn update(&self, f: impl FnOnce(&mut LiveState)) {
        let mut st = lock(&self.state);
        f(&mut st);
        st.version += 1;
    }

    /// Sets the ECU list (a change only if it differs: the list is refreshed every 200 ms).
    pub fn set_ecus(&self, ecus: Vec<EcuStatus>) {
        let mut st = lock(&self.state);
        if st.ecus != ecus {
            st.ecus = ecus;
            st.version += 1;
        }
    }
}

impl LiveView {
    /// Reads the state (hold it briefly: the recorder waits for it).
    pub fn read<T>(&self, f: impl FnOnce(&LiveState) -> T) -> T {
        f(&lock(&self.state))
    }

    pub fn send(&self, c: UserCommand) {
        let _ = self.commands.send(c);
    }
}

/// The recorder's sink into a [`LiveState`].
pub struct LiveFeed(Shared);

impl RecordSink for LiveFeed {
    fn row(&mut self, s: &Sample, controller: &str) -> std::io::Result<()> {
        let mut st = lock(&self.0);
        if st.names.get(s.controller).is_none_or(|n| n != controller) {
            let n = st.names.len().max(s.controller + 1);
            st.names.resize(n, "?".into());
            st.names[s.controller] = controller.to_string();
        }
        st.add_row(s);
        Ok(())
    }
    fn event(&mut self, e: &Event) -> std::io::Result<()> {
        lock(&self.0).add_event(e);
        Ok(())
    }
    fn close(&mut self, complete: bool) -> std::io::Result<()> {
        let mut st = lock(&self.0);
        st.phase = Phase::Ended { complete };
        st.version += 1;
        Ok(())
    }
}

/// Test fixtures for views: a one-controller scenario, and a row with a publication stamp and
/// a sensor -> actuator latency.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::*;
    use crate::sample::RowStamps;

    pub fn scenario() -> Scenario {
        Scenario::parse(
            "name = \"x\"\nduration_s = 1.0\n[reference]\nkind = \"step\"\nat_s = 0.5\nfrom_mps = 0.0\nto_mps = 1.0\n[controllers.a]\nkind = \"pid\"\nkp = 1.0\nki = 0.0\nkd = 0.0\n",
            std::path::Path::new("x.toml"),
        )
        .unwrap()
    }

    pub fn sample(step: u64, sent_ns: u64, s2a_ns: u64) -> Sample {
        Sample {
            step,
            t_s: step as f64 * 0.01,
            env: Default::default(),
            y: Default::default(),
            cmd: Default::default(),
            controller: 0,
            stamps: RowStamps {
                plant_sent_ns: sent_ns,
                sensor_to_actuator_ns: Some(s2a_ns),
                ..Default::default()
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::{sample, scenario};
    use super::*;

    #[test]
    fn the_last_second_window_rolls_on_the_rows_host_clock() {
        let (handle, view) = channel(&scenario(), None);
        let mut feed = handle.feed();
        // First second: 100 rows at 10 us; then one row a second later at 500 us rolls it.
        for k in 0..100 {
            feed.row(&sample(k, 1 + k * 10_000_000, 10_000), "a")
                .unwrap();
        }
        feed.row(&sample(100, 1_000_000_001, 500_000), "a").unwrap();
        feed.event(&Event {
            step: 7,
            t_s: 0.07,
            kind: EventKind::DeadlineMiss {
                link: "controller-to-plant".into(),
                late_us: None,
            },
        })
        .unwrap();
        view.read(|st| {
            assert_eq!(st.s2a.last_second.samples, 100);
            assert_eq!(st.s2a.rolls, 1, "one whole second rolled");
            assert_eq!(st.version, 102, "every row and event is a change");
            assert!((st.s2a.last_second.max_us - 10.0).abs() < 0.1);
            let all = st.s2a.since_start.percentiles();
            assert_eq!(all.samples, 101);
            assert!((all.max_us - 500.0).abs() < 1.0);
            assert_eq!(st.misses, (1, Some(7)));
            assert_eq!(st.rows.len(), 101);
            assert_eq!(st.phase, Phase::Running);
        });
        view.send(UserCommand::Swap(0));
        assert_eq!(handle.next_command(), Some(UserCommand::Swap(0)));
        assert_eq!(handle.next_command(), None);
    }
}
