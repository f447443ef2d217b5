//! `forkflow monitor`'s full-screen dashboard (ratatui): one block per robot — FSM state and the
//! cause of its last transition, pose and speed, control-loop latency, the machines, and every
//! node with its health (a lost one in red). It refreshes once a second from a background
//! snapshot, so the screen never freezes on a slow network; `q`, Esc or Ctrl-C quits.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use ratatui::Frame;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyModifiers};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Row, Table};
use runtime::watch::{RobotView, Watcher, snapshot};

/// Draws one frame: the header, then a block per robot (or "no robot").
pub fn draw(frame: &mut Frame, endpoint: &str, robots: &[RobotView], age: Option<Duration>) {
    let area = frame.area();
    let [head, body] = Layout::vertical([Constraint::Length(1), Constraint::Min(0)]).areas(area);
    let age = age.map_or("waiting for the first snapshot".to_string(), |a| {
        format!("snapshot {:.1} s old", a.as_secs_f64())
    });
    frame.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled(
                "forkflow monitor",
                Style::default().add_modifier(Modifier::BOLD),
            ),
            Span::raw(format!("  {endpoint}  {age}  (q to quit)")),
        ])),
        head,
    );
    if robots.is_empty() {
        frame.render_widget(
            Paragraph::new(format!("no robot reachable through {endpoint}"))
                .style(Style::default().fg(Color::Red))
                .block(Block::default().borders(Borders::ALL)),
            body,
        );
        return;
    }
    let heights: Vec<Constraint> = robots
        .iter()
        .map(|r| Constraint::Length(r.nodes.len() as u16 + 8))
        .collect();
    let areas = Layout::vertical(heights).split(body);
    for (r, &a) in robots.iter().zip(areas.iter()) {
        draw_robot(frame, r, a);
    }
}

fn draw_robot(frame: &mut Frame, r: &RobotView, area: Rect) {
    let block = Block::default().borders(Borders::ALL).title(format!(
        " robot {} — machines: {} ",
        r.robot,
        r.machines.join(", ")
    ));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let [facts, table] = Layout::vertical([Constraint::Length(4), Constraint::Min(0)]).areas(inner);
    let state = match &r.fsm {
        Some(f) => Line::from(vec![
            Span::raw("state   "),
            Span::styled(
                f.state.clone(),
                Style::default()
                    .fg(match f.state.as_str() {
                        "Stop" => Color::Red,
                        "Avoid" => Color::Yellow,
                        "Arrived" => Color::Green,
                        _ => Color::Cyan,
                    })
                    .add_modifier(Modifier::BOLD),
            ),
            Span::raw(format!(
                "  (from {} at {:.2} s: {})",
                f.previous, f.t_s, f.cause
            )),
        ]),
        None => Line::from("state   (no FSM output seen)"),
    };
    let pose = match &r.pose {
        Some(p) => format!(
            "pose    x {:.2} m  y {:.2} m  yaw {:.2} rad   speed {:.2} m/s  yaw rate {:.2} rad/s  (t {:.2} s)",
            p.x, p.y, p.yaw, p.v, p.omega, p.t_s
        ),
        None => "pose    (not seen)".into(),
    };
    let latency = match r.loop_latency_us {
        Some((p50, p99)) => format!("loop    p50 {p50} µs  p99 {p99} µs  (scan → command)"),
        None => "loop    (no latency reported yet)".into(),
    };
    let lost = if r.lost_nodes.is_empty() {
        Line::from("nodes   all alive")
    } else {
        Line::from(Span::styled(
            format!("nodes   LOST: {}", r.lost_nodes.join(", ")),
            Style::default().fg(Color::Red).add_modifier(Modifier::BOLD),
        ))
    };
    frame.render_widget(
        Paragraph::new(vec![state, Line::from(pose), Line::from(latency), lost]),
        facts,
    );
    let dash = |x: Option<u64>| x.map_or("-".to_string(), |v| v.to_string());
    let rows = r.nodes.iter().map(|n| {
        let style = if n.alive {
            Style::default()
        } else {
            Style::default().fg(Color::Red)
        };
        Row::new(vec![
            n.node.clone(),
            n.machine.clone().unwrap_or_else(|| "?".into()),
            if n.alive {
                "alive".into()
            } else {
                "LOST".into()
            },
            dash(n.msgs_in),
            dash(n.msgs_out),
            dash(n.restarts.map(u64::from)),
            dash(n.rejected),
            dash(n.dropped),
            dash(n.stops),
            dash(n.caps),
            dash(n.malformed),
            dash(n.overflowed),
            n.last_error.clone().unwrap_or_default(),
        ])
        .style(style)
    });
    let widths = [
        Constraint::Length(12),
        Constraint::Length(10),
        Constraint::Length(6),
        Constraint::Length(10),
        Constraint::Length(10),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(10),
        Constraint::Length(8),
        Constraint::Min(10),
    ];
    frame.render_widget(
        Table::new(rows, widths).header(
            Row::new(vec![
                "node",
                "machine",
                "",
                "in",
                "out",
                "restarts",
                "rejected",
                "dropped",
                "stops",
                "caps",
                "malformed",
                "lost",
                "last error",
            ])
            .style(Style::default().add_modifier(Modifier::BOLD)),
        ),
        table,
    );
}

