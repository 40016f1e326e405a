//! `run --live`: a terminal dashboard (ratatui on crossterm) of a running network, redrawn about
//! 10 times a second on its own thread from the [`LiveView`] the supervisor feeds; keys go back
//! as [`UserCommand`]s. It reads only what the supervisor collects anyway and never blocks it.
//!
//! Kept out of the ECUs' way: the thread runs at nice 19 and off the CPUs a run pins its chain
//! to; a frame is drawn only when something changed, from a bounded copy of the state (at most
//! a few hundred plot points, the since-start percentiles once a second), and ratatui's layout
//! cache keeps the constraint solver out of the steady state (measured in docs/observe.md).
//!
//! The terminal (raw mode, alternate screen, hidden cursor) is restored on every way out: the
//! normal end and an error (the [`Dashboard`] guard's drop), a panic on any thread (a panic
//! hook), SIGINT/SIGTERM (the supervisor ends the run, then the guard drops; in raw mode Ctrl-C
//! is a key and stops the run like `q`). Only SIGKILL leaves it to `reset`.
//!
//! - `view`: the layout and widgets of one frame.
//! - `procs`: CPU share and scheduler of the ECU processes, from /proc.

mod procs;
mod view;

use crate::run::live::{LiveView, UserCommand};
use ratatui::backend::CrosstermBackend;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::crossterm::{cursor, execute, terminal};
use ratatui::Terminal;
use std::io::IsTerminal;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Redraw period (about 10 Hz).
pub const FRAME: Duration = Duration::from_millis(100);
/// The drawing thread's nice value: the lowest time-sharing priority, behind the recording
/// loop (the ECUs of a realtime run, under SCHED_FIFO, preempt it anyway).
const NICE: i32 = 19;

#[derive(Debug, thiserror::Error)]
pub enum DashboardError {
    #[error("--live draws a dashboard on a terminal, but {0} is not a terminal; run it in a terminal (or under tmux/screen), or drop --live")]
    NoTerminal(&'static str),
    #[error("setting up the terminal: {0}")]
    Io(#[from] std::io::Error),
}

/// Whether the terminal is in dashboard mode (so restoring twice is harmless).
static ACTIVE: AtomicBool = AtomicBool::new(false);

/// Leaves raw mode and the alternate screen and shows the cursor, if the dashboard set them.
pub fn restore_terminal() {
    if ACTIVE.swap(false, Ordering::SeqCst) {
        let _ = terminal::disable_raw_mode();
        let _ = execute!(
            std::io::stdout(),
            terminal::LeaveAlternateScreen,
            cursor::Show
        );
    }
    restore_stderr();
}

fn install_panic_hook() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            restore_terminal();
            previous(info);
        }));
    });
}

/// File in the output directory that takes the supervisor's and ECUs' stderr while the
/// dashboard owns the terminal (a warning would otherwise tear the picture).
pub const LOG_FILE: &str = "live-stderr.log";

/// stderr sent to a file until dropped (or until [`restore_terminal`], e.g. on a panic, so
/// the panic message reaches the user).
struct StderrToFile;

/// The terminal's stderr while it points to the file (-1: not redirected).
static SAVED_STDERR: AtomicI32 = AtomicI32::new(-1);

fn restore_stderr() {
    let saved = SAVED_STDERR.swap(-1, Ordering::SeqCst);
    if saved >= 0 {
        // SAFETY: puts the saved descriptor back as fd 2 and closes the copy.
        unsafe {
            libc::dup2(saved, 2);
            libc::close(saved);
        }
    }
}

impl StderrToFile {
    fn open(path: &Path) -> std::io::Result<Self> {
        use std::os::fd::AsRawFd;
        let file = crate::report::create_replacing(path)?;
        // SAFETY: dup/dup2 on descriptors we own; the file stays open as fd 2 after it drops.
        unsafe {
            let saved = libc::dup(2);
            if saved < 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::dup2(file.as_raw_fd(), 2) < 0 {
                libc::close(saved);
                return Err(std::io::Error::last_os_error());
            }
            SAVED_STDERR.store(saved, Ordering::SeqCst);
            Ok(Self)
        }
    }
}

impl Drop for StderrToFile {
    fn drop(&mut self) {
        restore_stderr();
    }
}

/// The running dashboard; dropping it stops the drawing thread and restores the terminal.
pub struct Dashboard {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    _stderr: Option<StderrToFile>,
}

impl Dashboard {
    /// Takes over the terminal and starts drawing `view`; stderr goes to `out`/[`LOG_FILE`]
    /// meanwhile. Refuses without a terminal.
    /// Its thread runs at the lowest time-sharing priority (nice [`NICE`]) and off
    /// `chain_cpus`, the CPUs the run pins its ECUs to.
    pub fn start(
        view: LiveView,
        out: &Path,
        chain_cpus: Vec<usize>,
    ) -> Result<Self, DashboardError> {
        if !std::io::stdout().is_terminal() {
            return Err(DashboardError::NoTerminal("standard output"));
        }
        if !std::io::stdin().is_terminal() {
            return Err(DashboardError::NoTerminal("standard input"));
        }
        std::fs::create_dir_all(out)?;
        let stderr = StderrToFile::open(&out.join(LOG_FILE))?;
        install_panic_hook();
        terminal::enable_raw_mode()?;
        ACTIVE.store(true, Ordering::SeqCst);
        if let Err(e) = execute!(std::io::stdout(), terminal::EnterAlternateScreen) {
            restore_terminal();
            return Err(e.into());
        }
        let term = match Terminal::new(CrosstermBackend::new(std::io::stdout())) {
            Ok(t) => t,
            Err(e) => {
                restore_terminal();
                return Err(e.into());
            }
        };
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("dashboard".into())
            .spawn(move || {
                bus::rt_sched::lower_this_thread(NICE, &chain_cpus);
                if let Err(e) = draw_loop(term, &view, &flag) {
                    restore_terminal();
                    tracing::error!("dashboard stopped: {e}");
                }
            })?;
        Ok(Self {
            stop,
            thread: Some(thread),
            _stderr: Some(stderr),
        })
    }
}

