//! One frame of the dashboard: speed and reference over the last seconds, the values of the
//! newest sample, link latencies, ECUs, controllers and events.

use super::procs::ProcStats;
use crate::report::latency::Percentiles;
use crate::report::{Event, EventKind};
use crate::run::live::{EcuStatus, LiveState, Phase};
use crate::sample::Sample;
use crate::scenario::TimeMode;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Borders, Cell, Chart, Dataset, GraphType, Paragraph, Row};
use ratatui::widgets::{List, ListItem, Table};
use ratatui::Frame;

/// What the user changed in the view (not in the run).
pub struct Ui {
    /// Controller the arrow keys point at.
    pub selected: usize,
    /// Seconds of simulated time the plot shows.
    pub window_s: f64,
}

impl Default for Ui {
    fn default() -> Self {
        Self {
            selected: 0,
            window_s: 30.0,
        }
    }
}

/// A copy of what one frame shows, taken under the lock and drawn after it is released.
pub struct Snapshot {
    /// [`LiveState::version`] it was taken at.
    pub version: u64,
    pub title: String,
    pub realtime: bool,
    pub last: Option<Sample>,
    /// (t_s, v_mps) and (t_s, v_ref_mps) of the plot window.
    pub speed: Vec<(f64, f64)>,
    pub reference: Vec<(f64, f64)>,
    pub t_range: (f64, f64),
    pub v_max: f64,
    /// (link, last second, since start).
    pub links: Vec<(&'static str, Percentiles, Percentiles)>,
    pub misses: (u64, Option<u64>),
    pub rejected: (u64, Option<u64>),
    pub ecus: Vec<EcuStatus>,
    pub controllers: Vec<String>,
    pub names: Vec<String>,
    pub events: Vec<Event>,
    pub phase: Phase,
    pub paused: bool,
    pub notice: Option<String>,
    pub steps: u64,
    pub ts_s: f64,
}

/// Plot points kept per series (about two per terminal column of a wide terminal).
const PLOT_POINTS: usize = 400;
/// Events a frame lists at most.
const EVENTS_SHOWN: usize = 30;

/// The since-start percentiles of the three links, recomputed only when a second has rolled
/// or the run ended (each is a pass over a whole histogram, under the state's lock).
#[derive(Default)]
pub struct SinceStart {
    at: Option<(u64, bool)>,
    pct: [Percentiles; 3],
}

impl SinceStart {
    fn of(&mut self, st: &LiveState) -> [Percentiles; 3] {
        let key = (st.p2c.rolls, matches!(st.phase, Phase::Ended { .. }));
        if self.at != Some(key) {
            self.at = Some(key);
            self.pct = [&st.p2c, &st.c2p, &st.s2a].map(|w| w.since_start.percentiles());
        }
        self.pct
    }
}

impl Snapshot {
    /// Bounded work whatever the run's length: under twice [`PLOT_POINTS`] points per series,
    /// [`EVENTS_SHOWN`] events, and the since-start percentiles once a second.
    pub fn of(st: &LiveState, window_s: f64, since: &mut SinceStart) -> Self {
        let last = st.last().copied();
        let t_end = last.map_or(window_s, |s| s.t_s.max(window_s));
        let t_start = t_end - window_s;
        // Rows are in time order: the window is a tail found by bisection.
        let first = st.rows.partition_point(|s| s.t_s < t_start);
        let every = ((st.rows.len() - first) / PLOT_POINTS).max(1);
        let pick = |f: fn(&Sample) -> f64| -> Vec<(f64, f64)> {
            st.rows
                .range(first..)
                .step_by(every)
                .map(|s| (s.t_s, f(s)))
                .collect()
        };
        let speed = pick(|s| s.y.v_mps);
        let reference = pick(|s| s.env.v_ref_mps);
        let v_max = speed
            .iter()
            .chain(&reference)
            .map(|p| p.1)
            .fold(1.0_f64, f64::max);
        let mode = match st.mode {
            TimeMode::Lockstep => match st.rtf {
                Some(r) => format!("lockstep paced at {r}x"),
                None => "lockstep".into(),
            },
            TimeMode::Realtime => "realtime".into(),
        };
        let [p2c, c2p, s2a] = since.of(st);
        Self {
            version: st.version,
            title: format!(" cosim · {} · {mode} ", st.scenario),
            realtime: st.mode == TimeMode::Realtime,
            last,
            speed,
            reference,
            t_range: (t_start.max(0.0), t_end),
            v_max: (v_max * 1.1).ceil(),
            links: vec![
                ("plant -> controller", st.p2c.last_second, p2c),
                ("controller -> plant", st.c2p.last_second, c2p),
                ("sensor -> actuator", st.s2a.last_second, s2a),
            ],
            misses: st.misses,
            rejected: st.rejected,
            ecus: st.ecus.clone(),
            controllers: st.controllers.clone(),
            names: st.names.clone(),
            events: st.events.iter().rev().take(EVENTS_SHOWN).cloned().collect(),
            phase: st.phase.clone(),
            paused: st.paused,
            notice: st.notice.clone(),
            steps: st.steps,
            ts_s: st.ts_s,
        }
    }
}

pub fn draw(f: &mut Frame, s: &Snapshot, procs: &ProcStats, ui: &Ui) {
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([
            Constraint::Length(1),
            Constraint::Min(10),
            Constraint::Length(s.ecus.len().max(3) as u16 + 3),
            Constraint::Min(6),
            Constraint::Length(1),
        ])
        .split(f.area());
    f.render_widget(Paragraph::new(header(s)), rows[0]);
    let top = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Percentage(68), Constraint::Percentage(32)])
        .split(rows[1]);
    f.render_widget(speed_chart(s), top[0]);
    f.render_widget(now_panel(s), top[1]);
    let mid = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Percentage(55), Constraint::Percentage(45)])
        .split(rows[2]);
    f.render_widget(link_table(s), mid[0]);
    f.render_widget(ecu_table(s, procs), mid[1]);
    let low = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Length(34), Constraint::Min(20)])
        .split(rows[3]);
    f.render_widget(controller_list(s, ui), low[0]);
    f.render_widget(event_list(s, low[1]), low[1]);
    let help = "keys: 1-9 or up/down+Enter swap controller · p pause (paced lockstep) · +/- plot window · q stop";
    let footer = match &s.notice {
        Some(n) => format!("{n}  |  {help}"),
        None => help.to_string(),
    };
    f.render_widget(
        Paragraph::new(footer).style(Style::default().fg(Color::DarkGray)),
        rows[4],
    );
}

