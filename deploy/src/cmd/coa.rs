//! `halo ground coa`: courses of action for one deputy, predicted from the
//! fleet's own state ([`halo_mission::coa`]), compared, selected, and
//! checked against what was then flown.

use super::console::{refuse, ToDeputy};
use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use halo_link::NetArgs;
use halo_mission::coa::{self, Course, Forecast, Prediction, Prefer, Seed, Selection};
use halo_proto::command::{Answer, CommandBody, Outcome};
use halo_proto::journal::FswJournal;
use halo_proto::DeputyId;
use halo_world::scenario::Scenario;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct CoaArgs {
    #[command(flatten)]
    pub to: ToDeputy,
    /// How far ahead to fly each course, mission s (at most to the mission's end).
    #[arg(long, global = true, default_value_t = 300.0, value_name = "S")]
    pub horizon: f64,
    /// Rank for the least Δv, or for the soonest coverage target (then Δv).
    #[arg(long, global = true, value_enum, default_value_t = PreferArg::Fuel)]
    pub prefer: PreferArg,
    /// A manual waypoint plan (TOML, below) offered as the last course.
    #[arg(long, global = true, value_name = "FILE")]
    pub plan: Option<PathBuf>,
    #[command(subcommand)]
    pub action: Option<CoaAction>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PreferArg {
    Fuel,
    Time,
}

#[derive(Debug, Clone, Subcommand)]
pub enum CoaAction {
    /// Fly course K (its number in the table) on the deputy, then predict it
    /// from the tick it was first flown and save that prediction (RUN/coa/).
    #[command(after_help = "Examples:\n  halo ground coa select --deputy 2 5\n  \
        halo ground coa select --deputy 2 12 --plan low-pass.toml --horizon 600 --json\n\n\
        Give the same --plan as when the table was made: the numbers are the table's. The command goes through the \
        station like any other (`halo ground history` shows it); the course is flown through the RTA.")]
    Select {
        #[arg(value_name = "K")]
        number: usize,
    },
    /// Compare a saved prediction (`coa select` wrote it) with the flight:
    /// the world journal's truth at each predicted tick.
    #[command(
        after_help = "Examples:\n  halo ground coa check runs/RUN/coa/deputy-2-tick-412.json\n  \
        halo ground coa check deputy-2-tick-412.json --run runs/RUN --json\n\n\
        Before the horizon has flown it compares the ticks flown so far (and says how many). Works on a finished \
        run too: only the run folder is read."
    )]
    Check {
        #[arg(value_name = "FILE")]
        file: PathBuf,
    },
}

/// A manual plan file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    name: Option<String>,
    #[serde(default = "default_arrive_m")]
    arrive_m: f64,
    waypoint: Vec<Waypoint>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Waypoint {
    r_hill_m: [f64; 3],
}

fn default_arrive_m() -> f64 {
    2.0
}

fn plan_course(path: &Path) -> anyhow::Result<Course> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the plan {}", path.display()))?;
    let p: PlanFile = toml::from_str(&text)
        .with_context(|| format!("the plan {} is not valid", path.display()))?;
    for (i, w) in p.waypoint.iter().enumerate() {
        if !w.r_hill_m.iter().all(|x| x.is_finite()) {
            anyhow::bail!(
                "the plan {}: waypoint {} is not finite",
                path.display(),
                i + 1
            );
        }
    }
    if p.waypoint.is_empty() {
        anyhow::bail!("the plan {} has no [[waypoint]]", path.display());
    }
    let command = CommandBody::FlyPlan {
        waypoints: p.waypoint.iter().map(|w| w.r_hill_m).collect(),
        arrive_m: p.arrive_m,
    };
    let name = match p.name {
        Some(n) => format!("plan {n} ({} waypoints)", p.waypoint.len()),
        None => format!("plan {} ({} waypoints)", path.display(), p.waypoint.len()),
    };
    Ok(Course { name, command })
}

/// The run folder the scenario and the world journal are read from.
fn run_dir(to: &ToDeputy) -> anyhow::Result<PathBuf> {
    let t = &to.target;
    match &t.run {
        Some(r) => Ok(r.clone()),
        None if t.names_a_mission() => {
            anyhow::bail!("coa reads the mission's scenario and world journal from its run folder: give --run DIR")
        }
        None => super::newest_live_run(),
    }
}