impl Drop for Dashboard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        restore_terminal();
        // Then stderr again, so what the run prints next reaches the user.
        self._stderr.take();
    }
}

type Term = Terminal<CrosstermBackend<std::io::Stdout>>;

/// Draws at most every [`FRAME`], and only when something changed (the run's state, the CPU
/// shares, a key, the terminal's size), and handles keys until `stop`.
fn draw_loop(mut term: Term, view: &LiveView, stop: &AtomicBool) -> std::io::Result<()> {
    let mut ui = view::Ui::default();
    let mut procs = procs::ProcStats::default();
    let mut since = view::SinceStart::default();
    let mut shown: Option<view::Snapshot> = None;
    // A key or a resize: draw at once, from a fresh copy.
    let mut dirty = true;
    let mut next_frame = Instant::now();
    while !stop.load(Ordering::SeqCst) {
        let now = Instant::now();
        if now >= next_frame {
            let drawn = shown.as_ref().filter(|_| !dirty).map(|s| s.version);
            let fresh = view.read(|st| {
                (drawn != Some(st.version)).then(|| view::Snapshot::of(st, ui.window_s, &mut since))
            });
            let changed = fresh.is_some();
            if let Some(s) = fresh {
                shown = Some(s);
            }
            if let Some(snap) = &shown {
                let sampled = procs.refresh(&snap.ecus);
                if changed || sampled || dirty {
                    term.draw(|f| view::draw(f, snap, &procs, &ui))?;
                }
            }
            dirty = false;
            next_frame = now + FRAME;
        }
        let wait = next_frame.saturating_duration_since(Instant::now());
        if event::poll(wait)? {
            match event::read()? {
                Event::Key(k) if k.kind != KeyEventKind::Release => {
                    let n = view.read(|st| st.controllers.len());
                    if let Some(cmd) = key_command(&mut ui, k.code, k.modifiers, n) {
                        view.send(cmd);
                    }
                    dirty = true;
                    next_frame = Instant::now();
                }
                Event::Resize(..) => {
                    dirty = true;
                    next_frame = Instant::now();
                }
                _ => {}
            }
        }
    }
    Ok(())
}

/// What a key asks for; arrow keys move the selection of the controller list.
fn key_command(
    ui: &mut view::Ui,
    code: KeyCode,
    mods: KeyModifiers,
    controllers: usize,
) -> Option<UserCommand> {
    match code {
        KeyCode::Char('q') | KeyCode::Esc => Some(UserCommand::Stop),
        KeyCode::Char('c') if mods.contains(KeyModifiers::CONTROL) => Some(UserCommand::Stop),
        KeyCode::Char('p') => Some(UserCommand::TogglePause),
        KeyCode::Char(d @ '1'..='9') => {
            let i = d as usize - '1' as usize;
            (i < controllers).then(|| {
                ui.selected = i;
                UserCommand::Swap(i)
            })
        }
        KeyCode::Up => {
            ui.selected = ui.selected.saturating_sub(1);
            None
        }
        KeyCode::Down => {
            ui.selected = (ui.selected + 1).min(controllers.saturating_sub(1));
            None
        }
        KeyCode::Enter => (ui.selected < controllers).then_some(UserCommand::Swap(ui.selected)),
        KeyCode::Char('+') => {
            ui.window_s = (ui.window_s * 2.0).min(600.0);
            None
        }
        KeyCode::Char('-') => {
            ui.window_s = (ui.window_s / 2.0).max(5.0);
            None
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_map_to_the_commands_the_issue_names() {
        let mut ui = view::Ui::default();
        let none = KeyModifiers::NONE;
        assert_eq!(
            key_command(&mut ui, KeyCode::Char('2'), none, 3),
            Some(UserCommand::Swap(1))
        );
        assert_eq!(key_command(&mut ui, KeyCode::Char('4'), none, 3), None);
        assert_eq!(key_command(&mut ui, KeyCode::Down, none, 3), None);
        assert_eq!(
            key_command(&mut ui, KeyCode::Enter, none, 3),
            Some(UserCommand::Swap(2))
        );
        assert_eq!(key_command(&mut ui, KeyCode::Down, none, 3), None);
        assert_eq!(ui.selected, 2, "the selection stops at the last controller");
        assert_eq!(
            key_command(&mut ui, KeyCode::Char('p'), none, 3),
            Some(UserCommand::TogglePause)
        );
        assert_eq!(
            key_command(&mut ui, KeyCode::Char('c'), KeyModifiers::CONTROL, 3),
            Some(UserCommand::Stop)
        );
        assert_eq!(
            key_command(&mut ui, KeyCode::Char('q'), none, 3),
            Some(UserCommand::Stop)
        );
    }
}
