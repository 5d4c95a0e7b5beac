//! Who may do what on the radio: logins, the ground router's access
//! control, and per-run credentials.
//!
//! zenoh's own mechanisms (1.10.2, `auth_usrpwd`): the ground station's
//! router holds a dictionary of `user:password` lines and refuses, at
//! `open`, any client with no login, an unknown user or a wrong password;
//! its access control then lets each login put, declare and query only the
//! keys of its role. The role is in the login's name:
//!
//! | login | may |
//! |---|---|
//! | `deputy-<k>` | put its own downlink, acks and heartbeat, hold its own liveliness token; hear only its own commands and the ground's heartbeat and liveliness |
//! | `operator`, `operator-<name>` | query `ground/command/<login>` (send commands, in its own name) and `ground/query` |
//! | `observer`, `observer-<name>` | query `ground/query` only (status, timeline, history) |
//!
//! Anything else is denied. The station is the router: its own session is
//! never filtered on the way in (zenoh's ACL filters transports), and
//! what it sends each client is filtered on the way out, so only deputy
//! *k* ever receives `deputy/<k>/command`. The login name is what the
//! station records as the operator of a command.
//!
//! Crosslinks (deputy ↔ deputy, zenoh peers) are authenticated with one
//! fleet login: each deputy's crosslink listener refuses a neighbour
//! without it. They carry no per-deputy access control (a deputy that
//! holds the fleet login could speak for another on its own crosslinks).

use crate::LinkError;
use halo_proto::keys::{Keys, UserName};
use halo_proto::DeputyId;
use serde_json::{json, Value};
use std::io::Read;
use std::path::Path;

/// What a radio login may do, from its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RadioRole {
    Deputy(DeputyId),
    Operator,
    Observer,
}

impl RadioRole {
    /// The role a login name stands for, if any.
    pub fn of(user: &UserName) -> Option<Self> {
        let u = user.as_str();
        if let Some(k) = u.strip_prefix("deputy-") {
            // Canonical numbers only: `deputy-03` is not deputy 3.
            return k
                .parse::<u32>()
                .ok()
                .filter(|n| *n >= 1 && n.to_string() == k)
                .map(|n| RadioRole::Deputy(DeputyId(n)));
        }
        let is = |role: &str| u == role || u.starts_with(&format!("{role}-"));
        if is("operator") {
            Some(RadioRole::Operator)
        } else if is("observer") {
            Some(RadioRole::Observer)
        } else {
            None
        }
    }
}

/// One login: a user name and its password (a `user:password` line, the
/// format of zenoh's dictionary file).
#[derive(Clone, PartialEq, Eq)]
pub struct Login {
    pub user: UserName,
    password: String,
}

impl std::fmt::Debug for Login {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Login({}:…)", self.user)
    }
}

fn bad(path: &Path, reason: impl std::fmt::Display) -> LinkError {
    LinkError::BadSetting {
        setting: path.display().to_string(),
        reason: reason.to_string(),
    }
}

impl Login {
    /// A login with a fresh random password (128 bits from the kernel).
    pub fn fresh(user: UserName) -> Result<Self, LinkError> {
        let mut b = [0u8; 16];
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut b))
            .map_err(|e| bad(Path::new("/dev/urandom"), e))?;
        let password = b.iter().map(|x| format!("{x:02x}")).collect();
        Ok(Self { user, password })
    }

    /// Parse one `user:password` line.
    pub fn parse(line: &str) -> Result<Self, String> {
        let (u, p) = line
            .trim()
            .split_once(':')
            .ok_or_else(|| "expected a `user:password` line".to_string())?;
        let user = UserName::new(u).map_err(|e| e.to_string())?;
        if p.is_empty() || p.contains(char::is_whitespace) {
            return Err(format!("the password of `{user}` is empty or has spaces"));
        }
        Ok(Self {
            user,
            password: p.to_string(),
        })
    }

    /// The `user:password` line.
    pub fn line(&self) -> String {
        format!("{}:{}", self.user, self.password)
    }

    /// Read a login file (its first non-empty line).
    pub fn load(path: &Path) -> Result<Self, LinkError> {
        let text = std::fs::read_to_string(path).map_err(|e| bad(path, e))?;
        let line = text
            .lines()
            .find(|l| !l.trim().is_empty())
            .ok_or_else(|| bad(path, "the login file is empty"))?;
        Self::parse(line).map_err(|e| bad(path, e))
    }

    /// Write the login file, readable by its owner only.
    pub fn save(&self, path: &Path) -> Result<(), LinkError> {
        write_private(path, &format!("{}\n", self.line()))
    }
}