struct Mission {
    run: PathBuf,
    net: NetArgs,
    sc: Scenario,
}

fn mission(to: &ToDeputy) -> anyhow::Result<Mission> {
    let run = run_dir(to)?;
    let mut target = to.target.clone();
    target.run = Some(run.clone());
    let net = target.resolve()?;
    let sc = Scenario::load_with(Some(&run.join("scenario.toml")), &[])?;
    Ok(Mission { run, net, sc })
}

fn world_journal(run: &Path) -> anyhow::Result<Vec<u8>> {
    let p = run.join("world.journal");
    std::fs::read(&p).with_context(|| format!("cannot read the world journal {}", p.display()))
}

/// Every deputy's journal (a deputy that does not answer is left out).
fn journals(m: &Mission, timeout: Duration) -> anyhow::Result<Vec<FswJournal>> {
    journals_of(m, (1..=m.sc.agents.count).map(DeputyId), timeout)
}

fn journals_of(
    m: &Mission,
    ids: impl IntoIterator<Item = DeputyId>,
    timeout: Duration,
) -> anyhow::Result<Vec<FswJournal>> {
    let rt = super::runtime()?;
    let mut out = Vec::new();
    for id in ids {
        let o = rt.block_on(halo_ground::operator::send(
            &m.net,
            id,
            CommandBody::Journal,
            timeout,
        ))?;
        match o.outcome {
            Outcome::Applied(Some(Answer::Journal(j))) => out.push(*j),
            other => tracing::warn!(deputy = %id, outcome = ?other, "no journal"),
        }
    }
    Ok(out)
}

fn courses(plan: Option<&Path>) -> anyhow::Result<Vec<Course>> {
    let names: Vec<String> = halo_flight::policy::list()
        .into_iter()
        .filter_map(|(_, m)| m.ok().map(|m| m.name))
        .collect();
    let extra = plan.map(plan_course).transpose()?;
    Ok(coa::courses(&names, extra))
}

fn prefer(p: PreferArg) -> Prefer {
    match p {
        PreferArg::Fuel => Prefer::Fuel,
        PreferArg::Time => Prefer::Time,
    }
}

fn bar(len: u64) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::new(len);
    if let Ok(s) =
        indicatif::ProgressStyle::with_template("{msg:>28} [{bar:30}] {pos}/{len} courses")
    {
        pb.set_style(s.progress_chars("=> "));
    }
    pb
}

pub fn run(a: CoaArgs) -> anyhow::Result<ExitCode> {
    if !(a.horizon.is_finite() && a.horizon > 0.0 && a.horizon <= 86_400.0) {
        return refuse(anyhow::anyhow!("--horizon must be in (0, 86400] s"));
    }
    let r = match a.action.clone() {
        None => table(&a),
        Some(CoaAction::Select { number }) => select(&a, number),
        Some(CoaAction::Check { file }) => check(&a, &file),
    };
    r.or_else(refuse)
}

fn deputy(a: &CoaArgs) -> anyhow::Result<DeputyId> {
    a.to.deputy
        .map(DeputyId)
        .context("say which deputy: --deputy N (ids start at 1)")
}

