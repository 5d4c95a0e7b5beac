//! `halo fault`: inject a fault into a running `halo up` mission, through
//! its launcher (the control socket in the run folder), which applies it
//! and records it in `summary.json` → `faults`.

use anyhow::Context;
use clap::Args;
use halo_world::scenario::faults::{Fault, FaultKind, FaultTarget};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

#[derive(Debug, Args)]
#[command(
    after_help = "Targets: ground:K (deputy K's ground link), crosslink:J-K, partition:A,B/C,ground \
(every link across the split), deputy:K, ground (the station), dynamics.\n\
Kinds: black-hole, reset, delay, loss, bandwidth (links; loss needs iptables and root; the mission must run with link relays: `halo up --faults`, \
or a [[faults]] plan with a link fault); kill, stop, restart (processes).\n\n\
Examples:\n  halo fault crosslink:1-2 black-hole --for 300\n  \
halo fault ground:2 delay --delay-ms 400 --jitter-ms 100 --for 600\n  \
halo fault ground:1 bandwidth --rate-kbps 16 --for 600\n  \
halo fault partition:1,2/3,ground black-hole --for 300\n  halo fault deputy:3 stop --for 60\n  \
halo fault --run runs/20261218T101500Z-4242 ground restart"
)]
pub struct FaultArgs {
    /// What fails.
    pub target: FaultTarget,
    /// How it fails.
    pub kind: FaultKind,
    /// For how long, mission seconds (0: to the end; a restart starts the process again after it).
    #[arg(long = "for", value_name = "S", default_value_t = 0.0)]
    pub for_s: f64,
    /// `delay`: hold every byte this long, ms.
    #[arg(long, default_value_t = 0.0)]
    pub delay_ms: f64,
    /// `delay`: plus up to this much more, ms.
    #[arg(long, default_value_t = 0.0)]
    pub jitter_ms: f64,
    /// `loss`: the share of packets dropped at random, percent.
    #[arg(long, default_value_t = 0.0)]
    pub loss_percent: f64,
    /// `bandwidth`: at most this many kilobits per second each way.
    #[arg(long, default_value_t = 0.0)]
    pub rate_kbps: f64,
    /// The mission's run folder (default: the newest under runs/ that is still running).
    #[arg(long, value_name = "DIR")]
    pub run: Option<PathBuf>,
    /// Print the answer as one JSON line.
    #[arg(long)]
    pub json: bool,
}

fn ask(run: &Path, fault: &Fault) -> anyhow::Result<serde_json::Value> {
    let sock = run.join("control.sock");
    let mut s = std::os::unix::net::UnixStream::connect(&sock).with_context(|| {
        format!(
            "cannot reach the mission's launcher at {} (has the mission ended?)",
            sock.display()
        )
    })?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    writeln!(s, "{}", serde_json::to_string(fault)?)?;
    let mut line = String::new();
    BufReader::new(&s)
        .read_line(&mut line)
        .context("no answer from the launcher")?;
    serde_json::from_str(&line).with_context(|| format!("the launcher answered {line:?}"))
}

pub fn run(args: FaultArgs) -> anyhow::Result<ExitCode> {
    let fault = Fault {
        target: args.target,
        kind: args.kind,
        at_s: 0.0,
        for_s: args.for_s,
        delay_ms: args.delay_ms,
        jitter_ms: args.jitter_ms,
        loss_percent: args.loss_percent,
        rate_kbps: args.rate_kbps,
    };
    fault.check().map_err(anyhow::Error::msg)?;
    let run = match args.run {
        Some(r) => r,
        None => super::newest_live_run()?,
    };
    let answer = ask(&run, &fault)?;
    let ok = answer["ok"] == true;
    if args.json {
        println!("{answer}");
    } else if ok {
        println!(
            "{} {}: injected into {}",
            fault.target,
            fault.kind,
            run.display()
        );
    } else {
        eprintln!(
            "error: {} {} refused: {}",
            fault.target,
            fault.kind,
            answer["error"].as_str().unwrap_or("(no reason)")
        );
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