/// Write `text` to `path`, mode 0600 (created or truncated).
pub fn write_private(path: &Path, text: &str) -> Result<(), LinkError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| bad(path, e))
}

/// Read a dictionary file: every login in it (blank lines skipped), each
/// with a role (a name with none is an error: it could do nothing).
pub fn load_dictionary(path: &Path) -> Result<Vec<(Login, RadioRole)>, LinkError> {
    let text = std::fs::read_to_string(path).map_err(|e| bad(path, e))?;
    let mut out: Vec<(Login, RadioRole)> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let login = Login::parse(line).map_err(|e| bad(path, format!("line {}: {e}", i + 1)))?;
        let role = RadioRole::of(&login.user).ok_or_else(|| {
            bad(
                path,
                format!(
                    "line {}: `{}` has no role: a radio login is deputy-<k>, operator[-name] or observer[-name]",
                    i + 1,
                    login.user
                ),
            )
        })?;
        if out.iter().any(|(l, _)| l.user == login.user) {
            return Err(bad(path, format!("line {}: `{}` twice", i + 1, login.user)));
        }
        out.push((login, role));
    }
    if out.is_empty() {
        return Err(bad(path, "the dictionary has no login"));
    }
    Ok(out)
}

pub(crate) fn set_value(cfg: &mut zenoh::Config, key: &str, v: &Value) -> Result<(), LinkError> {
    cfg.insert_json5(key, &v.to_string())
        .map_err(|e| LinkError::BadSetting {
            setting: key.to_string(),
            reason: e.to_string(),
        })
}

/// Log in with `login` on a session about to open.
pub fn log_in(cfg: &mut zenoh::Config, login: &Login) -> Result<(), LinkError> {
    set_value(
        cfg,
        "transport/auth/usrpwd/user",
        &json!(login.user.as_str()),
    )?;
    set_value(
        cfg,
        "transport/auth/usrpwd/password",
        &json!(login.password),
    )
}

/// Require every connecting node to log in with one of `dictionary`'s
/// logins (a `user:password` file).
pub fn require_login(cfg: &mut zenoh::Config, dictionary: &Path) -> Result<(), LinkError> {
    set_value(
        cfg,
        "transport/auth/usrpwd/dictionary_file",
        &json!(dictionary.display().to_string()),
    )
}