/// `coa`: every course, predicted from the latest tick the whole fleet has journalled.
fn table(a: &CoaArgs) -> anyhow::Result<ExitCode> {
    let id = deputy(a)?;
    let m = mission(&a.to)?;
    let cs = courses(a.plan.as_deref())?;
    let js = journals(&m, Duration::from_millis(a.to.timeout_ms as u64))?;
    if js.is_empty() {
        anyhow::bail!("no deputy gave its journal (the warnings above say why)");
    }
    // One tick behind the slowest deputy: every crosslink message of the
    // ticks before it has been heard.
    let last = js
        .iter()
        .filter_map(|j| j.last_tick())
        .min()
        .context("no deputy has flown a tick yet")?;
    let tick = last.max(2) - 1;
    let world = world_journal(&m.run)?;
    let seed = Seed {
        sc: &m.sc,
        world_journal: &world,
        journals: &js,
        tick,
        skip: None,
    };
    let pb = bar(cs.len() as u64);
    let f = seed.forecast(id, &cs, a.horizon, |p| {
        pb.set_message(p.course.name.clone());
        pb.inc(1);
    })?;
    pb.finish_and_clear();
    let order = coa::rank(&f, prefer(a.prefer));
    if a.to.json {
        println!("{}", forecast_json(&f, &order, a.prefer));
    } else {
        print!(
            "{}",
            forecast_table(&f, &order, a.prefer, m.sc.mission.coverage_target)
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn prediction_json(number: usize, p: &Prediction) -> serde_json::Value {
    let mut v = serde_json::to_value(p).unwrap_or_default();
    v["number"] = serde_json::json!(number);
    v
}

fn forecast_json(f: &Forecast, order: &[usize], prefer: PreferArg) -> serde_json::Value {
    serde_json::json!({
        "deputy": f.deputy.0,
        "tick": f.tick,
        "t_s": f.t_s,
        "horizon_s": f.horizon_s,
        "prefer": format!("{prefer:?}").to_lowercase(),
        "ranking": order.iter().map(|i| i + 1).collect::<Vec<_>>(),
        "courses": f.predictions.iter().enumerate().map(|(i, p)| prediction_json(i + 1, p)).collect::<Vec<_>>(),
    })
}

fn row(number: usize, p: &Prediction) -> String {
    if let Some(r) = &p.refused {
        // The deputy's own words; the hint after them is for `policy set`.
        let r = r.split(" (`").next().unwrap_or(r);
        return format!("{number:>3}  {:<34} refused: {r}\n", p.course.name);
    }
    let t = p
        .time_to_target_s
        .map_or("—".to_string(), |t| format!("{t:.0}"));
    let peer = p.min_peer_m.map_or("—".to_string(), |d| format!("{d:.1}"));
    let end = p.points.last().map_or(String::new(), |q| {
        format!(
            "({:.0}, {:.0}, {:.0})",
            q.r_hill_m[0], q.r_hill_m[1], q.r_hill_m[2]
        )
    });
    format!(
        "{number:>3}  {:<34} {:>7.3} {:>8} {:>4} {:>6.1}% {:>9.1} {:>8} {:>5} {:>4}  {end}\n",
        p.course.name,
        p.delta_v_mps,
        t,
        p.points_own,
        100.0 * p.coverage_end,
        p.min_chief_m,
        peer,
        p.rta_interventions,
        p.hard_breaches,
    )
}

fn forecast_table(f: &Forecast, order: &[usize], prefer: PreferArg, target: f64) -> String {
    let mut s = format!(
        "Courses of action for deputy {} from t = {:.1} s (tick {}), {:.0} s ahead; best for {} first\n",
        f.deputy,
        f.t_s,
        f.tick,
        f.horizon_s,
        format!("{prefer:?}").to_lowercase()
    );
    s += &format!(
        "{:>3}  {:<34} {:>7} {:>8} {:>4} {:>7} {:>9} {:>8} {:>5} {:>4}  {}\n",
        "#",
        "course",
        "Δv m/s",
        &format!("to {:.0}% s", 100.0 * target),
        "pts",
        "fleet",
        "chief ≥ m",
        "peer ≥ m",
        "RTA",
        "hard",
        "ends at (Hill, m)"
    );
    for &i in order {
        s += &row(i + 1, &f.predictions[i]);
    }
    s += "\npts: points it first sees; fleet: the fleet's coverage at the end; chief, peer: closest approach; \
          RTA: interventions predicted; hard: hard breaches on the prediction's truth. \
          `halo ground coa select --deputy N K` flies course K; --json has every predicted point.\n";
    s
}

/// Poll `what` every 100 ms until it gives a value or `patience` runs out.
fn poll<T>(
    patience: Duration,
    mut what: impl FnMut() -> anyhow::Result<Option<T>>,
) -> anyhow::Result<Option<T>> {
    let until = Instant::now() + patience;
    loop {
        if let Some(v) = what()? {
            return Ok(Some(v));
        }
        if Instant::now() >= until {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `coa select K`: fly it, then predict it from the tick it was first flown.
fn select(a: &CoaArgs, number: usize) -> anyhow::Result<ExitCode> {
    let id = deputy(a)?;
    let m = mission(&a.to)?;
    let cs = courses(a.plan.as_deref())?;
    let Some(course) = number.checked_sub(1).and_then(|i| cs.get(i)) else {
        anyhow::bail!(
            "there is no course {number}: `halo ground coa --deputy {id}` numbers them 1 to {}",
            cs.len()
        );
    };
    let timeout = Duration::from_millis(a.to.timeout_ms as u64);
    let o = super::runtime()?.block_on(halo_ground::operator::send(
        &m.net,
        id,
        course.command.clone(),
        timeout,
    ))?;
    match &o.outcome {
        Outcome::Applied(_) => {}
        Outcome::Refused(r) => {
            eprintln!("deputy {id} refused course {number} ({}): {r}", course.name);
            return Ok(ExitCode::from(1));
        }
        Outcome::NoAnswer(n) => anyhow::bail!(
            "course {number} ({}): no answer from deputy {id}: {n}",
            course.name
        ),
    }
    // The tick it was first flown at, from the deputy's own journal.
    let patience = timeout.max(Duration::from_secs(10));
    let (at, tick) = poll(patience, || {
        let js = journals_of(&m, [id], timeout)?;
        Ok(js
            .iter()
            .find(|j| j.deputy == id)
            .and_then(|j| j.last_applied(&course.command))
            .and_then(|(i, t)| t.map(|t| (i, t))))
    })?
    .context(
        "the deputy applied the course but has not flown a tick since (has the mission ended?)",
    )?;
    // Every deputy past that tick, and the world journal there.
    let js = poll(patience, || {
        let js = journals(&m, timeout)?;
        Ok(js
            .iter()
            .all(|j| j.last_tick().is_some_and(|t| t > tick))
            .then_some(js))
    })?
    .context("the fleet has not flown on past the course's first tick")?;
    let world = poll(patience, || {
        let w = world_journal(&m.run)?;
        let reached = halo_world::lockstep::Lockstep::replay_to(&m.sc, &w, tick)?
            .lock
            .world
            .tick;
        Ok((reached >= tick).then_some(w))
    })?
    .context("the world journal has not reached the course's first tick")?;
    let seed = Seed {
        sc: &m.sc,
        world_journal: &world,
        journals: &js,
        tick,
        skip: Some((id, at)),
    };
    let prediction = seed.predict(id, course, a.horizon)?;
    let sel = Selection {
        deputy: id,
        number,
        tick,
        horizon_s: a.horizon,
        prediction,
    };
    let dir = m.run.join("coa");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let path = dir.join(format!("deputy-{}-tick-{tick}.json", id.0));
    std::fs::write(&path, serde_json::to_string_pretty(&sel)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    if a.to.json {
        let mut v = prediction_json(number, &sel.prediction);
        v["deputy"] = serde_json::json!(id.0);
        v["tick"] = serde_json::json!(tick);
        v["file"] = serde_json::json!(path);
        println!("{v}");
    } else {
        println!(
            "deputy {id} flies course {number} ({}) from tick {tick}; its prediction from there:",
            course.name
        );
        print!("{}", row(number, &sel.prediction));
        println!(
            "saved to {}; compare it with the flight: halo ground coa check {}",
            path.display(),
            path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `coa check FILE`: the saved prediction against the world journal's truth.
fn check(a: &CoaArgs, file: &Path) -> anyhow::Result<ExitCode> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let sel: Selection = serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not a saved course of action (`coa select` writes them)",
            file.display()
        )
    })?;
    let run = match &a.to.target.run {
        Some(r) => r.clone(),
        // RUN/coa/FILE: the run is two folders up.
        None => file
            .parent()
            .and_then(Path::parent)
            .map(Path::to_path_buf)
            .context("give --run DIR: the run the prediction was made in")?,
    };
    let sc = Scenario::load_with(Some(&run.join("scenario.toml")), &[])?;
    let c = coa::check(&sc, &world_journal(&run)?, &sel)?;
    if a.to.json {
        println!("{}", serde_json::to_value(&c)?);
    } else {
        println!(
            "deputy {} course {} ({}) from tick {}: {} of {} predicted ticks flown so far",
            c.deputy, sel.number, sel.prediction.course.name, sel.tick, c.compared, c.predicted
        );
        println!(
            "  position error: max {:.3e} m, median {:.3e} m, last {:.3e} m; velocity error max {:.3e} m/s",
            c.max_position_error_m, c.median_position_error_m, c.final_position_error_m, c.max_velocity_error_mps
        );
        println!(
            "  Δv predicted {:.6} m/s, flown {:.6} m/s{}",
            c.delta_v_predicted_mps,
            c.delta_v_flown_mps,
            if c.exact {
                "; every state equal to the bit"
            } else {
                ""
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}
