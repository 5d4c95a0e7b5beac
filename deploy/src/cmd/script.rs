//! `halo ground script --deputy N FILE`: a command stack, as mission
//! control systems run them (Yamcs' command stacks): every line checked
//! before anything is sent, then each step sent after its delay once the
//! previous one's rule is met, and the script stopped with a clear report
//! when a step is refused, unanswered or times out.

use super::console::{refuse, ToDeputy};
use halo_proto::command::{CommandBody, Outcome};
use halo_proto::DeputyId;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

/// The file: a list of steps.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Script {
    step: Vec<Step>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Step {
    /// In the words of `halo ground` (`rta set speed_limit v0_mps 0.3`,
    /// `override hold`, `release`, …).
    command: toml::Spanned<String>,
    /// Seconds to wait before sending it (after the previous step's rule).
    #[serde(default)]
    delay_s: f64,
    /// What must come back before the next step: `applied` (default),
    /// `answered` (applied or refused: a refusal does not stop the script),
    /// or `sent` (go on at once).
    #[serde(default)]
    wait: Wait,
    /// How long to wait for its outcome, s.
    #[serde(default = "default_timeout_s")]
    timeout_s: f64,
}

fn default_timeout_s() -> f64 {
    5.0
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
enum Wait {
    #[default]
    Applied,
    Answered,
    Sent,
}

/// A checked step, ready to send.
#[derive(Debug)]
struct Checked {
    line: usize,
    body: CommandBody,
    delay_s: f64,
    wait: Wait,
    timeout_s: f64,
}

/// Every step of `text` checked, or the first bad one with its line.
fn check(text: &str) -> Result<Vec<Checked>, String> {
    let s: Script = toml::from_str(text).map_err(|e| format!("not a script: {e}"))?;
    if s.step.is_empty() {
        return Err("the script has no [[step]]".into());
    }
    let line_of = |at: usize| text[..at.min(text.len())].matches('\n').count() + 1;
    s.step
        .into_iter()
        .map(|st| {
            let line = line_of(st.command.span().start);
            let body = st
                .command
                .get_ref()
                .parse::<CommandBody>()
                .map_err(|e| format!("line {line}: {e}"))?;
            if !(st.delay_s.is_finite() && (0.0..=3600.0).contains(&st.delay_s)) {
                return Err(format!(
                    "line {line}: delay_s = {} must be in [0, 3600]",
                    st.delay_s
                ));
            }
            if !(st.timeout_s > 0.0 && st.timeout_s <= 60.0) {
                return Err(format!(
                    "line {line}: timeout_s = {} must be in (0, 60]",
                    st.timeout_s
                ));
            }
            Ok(Checked {
                line,
                body,
                delay_s: st.delay_s,
                wait: st.wait,
                timeout_s: st.timeout_s,
            })
        })
        .collect()
}

/// One step's report.
#[derive(Debug, Serialize)]
struct Done {
    line: usize,
    command: String,
    status: String,
    seq: Option<u64>,
    reason: Option<String>,
}

pub fn run(to: ToDeputy, file: &Path) -> anyhow::Result<ExitCode> {
    let text = match std::fs::read_to_string(file) {
        Ok(t) => t,
        Err(e) => return refuse(anyhow::anyhow!("cannot read {}: {e}", file.display())),
    };
    let steps = match check(&text) {
        Ok(s) => s,
        // Nothing is sent when any line is bad.
        Err(e) => return refuse(anyhow::anyhow!("{}: {e}; nothing was sent", file.display())),
    };
    let Some(deputy) = to.deputy else {
        return refuse(anyhow::anyhow!(
            "say which deputy: --deputy N (ids start at 1)"
        ));
    };
    let net = match to.target.resolve() {
        Ok(n) => n,
        Err(e) => return refuse(e),
    };
    let rt = super::runtime()?;
    let mut done = Vec::new();
    let mut stopped: Option<(ExitCode, String)> = None;
    for st in &steps {
        std::thread::sleep(Duration::from_secs_f64(st.delay_s));
        let words = st.body.to_string();
        let sent = rt.block_on(halo_ground::operator::send(
            &net,
            DeputyId(deputy),
            st.body.clone(),
            Duration::from_secs_f64(st.timeout_s),
        ));
        let (status, seq, reason, outcome) = match sent {
            Ok(o) => (
                o.outcome.status().to_string(),
                Some(o.seq),
                o.outcome.reason(),
                Some(o.outcome),
            ),
            Err(e) => ("error".to_string(), None, Some(e.to_string()), None),
        };
        if !to.json {
            println!(
                "line {:>3}: {words}: {status}{}",
                st.line,
                reason
                    .as_ref()
                    .map(|r| format!(" — {r}"))
                    .unwrap_or_default()
            );
        }
        done.push(Done {
            line: st.line,
            command: words.clone(),
            status: status.clone(),
            seq,
            reason,
        });
        let ok = match (st.wait, &outcome) {
            (Wait::Sent, _) => true,
            (Wait::Answered, Some(o)) => o.answered(),
            (Wait::Applied, Some(o)) => o.applied(),
            (_, None) => false,
        };
        if !ok {
            let code = match outcome {
                Some(Outcome::Refused(_)) => ExitCode::from(1),
                _ => ExitCode::from(2),
            };
            stopped = Some((
                code,
                format!("stopped at line {} ({words}): {status}", st.line),
            ));
            break;
        }
    }
    let left = steps.len() - done.len();
    if to.json {
        println!(
            "{}",
            serde_json::json!({
                "deputy": deputy, "steps": done, "not_sent": left,
                "stopped": stopped.as_ref().map(|(_, why)| why.clone()),
            })
        );
    } else if let Some((_, why)) = &stopped {
        println!("{why}; {left} step(s) not sent");
    } else {
        println!("done: {} step(s)", done.len());
    }
    Ok(stopped.map_or(ExitCode::SUCCESS, |(c, _)| c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_script_is_checked_whole_and_a_bad_line_is_named() {
        let good = "[[step]]\ncommand = \"override hold\"\n\n[[step]]\ncommand = \"rta set speed_limit v0_mps 0.3\"\ndelay_s = 2\nwait = \"answered\"\n";
        let s = check(good).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].line, s[1].line), (2, 5));
        assert_eq!(s[1].wait, Wait::Answered);
        assert_eq!(s[0].timeout_s, 5.0);
        let bad = "[[step]]\ncommand = \"release\"\n[[step]]\ncommand = \"override fly 1 2 3\"\n";
        let e = check(bad).map(|_| ()).unwrap_err();
        assert!(e.starts_with("line 4: not a command"), "{e}");
        assert!(check("[[step]]\ncommand = \"release\"\nwiat = \"sent\"\n").is_err());
        assert!(check("[[step]]\ncommand = \"release\"\ndelay_s = -1\n")
            .unwrap_err()
            .contains("line 2"));
        assert!(check("").is_err());
    }
}