/// The ground router's access control for `users` (module docs: the
/// table). Deny by default; one subject and a few rules per login (zenoh's
/// ACL has no templates).
pub fn radio_access_control(keys: &Keys, users: &[(UserName, RadioRole)]) -> Value {
    let ground_hb = keys.ground_heartbeat();
    let ground_alive = keys.ground_alive();
    let mut rules = vec![
        // The station's declarations (its subscribers, queryables and
        // liveliness subscribers) must reach every client, or a client's
        // declared publisher sends nothing; the key must cover the
        // station's wildcards.
        rule(
            "station-declarations",
            &[
                "declare_subscriber",
                "declare_queryable",
                "declare_liveliness_subscriber",
            ],
            "egress",
            &[keys.all()],
        ),
    ];
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for (user, role) in users {
        let u = user.as_str();
        let mut own = Vec::new();
        let mut add =
            |rules: &mut Vec<Value>, what: &str, msgs: &[&str], flow: &str, k: Vec<String>| {
                let id = format!("{u}-{what}");
                rules.push(rule(&id, msgs, flow, &k));
                own.push(id);
            };
        match role {
            RadioRole::Deputy(d) => {
                let d = *d;
                add(
                    &mut rules,
                    "uplink",
                    &["put"],
                    "ingress",
                    vec![keys.downlink(d), keys.ack(d), keys.heartbeat(d)],
                );
                add(
                    &mut rules,
                    "alive",
                    &["liveliness_token"],
                    "ingress",
                    vec![keys.radio_alive(d)],
                );
                add(
                    &mut rules,
                    "listen",
                    &["declare_subscriber"],
                    "ingress",
                    vec![keys.command(d), ground_hb.clone()],
                );
                add(
                    &mut rules,
                    "ground-alive",
                    &["declare_liveliness_subscriber", "liveliness_query"],
                    "ingress",
                    vec![ground_alive.clone()],
                );
                add(
                    &mut rules,
                    "downlink",
                    &["put"],
                    "egress",
                    vec![keys.command(d), ground_hb.clone()],
                );
                add(
                    &mut rules,
                    "ground-token",
                    &["liveliness_token", "reply"],
                    "egress",
                    vec![ground_alive.clone()],
                );
            }
            RadioRole::Operator => {
                let qs = vec![keys.ground_command(user), keys.ground_query()];
                add(&mut rules, "ask", &["query"], "ingress", qs.clone());
                add(&mut rules, "answers", &["reply"], "egress", qs);
            }
            RadioRole::Observer => {
                add(
                    &mut rules,
                    "ask",
                    &["query"],
                    "ingress",
                    vec![keys.ground_query()],
                );
                add(
                    &mut rules,
                    "answers",
                    &["reply"],
                    "egress",
                    vec![keys.ground_query()],
                );
            }
        }
        own.push("station-declarations".to_string());
        subjects.push(json!({ "id": u, "usernames": [u] }));
        policies.push(json!({ "id": u, "subjects": [u], "rules": own }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

fn rule(id: &str, messages: &[&str], flow: &str, key_exprs: &[String]) -> Value {
    json!({
        "id": id,
        "messages": messages,
        "flows": [flow],
        "permission": "allow",
        "key_exprs": key_exprs,
    })
}

/// How the ground station's radio is opened to its clients.
#[derive(Debug, Clone)]
pub enum RadioGate {
    /// Logins from this dictionary file, each limited to its role.
    Secured(std::path::PathBuf),
    /// Anyone who reaches the endpoint may do anything (explicit, logged).
    Insecure,
}

/// Secure a router's configuration: logins from `dictionary`, access
/// control from their roles. Returns the logins it admits.
pub fn secure_router(
    cfg: &mut zenoh::Config,
    keys: &Keys,
    dictionary: &Path,
) -> Result<Vec<(UserName, RadioRole)>, LinkError> {
    let users: Vec<(UserName, RadioRole)> = load_dictionary(dictionary)?
        .into_iter()
        .map(|(l, r)| (l.user, r))
        .collect();
    require_login(cfg, dictionary)?;
    set_value(cfg, "access_control", &radio_access_control(keys, &users))?;
    Ok(users)
}

/// Every login of a run: the dictionary lines of the ground router and
/// each login by name, written into `dir` (0600 each) by `halo up` and
/// `halo keys`.
#[derive(Debug, Clone)]
pub struct RunLogins {
    /// `radio-users`: the ground router's dictionary.
    pub dictionary: std::path::PathBuf,
    /// `radio-deputy-<k>`, one per deputy.
    pub deputies: Vec<std::path::PathBuf>,
    /// `radio-operator`, `radio-observer`.
    pub operator: std::path::PathBuf,
    pub observer: std::path::PathBuf,
    /// `fleet`: the crosslinks' login (and their listeners' dictionary).
    pub fleet: std::path::PathBuf,
}

impl RunLogins {
    /// Draw fresh logins for `deputies` deputies, one operator and one
    /// observer, and write them into `dir`.
    pub fn generate(dir: &Path, deputies: u32) -> Result<Self, LinkError> {
        std::fs::create_dir_all(dir).map_err(|e| bad(dir, e))?;
        let user = |s: &str| UserName::new(s).map_err(|e| bad(dir, e));
        let mut dictionary = String::new();
        let mut one = |name: &str| -> Result<std::path::PathBuf, LinkError> {
            let login = Login::fresh(user(name)?)?;
            dictionary.push_str(&login.line());
            dictionary.push('\n');
            let path = dir.join(format!("radio-{name}"));
            login.save(&path)?;
            Ok(path)
        };
        let deputies = (1..=deputies)
            .map(|k| one(&format!("deputy-{k}")))
            .collect::<Result<Vec<_>, _>>()?;
        let operator = one("operator")?;
        let observer = one("observer")?;
        let dict_path = dir.join("radio-users");
        write_private(&dict_path, &dictionary)?;
        // The fleet login's role name is never a radio role: it cannot log
        // in to the ground router.
        let fleet = dir.join("fleet");
        Login::fresh(user("fleet")?)?.save(&fleet)?;
        Ok(Self {
            dictionary: dict_path,
            deputies,
            operator,
            observer,
            fleet,
        })
    }

    /// The logins `generate` wrote into `dir`, if it did.
    pub fn find(dir: &Path) -> Option<Self> {
        let dictionary = dir.join("radio-users");
        if !dictionary.is_file() {
            return None;
        }
        let mut deputies = Vec::new();
        for k in 1.. {
            let p = dir.join(format!("radio-deputy-{k}"));
            if !p.is_file() {
                break;
            }
            deputies.push(p);
        }
        Some(Self {
            dictionary,
            deputies,
            operator: dir.join("radio-operator"),
            observer: dir.join("radio-observer"),
            fleet: dir.join("fleet"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn user(s: &str) -> UserName {
        UserName::new(s).unwrap()
    }

    #[test]
    fn roles_come_from_the_login_name() {
        assert_eq!(
            RadioRole::of(&user("deputy-3")),
            Some(RadioRole::Deputy(DeputyId(3)))
        );
        assert_eq!(RadioRole::of(&user("deputy-0")), None);
        assert_eq!(RadioRole::of(&user("deputy-03")), None);
        assert_eq!(RadioRole::of(&user("deputy-x")), None);
        assert_eq!(RadioRole::of(&user("operator")), Some(RadioRole::Operator));
        assert_eq!(
            RadioRole::of(&user("operator-alice")),
            Some(RadioRole::Operator)
        );
        assert_eq!(RadioRole::of(&user("operators")), None);
        assert_eq!(
            RadioRole::of(&user("observer-bob")),
            Some(RadioRole::Observer)
        );
        assert_eq!(RadioRole::of(&user("fleet")), None);
        assert_eq!(RadioRole::of(&user("station")), None);
    }

    #[test]
    fn a_login_line_round_trips_and_bad_lines_are_refused() {
        let l = Login::parse("operator-alice:s3cret").unwrap();
        assert_eq!(l.user.as_str(), "operator-alice");
        assert_eq!(Login::parse(&l.line()).unwrap(), l);
        assert!(Login::parse("no-colon").is_err());
        assert!(Login::parse("a/b:pw").is_err());
        assert!(Login::parse("alice:").is_err());
        assert!(!format!("{l:?}").contains("s3cret"));
    }

    #[test]
    fn generated_logins_are_private_distinct_and_found_again() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("halo-auth-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let g = RunLogins::generate(&dir, 2).unwrap();
        let dict = load_dictionary(&g.dictionary).unwrap();
        let names: Vec<&str> = dict.iter().map(|(l, _)| l.user.as_str()).collect();
        assert_eq!(names, ["deputy-1", "deputy-2", "operator", "observer"]);
        let mut passwords: Vec<String> = dict.iter().map(|(l, _)| l.password.clone()).collect();
        passwords.sort();
        passwords.dedup();
        assert_eq!(passwords.len(), 4);
        for p in [&g.dictionary, &g.operator, &g.fleet, &g.deputies[1]] {
            let mode = std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o600, "{}", p.display());
        }
        assert_eq!(Login::load(&g.deputies[0]).unwrap(), dict[0].0);
        let found = RunLogins::find(&dir).unwrap();
        assert_eq!(found.deputies, g.deputies);
        // A dictionary line without a role is refused with its line number.
        std::fs::write(dir.join("bad"), "operator:x\n\nmallory:y\n").unwrap();
        let e = load_dictionary(&dir.join("bad")).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("mallory"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn each_deputy_may_put_only_its_own_keys_and_hear_only_its_own_commands() {
        let keys = Keys::new("m").unwrap();
        let acl = radio_access_control(
            &keys,
            &[
                (user("deputy-1"), RadioRole::Deputy(DeputyId(1))),
                (user("observer"), RadioRole::Observer),
            ],
        );
        assert_eq!(acl["default_permission"], "deny");
        let rule = |id: &str| {
            acl["rules"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| r["id"] == id)
                .cloned()
                .unwrap()
        };
        assert_eq!(
            rule("deputy-1-uplink")["key_exprs"],
            json!([
                "halo/m/deputy/1/downlink",
                "halo/m/deputy/1/ack",
                "halo/m/deputy/1/heartbeat"
            ])
        );
        assert_eq!(
            rule("deputy-1-downlink")["key_exprs"],
            json!(["halo/m/deputy/1/command", "halo/m/ground/heartbeat"])
        );
        assert_eq!(
            rule("observer-ask")["key_exprs"],
            json!(["halo/m/ground/query"])
        );
        let policies = acl["policies"].as_array().unwrap();
        assert_eq!(policies.len(), 2);
        // Nothing of the observer's may reach a command key.
        let observer_rules: Vec<String> = policies[1]["rules"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_str().unwrap().to_string())
            .collect();
        for r in observer_rules
            .iter()
            .filter(|r| *r != "station-declarations")
        {
            assert!(!rule(r).to_string().contains("command"), "{r}");
        }
    }
}