fn header(s: &Snapshot) -> Line<'static> {
    let (step, t_s) = s.last.map_or((0, 0.0), |r| (r.step, r.t_s));
    let total = s.steps as f64 * s.ts_s;
    let state = match (&s.phase, s.paused) {
        (_, true) => Span::styled(
            " PAUSED ",
            Style::default().bg(Color::Yellow).fg(Color::Black),
        ),
        (Phase::Starting, _) => Span::styled(" STARTING ", Style::default().fg(Color::Yellow)),
        (Phase::Running, _) => Span::styled(
            " RUNNING ",
            Style::default().bg(Color::Green).fg(Color::Black),
        ),
        (Phase::Ended { complete: true }, _) => {
            Span::styled(" COMPLETE ", Style::default().fg(Color::Green))
        }
        (Phase::Ended { complete: false }, _) => {
            Span::styled(" STOPPED ", Style::default().bg(Color::Red))
        }
    };
    Line::from(vec![
        Span::styled(
            s.title.clone(),
            Style::default().add_modifier(Modifier::BOLD),
        ),
        state,
        Span::raw(format!(
            " t = {t_s:.2} / {total:.1} s · step {step} / {}",
            s.steps
        )),
    ])
}

fn speed_chart(s: &Snapshot) -> Chart<'_> {
    let data = vec![
        Dataset::default()
            .name("v_ref (m/s)")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::default().fg(Color::Yellow))
            .data(&s.reference),
        Dataset::default()
            .name("v (m/s)")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::default().fg(Color::Cyan))
            .data(&s.speed),
    ];
    let (t0, t1) = s.t_range;
    Chart::new(data)
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(" speed and reference "),
        )
        .x_axis(
            Axis::default()
                .title("t (s)")
                .bounds([t0, t1])
                .labels([format!("{t0:.0}"), format!("{t1:.0}")]),
        )
        .y_axis(
            Axis::default()
                .title("m/s")
                .bounds([0.0, s.v_max])
                .labels(["0".to_string(), format!("{:.0}", s.v_max)]),
        )
}

