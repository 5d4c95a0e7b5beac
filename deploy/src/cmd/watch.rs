//! `halo ground watch`: the live terminal dashboard. It asks the station
//! for the fleet's status and the RTA timeline every `--refresh-ms` and
//! redraws in place: one row per deputy (the cells of `status`), each
//! deputy's links, and the latest RTA interventions (the cells of
//! `timeline`). `q`, Esc or Ctrl-C quit and restore the terminal. A
//! station that stops answering is shown, not fatal: the dashboard keeps
//! asking.

use super::console::{refuse, Target};
use clap::Args;
use halo_ground::views::{status_cells, timeline_cells, STATUS_COLUMNS, TIMELINE_COLUMNS};
use halo_proto::health::LinkState;
use halo_proto::operator::{FleetStatus, StationAnswer, StationQuery, TimelineRow};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Row, Table};
use ratatui::Frame;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Args)]
#[command(
    after_help = "Examples:\n  halo ground watch                       the newest running mission under runs/\n  \
halo ground watch --run runs/20261218T101500Z-4242 --refresh-ms 500\n  \
halo ground watch --run DIR --radio-login DIR/auth/radio-observer   (read-only login)\n\n\
Keys: q, Esc or Ctrl-C quit. The same rows as `halo ground status` and `halo ground timeline`."
)]
pub struct WatchArgs {
    #[command(flatten)]
    pub target: Target,
    /// How often to ask the station, ms.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(100..=60_000))]
    pub refresh_ms: u64,
    /// How long to wait for each answer, ms.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u32).range(1..=60_000))]
    pub timeout_ms: u32,
}

/// What the dashboard shows: the latest answers, and why the last ask failed.
#[derive(Debug, Default)]
pub struct View {
    pub mission: String,
    pub status: Option<FleetStatus>,
    pub timeline: Vec<TimelineRow>,
    /// Interventions before the ones shown.
    pub timeline_left_off: u64,
    pub error: Option<String>,
    /// Wall seconds since the last good answer.
    pub age_s: f64,
}

fn link_color(s: LinkState) -> Color {
    match s {
        LinkState::Nominal => Color::Green,
        LinkState::Degraded => Color::Yellow,
        LinkState::Lost => Color::Red,
    }
}

/// Draw one frame of `v`.
pub fn draw(f: &mut Frame, v: &View) {
    let n = v.status.as_ref().map_or(0, |s| s.deputies.len()) as u16;
    let [head, fleet, links, timeline, foot] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(n.max(1) + 3),
        Constraint::Length(n.max(1) + 2),
        Constraint::Min(4),
        Constraint::Length(1),
    ])
    .areas(f.area());

    let mut title = vec![Span::styled(
        format!(" halo · mission {} ", v.mission),
        Style::default().add_modifier(Modifier::BOLD),
    )];
    if let Some(s) = &v.status {
        title.push(Span::raw(format!(
            " station up {:.0} s · answered {:.1} s ago ",
            s.station_up_s, v.age_s
        )));
    }
    if let Some(e) = &v.error {
        title.push(Span::styled(
            format!(" {e} "),
            Style::default().fg(Color::Red),
        ));
    }
    f.render_widget(Paragraph::new(Line::from(title)), head);

    // The fleet: the cells of `status` without the links (shown below).
    let deputies = v
        .status
        .as_ref()
        .map(|s| s.deputies.as_slice())
        .unwrap_or(&[]);
    let rows: Vec<Row> = deputies
        .iter()
        .map(|d| {
            let c = status_cells(d);
            Row::new(c[..13].to_vec()).style(match d.mode.as_str() {
                "override" => Style::default().fg(Color::Cyan),
                "parked" | "unheard" => Style::default().fg(Color::Yellow),
                _ => Style::default(),
            })
        })
        .collect();
    let widths = [3, 16, 11, 7, 9, 7, 11, 4, 6, 7, 6, 22, 8].map(Constraint::Length);
    let table = Table::new(rows, widths)
        .header(
            Row::new(STATUS_COLUMNS[..13].to_vec())
                .style(Style::default().add_modifier(Modifier::BOLD)),
        )
        .block(Block::bordered().title(if deputies.is_empty() {
            " fleet (the station has heard no deputy yet) "
        } else {
            " fleet "
        }));
    f.render_widget(table, fleet);

    // Links: the station's view of each ground link, each deputy's of its own.
    let lines: Vec<Line> = deputies
        .iter()
        .map(|d| {
            let mut spans = vec![
                Span::raw(format!("{:>3}  ground (station's view) ", d.id)),
                Span::styled(
                    d.ground_link.to_string(),
                    Style::default().fg(link_color(d.ground_link)),
                ),
                Span::raw("   its own view:"),
            ];
            for l in &d.links {
                spans.push(Span::raw(format!(" {}:", l.peer)));
                spans.push(Span::styled(
                    l.state.to_string(),
                    Style::default().fg(link_color(l.state)),
                ));
            }
            spans.push(Span::raw(format!(
                "   records {} (missing {})",
                d.telemetry_records, d.records_missing
            )));
            Line::from(spans)
        })
        .collect();
    f.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" links ")),
        links,
    );

    // The RTA timeline, newest at the bottom, as many as fit.
    let fit = timeline.height.saturating_sub(3) as usize;
    let shown = &v.timeline[v.timeline.len().saturating_sub(fit)..];
    let rows: Vec<Row> = shown
        .iter()
        .map(|r| Row::new(timeline_cells(r).to_vec()))
        .collect();
    let earlier = v.timeline_left_off + (v.timeline.len() - shown.len()) as u64;
    let widths = [
        Constraint::Length(9),
        Constraint::Length(3),
        Constraint::Length(10),
        Constraint::Length(10),
        Constraint::Length(9),
        Constraint::Min(20),
    ];
    let table = Table::new(rows, widths)
        .header(
            Row::new(TIMELINE_COLUMNS.to_vec())
                .style(Style::default().add_modifier(Modifier::BOLD)),
        )
        .block(Block::bordered().title(format!(" RTA timeline ({earlier} earlier) ")));
    f.render_widget(table, timeline);
    f.render_widget(
        Paragraph::new(" q / Esc / Ctrl-C: quit")
            .style(Style::default().add_modifier(Modifier::DIM)),
        foot,
    );
}