/// Runs the dashboard until the user quits; returns the exit code.
pub fn run(endpoint: &str, watcher: Watcher, robot: Option<String>) -> u8 {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        loop {
            let r = snapshot(&watcher, robot.as_deref(), Duration::from_millis(1200));
            if tx.send(r).is_err() {
                return;
            }
            std::thread::sleep(Duration::from_millis(300));
        }
    });
    let mut terminal = match ratatui::try_init() {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot open the terminal: {e} (use --once for a plain snapshot)");
            return crate::exit::FAILED;
        }
    };
    let mut robots: Vec<RobotView> = Vec::new();
    let mut at: Option<Instant> = None;
    let mut error: Option<String> = None;
    let code = loop {
        while let Ok(r) = rx.try_recv() {
            match r {
                Ok(v) => {
                    robots = v;
                    at = Some(Instant::now());
                    error = None;
                }
                Err(e) => error = Some(e),
            }
        }
        let drawn = terminal.draw(|f| {
            draw(f, endpoint, &robots, at.map(|t| t.elapsed()));
            if let Some(e) = &error {
                let a = f.area();
                let last = Rect::new(a.x, a.bottom().saturating_sub(1), a.width, 1);
                f.render_widget(
                    Paragraph::new(e.as_str()).style(Style::default().fg(Color::Red)),
                    last,
                );
            }
        });
        if drawn.is_err() {
            break crate::exit::FAILED;
        }
        match event::poll(Duration::from_millis(200)) {
            Ok(true) => {
                if let Ok(Event::Key(k)) = event::read() {
                    let ctrl_c =
                        k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                    if matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) || ctrl_c {
                        break crate::exit::OK;
                    }
                }
            }
            Ok(false) => {}
            Err(_) => break crate::exit::FAILED,
        }
    };
    ratatui::restore();
    code
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn screen(robots: &[RobotView]) -> String {
        let mut t = Terminal::new(TestBackend::new(120, 24)).unwrap();
        t.draw(|f| {
            draw(
                f,
                "tls/127.0.0.1:7457",
                robots,
                Some(Duration::from_millis(400)),
            )
        })
        .unwrap();
        let buf = t.backend().buffer().clone();
        let mut s = String::new();
        for y in 0..buf.area.height {
            for x in 0..buf.area.width {
                s.push_str(buf[(x, y)].symbol());
            }
            s.push('\n');
        }
        s
    }

    #[test]
    fn the_dashboard_shows_state_pose_latency_and_each_nodes_health() {
        let s = screen(&[crate::watch::sample_robot()]);
        for want in [
            "forkflow monitor",
            "robot forklift-1 — machines: offboard, robot",
            "Avoid",
            "(from Move at 7.25 s: obstacle 3.0 m ahead on the centre line)",
            "x 4.36 m  y 0.12 m",
            "speed 0.97 m/s",
            "p50 1593 µs  p99 5398 µs",
            "LOST: planner",
            "snapshot 0.4 s old",
        ] {
            assert!(s.contains(want), "no `{want}` on the screen:\n{s}");
        }
        let bridge = s.lines().find(|l| l.contains("bridge")).unwrap();
        assert!(
            bridge.contains("alive") && bridge.contains("1234") && bridge.contains("2345"),
            "{bridge}"
        );
        let cells: Vec<&str> = bridge.split_whitespace().collect();
        assert!(cells.windows(3).any(|w| w == ["3", "5", "41"]), "{bridge}");
        let planner = s
            .lines()
            .find(|l| l.contains("planner") && !l.contains("LOST:"))
            .unwrap();
        assert!(planner.contains("LOST"), "{planner}");
    }

    #[test]
    fn no_robot_is_said_plainly() {
        let s = screen(&[]);
        assert!(
            s.contains("no robot reachable through tls/127.0.0.1:7457"),
            "{s}"
        );
    }
}