fn now_panel(s: &Snapshot) -> Paragraph<'_> {
    let lines: Vec<Line> = match &s.last {
        None => vec![Line::from("waiting for the first sample ...")],
        Some(r) => {
            let name = s.names.get(r.controller).map_or("?", |n| n.as_str());
            [
                format!("speed      {:8.3} m/s", r.y.v_mps),
                format!("reference  {:8.3} m/s", r.env.v_ref_mps),
                format!("error      {:8.3} m/s", r.env.v_ref_mps - r.y.v_mps),
                format!("command u  {:8.2} %", r.cmd.u_pct),
                format!("accel pedal{:8.2} %", r.y.throttle_pct),
                format!("brake pedal{:8.2} %", r.y.brake_pct),
                format!("gains of `{name}`"),
                format!(
                    "  kp {:.4}  ki {:.4}  kd {:.4}",
                    r.cmd.kp, r.cmd.ki, r.cmd.kd
                ),
                format!("wind       {:8.3} m/s", r.env.wind_mps),
                format!("slope      {:8.3} deg", r.env.slope_rad.to_degrees()),
                format!("SOC        {:8.2} %", r.y.soc * 100.0),
            ]
            .into_iter()
            .map(Line::from)
            .collect()
        }
    };
    Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(" now "))
}

fn us(v: f64) -> String {
    if v >= 10_000.0 {
        format!("{:.1}ms", v / 1000.0)
    } else {
        format!("{v:.0}us")
    }
}

fn link_table(s: &Snapshot) -> Table<'_> {
    let rows: Vec<Row> = s
        .links
        .iter()
        .map(|(name, last, all)| {
            Row::new(vec![
                Cell::from(*name),
                Cell::from(us(last.p50_us)),
                Cell::from(us(last.p99_us)),
                Cell::from(us(last.max_us)),
                Cell::from(us(all.p50_us)),
                Cell::from(us(all.p99_us)),
                Cell::from(us(all.max_us)),
            ])
        })
        .collect();
    let widths = [
        Constraint::Length(20),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
    ];
    Table::new(rows, widths)
        .header(
            Row::new([
                "link", "1s p50", "1s p99", "1s max", "all p50", "all p99", "all max",
            ])
            .style(Style::default().add_modifier(Modifier::BOLD)),
        )
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(" latency ")
                .title_bottom(faults_line(s)),
        )
}

/// Deadline misses and rejected commands, with the step of the last one.
fn faults_line(s: &Snapshot) -> Line<'static> {
    let at = |x: Option<u64>| x.map_or(String::new(), |k| format!(" (last at step {k})"));
    let style = |n: u64| match n {
        0 => Style::default().fg(Color::Green),
        _ => Style::default().fg(Color::Red).add_modifier(Modifier::BOLD),
    };
    Line::from(vec![
        Span::styled(
            format!(" deadline misses {}{} ", s.misses.0, at(s.misses.1)),
            style(s.misses.0),
        ),
        Span::styled(
            format!(" rejected commands {}{} ", s.rejected.0, at(s.rejected.1)),
            style(s.rejected.0),
        ),
    ])
}

fn ecu_table<'a>(s: &'a Snapshot, procs: &ProcStats) -> Table<'a> {
    let rows: Vec<Row> = s
        .ecus
        .iter()
        .map(|e| {
            let (state, style) = match &e.exit {
                None => ("alive".to_string(), Style::default().fg(Color::Green)),
                Some(x) => (format!("dead: {x}"), Style::default().fg(Color::Red)),
            };
            let cpu = procs
                .cpu_pct
                .get(&e.pid)
                .map_or("-".into(), |c| format!("{c:.0}%"));
            let sched = procs
                .sched
                .get(&e.pid)
                .cloned()
                .unwrap_or_else(|| "-".into());
            Row::new(vec![
                Cell::from(e.label.clone()),
                Cell::from(e.pid.to_string()),
                Cell::from(state).style(style),
                Cell::from(cpu),
                Cell::from(sched),
            ])
        })
        .collect();
    let widths = [
        Constraint::Min(14),
        Constraint::Length(8),
        Constraint::Length(16),
        Constraint::Length(6),
        Constraint::Length(8),
    ];
    Table::new(rows, widths)
        .header(
            Row::new(["ECU", "pid", "state", "cpu", "sched"])
                .style(Style::default().add_modifier(Modifier::BOLD)),
        )
        .block(Block::default().borders(Borders::ALL).title(" ECUs "))
}