/// Ask the station for status and timeline; update `v`.
async fn refresh(net: &halo_link::NetArgs, timeout: Duration, v: &mut View, last_ok: &mut Instant) {
    let status = halo_ground::operator::ask(net, StationQuery::Status, timeout).await;
    let timeline = halo_ground::operator::ask(
        net,
        StationQuery::Timeline {
            deputy: None,
            since_t_s: None,
        },
        timeout,
    )
    .await;
    match (status, timeline) {
        (Ok(StationAnswer::Status(s)), Ok(StationAnswer::Timeline { rows, left_off })) => {
            v.status = Some(s);
            v.timeline = rows;
            v.timeline_left_off = left_off;
            v.error = None;
            *last_ok = Instant::now();
        }
        (Err(e), _) | (_, Err(e)) => v.error = Some(format!("no answer: {e}")),
        _ => v.error = Some("the station answered another question".to_string()),
    }
    v.age_s = last_ok.elapsed().as_secs_f64();
}

/// Whether a key press asks to quit.
fn quits(e: &Event) -> bool {
    match e {
        Event::Key(k) if k.kind == KeyEventKind::Press => {
            matches!(k.code, KeyCode::Char('q') | KeyCode::Esc)
                || (k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL))
        }
        _ => false,
    }
}

pub fn run(args: WatchArgs) -> anyhow::Result<ExitCode> {
    let net = match args.target.resolve() {
        Ok(n) => n,
        Err(e) => return refuse(e),
    };
    let rt = super::runtime()?;
    let timeout = Duration::from_millis(u64::from(args.timeout_ms));
    let mut v = View {
        mission: net.mission.clone(),
        ..View::default()
    };
    let mut last_ok = Instant::now();
    // First answer before the screen is taken: a mission that is not
    // running is an error on a normal terminal, exit status 2.
    rt.block_on(refresh(&net, timeout, &mut v, &mut last_ok));
    if let Some(e) = &v.error {
        return refuse(anyhow::anyhow!("{e}"));
    }
    let mut terminal = ratatui::init();
    let every = Duration::from_millis(args.refresh_ms);
    let result = (|| -> anyhow::Result<()> {
        let mut next = Instant::now() + every;
        loop {
            terminal.draw(|f| draw(f, &v))?;
            let wait = next.saturating_duration_since(Instant::now());
            if event::poll(wait)? {
                if quits(&event::read()?) {
                    return Ok(());
                }
                continue;
            }
            rt.block_on(refresh(&net, timeout, &mut v, &mut last_ok));
            next = Instant::now() + every;
        }
    })();
    ratatui::restore();
    result.map(|()| ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use halo_proto::health::LinkView;
    use halo_proto::operator::DeputyStatus;
    use halo_proto::telemetry::BindingConstraint;
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    fn deputy(id: u32, mode: &str) -> DeputyStatus {
        DeputyStatus {
            id,
            mode: mode.to_string(),
            overriding: None,
            policy: Some("balanced".into()),
            t_s: Some(550.0),
            r_hill_m: Some([40.0, 20.0, 0.0]),
            range_m: Some(44.7),
            speed_mps: Some(0.12),
            delta_v_used_mps: Some(0.28),
            delta_v_budget_mps: Some(20.0),
            points_seen_own: Some(45),
            coverage_fleet: Some(0.46),
            rta_stepped_in_last_60_s: 2,
            rta_intervened_ticks: Some(38),
            rta_binding: vec!["speed_limit".into()],
            ground_link: LinkState::Degraded,
            links: vec![LinkView {
                peer: halo_proto::health::Node::Ground,
                state: LinkState::Nominal,
                silent_s: Some(0.1),
                missing: 0.0,
            }],
            telemetry_records: 551,
            records_missing: 3,
        }
    }

    fn screen(v: &View) -> String {
        let mut t = Terminal::new(TestBackend::new(150, 24)).unwrap();
        t.draw(|f| draw(f, v)).unwrap();
        let buf = t.backend().buffer().clone();
        (0..buf.area.height)
            .map(|y| {
                (0..buf.area.width)
                    .map(|x| buf[(x, y)].symbol())
                    .collect::<String>()
                    + "\n"
            })
            .collect()
    }

    #[test]
    fn the_dashboard_shows_the_fleet_its_links_and_the_rta_timeline() {
        let v = View {
            mission: "m-42".into(),
            status: Some(FleetStatus {
                deputies: vec![deputy(1, "autonomous"), deputy(2, "parked")],
                station_up_s: 61.0,
            }),
            timeline: (0..30)
                .map(|i| TimelineRow {
                    deputy: 1 + i % 2,
                    t_s: f64::from(i) * 10.0,
                    intervened: true,
                    binding: vec![BindingConstraint {
                        name: "keep_in_zone".into(),
                        h: -0.25,
                        slack: 0.0,
                    }],
                    correction_n: 0.5,
                    fallback: None,
                })
                .collect(),
            timeline_left_off: 4,
            error: None,
            age_s: 0.4,
        };
        let s = screen(&v);
        assert!(s.contains("mission m-42"), "{s}");
        assert!(s.contains("station up 61 s"), "{s}");
        for col in ["range [m]", "Δv [m/s]", "binding", "ground"] {
            assert!(s.contains(col), "{col}: {s}");
        }
        assert!(s.contains("autonomous") && s.contains("parked"), "{s}");
        assert!(s.contains("0.28/20.0") && s.contains("46.0%"), "{s}");
        assert!(s.contains("ground (station's view) degraded"), "{s}");
        assert!(s.contains("records 551 (missing 3)"), "{s}");
        // The newest interventions fit at the bottom; the rest are counted.
        assert!(
            s.contains("290.0") && s.contains("keep_in_zone (-0.250)"),
            "{s}"
        );
        assert!(!s.contains("   0.0 "), "{s}");
        let shown = s.matches("stepped in").count() as u64;
        assert!(s.contains(&format!("({} earlier)", 4 + 30 - shown)), "{s}");
        assert!(s.contains("q / Esc / Ctrl-C: quit"), "{s}");
    }

    #[test]
    fn an_empty_fleet_and_a_silent_station_are_said() {
        let v = View {
            mission: "m".into(),
            status: Some(FleetStatus {
                deputies: Vec::new(),
                station_up_s: 1.0,
            }),
            error: Some("no answer: the mission is gone".into()),
            ..View::default()
        };
        let s = screen(&v);
        assert!(s.contains("heard no deputy yet"), "{s}");
        assert!(s.contains("no answer: the mission is gone"), "{s}");
    }

    #[test]
    fn q_escape_and_ctrl_c_quit_and_other_keys_do_not() {
        use ratatui::crossterm::event::KeyEvent;
        let key = |c, m| Event::Key(KeyEvent::new(c, m));
        assert!(quits(&key(KeyCode::Char('q'), KeyModifiers::NONE)));
        assert!(quits(&key(KeyCode::Esc, KeyModifiers::NONE)));
        assert!(quits(&key(KeyCode::Char('c'), KeyModifiers::CONTROL)));
        assert!(!quits(&key(KeyCode::Char('c'), KeyModifiers::NONE)));
        assert!(!quits(&key(KeyCode::Char('x'), KeyModifiers::NONE)));
    }
}