fn controller_list<'a>(s: &'a Snapshot, ui: &Ui) -> List<'a> {
    let active = s.last.map(|r| r.controller);
    let items: Vec<ListItem> = s
        .controllers
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let mark = if active == Some(i) { "▶" } else { " " };
            let mut style = Style::default();
            if active == Some(i) {
                style = style.fg(Color::Green).add_modifier(Modifier::BOLD);
            }
            if ui.selected == i {
                style = style.add_modifier(Modifier::REVERSED);
            }
            ListItem::new(format!("{mark} {} {name}", i + 1)).style(style)
        })
        .collect();
    let mut items = items;
    if let Some(i) = active.filter(|i| *i >= s.controllers.len()) {
        let name = s.names.get(i).map_or("?", |n| n.as_str());
        items.push(ListItem::new(format!("▶ {name}")).style(Style::default().fg(Color::Red)));
    }
    List::new(items).block(
        Block::default()
            .borders(Borders::ALL)
            .title(" controllers "),
    )
}

fn event_text(e: &Event) -> String {
    let what = match &e.kind {
        EventKind::Swap {
            from,
            to,
            bump_pct,
            cause,
        } => format!("swap {from} -> {to} ({cause}, bump {bump_pct:.2} %)"),
        EventKind::Fault { ecu, what } => format!("fault {ecu}: {what}"),
        EventKind::Action { what } => what.clone(),
        EventKind::DeadlineMiss { link, .. } => format!("deadline miss on {link}"),
    };
    format!("{:9.2} s  step {:7}  {what}", e.t_s, e.step)
}

fn event_list(s: &Snapshot, area: Rect) -> List<'_> {
    let n = area.height.saturating_sub(2) as usize;
    let items: Vec<ListItem> = s
        .events
        .iter()
        .take(n)
        .map(|e| ListItem::new(event_text(e)))
        .collect();
    let title = if s.realtime {
        " events (newest first) "
    } else {
        " events (newest first; lockstep: steps of simulated time) "
    };
    List::new(items).block(Block::default().borders(Borders::ALL).title(title))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::RecordSink;
    use crate::run::live::channel;
    use crate::run::live::fixtures::{sample, scenario};

    #[test]
    fn a_snapshot_is_bounded_and_recomputes_the_since_start_figures_once_a_second() {
        let (handle, view) = channel(&scenario(), None);
        let mut feed = handle.feed();
        // A minute of rows (more than a frame plots), every one 10 us sensor -> actuator.
        for k in 0..6000 {
            feed.row(&sample(k, 1 + k * 10_000_000, 10_000), "a")
                .unwrap();
        }
        let mut since = SinceStart::default();
        let s = view.read(|st| Snapshot::of(st, 600.0, &mut since));
        assert!(
            (PLOT_POINTS / 2..=2 * PLOT_POINTS).contains(&s.speed.len()),
            "{} points",
            s.speed.len()
        );
        assert_eq!(s.speed.len(), s.reference.len());
        assert_eq!(s.links[2].2.samples, 6000);
        // A row within the same second: the frame's copy moves, the since-start figures wait.
        feed.row(&sample(6000, 59_995_000_001, 900_000), "a")
            .unwrap();
        let s = view.read(|st| Snapshot::of(st, 30.0, &mut since));
        assert_eq!(s.links[2].2.samples, 6000, "not recomputed within a second");
        assert!(s.speed.len() <= 2 * PLOT_POINTS && s.t_range.1 > 59.9);
        // The next second rolls: recomputed, the 900 us row included.
        feed.row(&sample(6001, 61_000_000_001, 10_000), "a")
            .unwrap();
        let s = view.read(|st| Snapshot::of(st, 30.0, &mut since));
        assert_eq!(s.links[2].2.samples, 6002);
        assert!(s.links[2].2.max_us > 800.0);
        assert!(s.version > 6000);
    }
}
