//! `--ros-args`, read as rcl reads them: what `ros2 run` and launch files pass a node.
//!
//! - `-r`/`--remap [node:]from:=to`: a topic or service name (`rostopic://` or `rosservice://`
//!   before `from` limits the rule to one kind); `__node:=name` (or `__name:=`) and `__ns:=/ns`
//!   rename the node itself. The first rule that matches a name wins.
//! - `-p`/`--param [node:]name:=value` (the value is YAML) and `--params-file FILE` (the ROS 2
//!   form `node_name: ros__parameters: {...}`, node names fully qualified or not, `*` and `**`
//!   wildcards as in `/**:`). Later sources win; within a file a section that names the node wins
//!   over a wildcard one.
//! - `--log-level LEVEL` and `--log-level logger:=LEVEL` (debug, info, warn, error, fatal; a
//!   logger is a `tracing` target, `.` for `::`: `panda_sim`, `graph.play`, `rustdds`).
//! - `--enable-rosout-logs`/`--disable-rosout-logs`, `--enable-stdout-logs`/`--disable-stdout-logs`,
//!   and the two `--*-external-lib-logs` flags (no external logging library here: accepted, no effect).
//!
//! `--ros-args` starts the section, `--` (or the end) ends it; there may be several. [`split`] takes
//! them out of a command line so clap sees only the node's own arguments; [`args`] and [`global`]
//! are the process's, which every [`GraphNode`](crate::GraphNode) applies, as rcl applies its
//! global arguments to every node of a process.
use serde_yaml::Value;
use std::ffi::OsString;
use std::path::Path;
use std::sync::OnceLock;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RosArgsError {
    #[error("{0} needs a value")]
    MissingValue(String),
    #[error("remap rule {rule:?}: {why}")]
    BadRemap { rule: String, why: String },
    #[error("parameter rule {rule:?}: {why}")]
    BadParam { rule: String, why: String },
    #[error("params file {path}: {why}")]
    ParamsFile { path: String, why: String },
    #[error("--log-level {0:?}: the level is one of debug, info, warn, error, fatal (optionally logger:=level)")]
    BadLogLevel(String),
    #[error("{0} is not supported by nerfpush nodes")]
    Unsupported(String),
    #[error("unknown ROS argument {0:?} (known: -r/--remap, -p/--param, --params-file, --log-level, --enable/--disable-rosout-logs, --enable/--disable-stdout-logs)")]
    Unknown(String),
    #[error("a ROS argument that is not UTF-8: {0:?}")]
    NotUnicode(OsString),
}

/// Which names a remap rule applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NameKind {
    Topic,
    Service,
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct Remap {
    /// Only for the node of this (original) base name.
    node: Option<String>,
    /// Only for topics or only for services; both when `None`.
    kind: Option<NameKind>,
    from: String,
    to: String,
}

/// One parameter value for the nodes that `node` (a fully qualified name, maybe with wildcards)
/// matches.
#[derive(Debug, Clone, PartialEq)]
struct ParamRule {
    node: String,
    name: String,
    value: Value,
    origin: String,
    /// A name the node does not declare is an error (`-p`, a section naming the node), rather than
    /// a value meant for other nodes (a wildcard section).
    strict: bool,
}

/// A parameter value a node is started with, and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub name: String,
    pub value: Value,
    /// `-p name:=value` or `params file F (section S)`.
    pub origin: String,
    pub strict: bool,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    remaps: Vec<Remap>,
    node_names: Vec<(Option<String>, String)>,
    namespaces: Vec<(Option<String>, String)>,
    params: Vec<ParamRule>,
    /// `(logger, level)`; `None` is the default level.
    log_levels: Vec<(Option<String>, String)>,
    rosout_logs: Option<bool>,
    stdout_logs: Option<bool>,
}

/// Splits a command line into the arguments outside `--ros-args ... [--]` (the program name
/// first, as clap wants it) and the ROS arguments.
pub fn split<I: IntoIterator<Item = OsString>>(
    argv: I,
) -> Result<(Vec<OsString>, RosArgs), RosArgsError> {
    let mut rest = Vec::new();
    let mut ros = RosArgs::default();
    let mut argv = argv.into_iter();
    let mut in_ros = false;
    while let Some(arg) = argv.next() {
        if !in_ros {
            if arg == "--ros-args" {
                in_ros = true;
            } else {
                rest.push(arg);
            }
            continue;
        }
        let flag = arg
            .to_str()
            .ok_or_else(|| RosArgsError::NotUnicode(arg.clone()))?
            .to_string();
        let mut value = || -> Result<String, RosArgsError> {
            let v = argv
                .next()
                .ok_or_else(|| RosArgsError::MissingValue(flag.clone()))?;
            v.into_string().map_err(RosArgsError::NotUnicode)
        };
        match flag.as_str() {
            "--" => in_ros = false,
            "--ros-args" => {}
            "-r" | "--remap" => ros.add_remap(&value()?)?,
            "-p" | "--param" => ros.add_param(&value()?)?,
            "--params-file" => {
                let path = value()?;
                ros.params.extend(load_params_file(Path::new(&path))?);
            }
            "--log-level" => ros.add_log_level(&value()?)?,
            "--enable-rosout-logs" => ros.rosout_logs = Some(true),
            "--disable-rosout-logs" => ros.rosout_logs = Some(false),
            "--enable-stdout-logs" => ros.stdout_logs = Some(true),
            "--disable-stdout-logs" => ros.stdout_logs = Some(false),
            "--enable-external-lib-logs" | "--disable-external-lib-logs" => {}
            "-e" | "--enclave" | "--log-config-file" | "--log-file-name" => {
                return Err(RosArgsError::Unsupported(flag))
            }
            _ => return Err(RosArgsError::Unknown(flag)),
        }
    }
    Ok((rest, ros))
}

static GLOBAL: OnceLock<(Vec<OsString>, RosArgs)> = OnceLock::new();

fn global_split() -> &'static (Vec<OsString>, RosArgs) {
    GLOBAL.get_or_init(|| match split(std::env::args_os()) {
        Ok(s) => s,
        Err(e) => {
            // A bad command line ends the program as clap ends it for its own arguments.
            eprintln!("error: --ros-args: {e}");
            std::process::exit(2)
        }
    })
}

/// The process's ROS arguments (from its command line, read once). A malformed one ends the
/// process with its reason and status 2, as a bad flag does.
pub fn global() -> &'static RosArgs {
    &global_split().1
}

/// The process's command line without its ROS arguments: `Args::parse_from(graph::ros_args::args())`.
pub fn args() -> Vec<OsString> {
    global_split().0.clone()
}

/// Splits `[node:]rest` at the first `:` that is not part of `:=` or `://`.
fn node_prefix(rule: &str) -> (Option<&str>, &str) {
    let Some(assign) = rule.find(":=") else {
        return (None, rule);
    };
    let head = &rule[..assign];
    match head.find(':') {
        Some(i) if !head[i..].starts_with("://") => (Some(&head[..i]), &rule[i + 1..]),
        _ => (None, rule),
    }
}

fn valid_token(t: &str) -> bool {
    !t.is_empty()
        && !t.starts_with(|c: char| c.is_ascii_digit())
        && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A node's base name: `[A-Za-z_][A-Za-z0-9_]*`.
fn valid_base_name(n: &str) -> bool {
    valid_token(n)
}

/// A fully qualified namespace: `/`, or `/a/b` of valid tokens.
fn valid_namespace(ns: &str) -> bool {
    ns == "/" || (ns.starts_with('/') && ns[1..].split('/').all(valid_token))
}

/// `name` fully qualified for node `node` in namespace `ns`: `~` is the node's private namespace,
/// `{node}` and `{ns}` are substituted, a relative name goes under `ns`.
pub fn expand_name(name: &str, ns: &str, node: &str) -> Result<String, String> {
    let ns_trim = ns.trim_end_matches('/');
    let private = format!("{ns_trim}/{node}");
    let mut n = name
        .replace("{node}", node)
        .replace("{ns}", ns_trim)
        .replace("{namespace}", ns_trim);
    if n == "~" {
        n = private.clone();
    } else if let Some(rest) = n.strip_prefix("~/") {
        n = format!("{private}/{rest}");
    } else if !n.starts_with('/') {
        n = format!("{ns_trim}/{n}");
    }
    if n.len() < 2 || n.ends_with('/') || !n[1..].split('/').all(valid_token) {
        return Err(format!("{name:?} is not a valid ROS name"));
    }
    Ok(n)
}

impl RosArgs {
    /// Parses the ROS arguments alone (`-r a:=b -p x:=1 ...`, no `--ros-args`).
    pub fn parse<S: AsRef<str>>(args: &[S]) -> Result<RosArgs, RosArgsError> {
        let argv = std::iter::once(OsString::from("--ros-args"))
            .chain(args.iter().map(|a| OsString::from(a.as_ref())));
        Ok(split(argv)?.1)
    }

    pub fn is_empty(&self) -> bool {
        *self == RosArgs::default()
    }

    fn add_remap(&mut self, rule: &str) -> Result<(), RosArgsError> {
        let bad = |why: &str| RosArgsError::BadRemap {
            rule: rule.to_string(),
            why: why.to_string(),
        };
        let (node, body) = node_prefix(rule);
        if let Some(n) = node {
            if !valid_base_name(n) {
                return Err(bad("the node before ':' is not a node name"));
            }
        }
        let (from, to) = body
            .split_once(":=")
            .ok_or_else(|| bad("a rule is from:=to"))?;
        let node = node.map(str::to_string);
        match from {
            "__node" | "__name" => {
                if !valid_base_name(to) {
                    return Err(bad(
                        "a node name is letters, digits and _, not starting with a digit",
                    ));
                }
                self.node_names.push((node, to.to_string()));
            }
            "__ns" => {
                let ns = match to.trim_end_matches('/') {
                    "" if to.starts_with('/') => "/",
                    ns => ns,
                };
                if !valid_namespace(ns) {
                    return Err(bad("a namespace is absolute: /a/b"));
                }
                self.namespaces.push((node, ns.to_string()));
            }
            _ => {
                let (kind, from) = if let Some(f) = from.strip_prefix("rostopic://") {
                    (Some(NameKind::Topic), f)
                } else if let Some(f) = from.strip_prefix("rosservice://") {
                    (Some(NameKind::Service), f)
                } else {
                    (None, from)
                };
                // Both sides must expand to valid names (in any namespace).
                for side in [from, to] {
                    expand_name(side, "/", "node").map_err(|e| bad(&e))?;
                }
                self.remaps.push(Remap {
                    node,
                    kind,
                    from: from.to_string(),
                    to: to.to_string(),
                });
            }
        }
        Ok(())
    }

    fn add_param(&mut self, rule: &str) -> Result<(), RosArgsError> {
        let bad = |why: String| RosArgsError::BadParam {
            rule: rule.to_string(),
            why,
        };
        let (node, body) = node_prefix(rule);
        let (name, text) = body
            .split_once(":=")
            .ok_or_else(|| bad("a parameter rule is name:=value".into()))?;
        if name.is_empty() || !name.split('.').all(valid_token) {
            return Err(bad(format!("{name:?} is not a parameter name")));
        }
        let value: Value =
            serde_yaml::from_str(text).map_err(|e| bad(format!("the value is not YAML: {e}")))?;
        if value.is_null() {
            return Err(bad("no value (quote an empty string: name:=\"''\")".into()));
        }
        let node = node.map_or_else(|| "/**".to_string(), normalize_node_key);
        self.params.push(ParamRule {
            node,
            name: name.to_string(),
            value,
            origin: format!("-p {rule}"),
            strict: true,
        });
        Ok(())
    }

    fn add_log_level(&mut self, arg: &str) -> Result<(), RosArgsError> {
        let (logger, level) = match arg.split_once(":=") {
            Some((l, v)) if !l.is_empty() => (Some(l.to_string()), v),
            Some(_) => return Err(RosArgsError::BadLogLevel(arg.to_string())),
            None => (None, arg),
        };
        let level = match level.to_ascii_lowercase().as_str() {
            "debug" => "debug",
            "info" => "info",
            "warn" | "warning" => "warn",
            // tracing has no level above error.
            "error" | "fatal" => "error",
            _ => return Err(RosArgsError::BadLogLevel(arg.to_string())),
        };
        self.log_levels.push((logger, level.to_string()));
        Ok(())
    }

    /// The node's namespace and base name: `__ns`/`__node` rules (the first that applies wins)
    /// over `ns` and `name`.
    pub fn node_identity(&self, ns: &str, name: &str) -> (String, String) {
        let applies = |n: &Option<String>| n.as_deref().is_none_or(|n| n == name);
        let ns = self
            .namespaces
            .iter()
            .find(|(n, _)| applies(n))
            .map_or(ns.to_string(), |(_, v)| v.clone());
        let name = self
            .node_names
            .iter()
            .find(|(n, _)| applies(n))
            .map_or(name.to_string(), |(_, v)| v.clone());
        (ns, name)
    }

    /// `name` as node `node` in namespace `ns` uses it: fully qualified, then remapped by the
    /// first rule that matches.
    pub fn resolve(
        &self,
        name: &str,
        kind: NameKind,
        ns: &str,
        node: &str,
    ) -> Result<String, String> {
        let expanded = expand_name(name, ns, node)?;
        for r in &self.remaps {
            if r.node.as_deref().is_some_and(|n| n != node) || r.kind.is_some_and(|k| k != kind) {
                continue;
            }
            if expand_name(&r.from, ns, node)? == expanded {
                return expand_name(&r.to, ns, node);
            }
        }
        Ok(expanded)
    }

    /// The parameter values for node `fqn` (`/ns/name`), each name once with its last value, in
    /// the order the names first appear.
    pub fn overrides_for(&self, fqn: &str) -> Vec<Override> {
        let mut out: Vec<Override> = Vec::new();
        for r in self.params.iter().filter(|r| node_matches(&r.node, fqn)) {
            match out.iter_mut().find(|o| o.name == r.name) {
                Some(o) => {
                    o.value = r.value.clone();
                    o.origin = r.origin.clone();
                    o.strict |= r.strict;
                }
                None => out.push(Override {
                    name: r.name.clone(),
                    value: r.value.clone(),
                    origin: r.origin.clone(),
                    strict: r.strict,
                }),
            }
        }
        out
    }

    /// Whether logs go to `/rosout` (`--disable-rosout-logs` turns it off).
    pub fn rosout_logs(&self) -> bool {
        self.rosout_logs.unwrap_or(true)
    }

    /// Whether logs go to stderr (`--disable-stdout-logs` turns it off; ROS calls the console
    /// stdout, our nodes keep stdout for their output).
    pub fn stdout_logs(&self) -> bool {
        self.stdout_logs.unwrap_or(true)
    }

    /// `base` (a `tracing` filter, `RUST_LOG`'s form) with the `--log-level`s: a default level
    /// replaces `base`'s, a `logger:=level` adds `logger=level`.
    pub fn log_filter(&self, base: &str) -> String {
        let mut directives: Vec<String> = base
            .split(',')
            .map(str::trim)
            .filter(|d| !d.is_empty())
            .map(str::to_string)
            .collect();
        for (logger, level) in &self.log_levels {
            match logger {
                None => {
                    // A directive without a target is the default level.
                    directives.retain(|d| d.contains('=') || d.contains('['));
                    directives.insert(0, level.clone());
                }
                Some(l) => directives.push(format!("{}={level}", l.replace('.', "::"))),
            }
        }
        directives.join(",")
    }
}

/// `panda_sim` -> `/panda_sim`; `/w1/sim2/` -> `/w1/sim2`.
fn normalize_node_key(key: &str) -> String {
    let tokens: Vec<&str> = key.split('/').filter(|t| !t.is_empty()).collect();
    format!("/{}", tokens.join("/"))
}

/// `*` within a token matches any run of characters.
fn glob(pattern: &str, s: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == s,
        Some((head, tail)) => s.strip_prefix(head).is_some_and(|rest| {
            (0..=rest.len())
                .filter(|i| rest.is_char_boundary(*i))
                .any(|i| glob(tail, &rest[i..]))
        }),
    }
}

fn tokens_match(pattern: &[&str], name: &[&str]) -> bool {
    match pattern.split_first() {
        None => name.is_empty(),
        Some((&"**", rest)) => (0..=name.len()).any(|i| tokens_match(rest, &name[i..])),
        Some((p, rest)) => name
            .split_first()
            .is_some_and(|(n, name_rest)| glob(p, n) && tokens_match(rest, name_rest)),
    }
}

/// Whether a params-file node key (`/ns/node`, `node`, `/**`, `/**/node`, `/w*/node`) names the
/// node `fqn`.
pub fn node_matches(pattern: &str, fqn: &str) -> bool {
    let p = normalize_node_key(pattern);
    let split = |s: &str| {
        s.split('/')
            .filter(|t| !t.is_empty())
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    let (p, n) = (split(&p), split(fqn));
    tokens_match(
        &p.iter().map(String::as_str).collect::<Vec<_>>(),
        &n.iter().map(String::as_str).collect::<Vec<_>>(),
    )
}

/// Reads a ROS 2 params file into rules: wildcard sections first, then the sections that name a
/// node, each in file order (so a node's own section wins).
fn load_params_file(path: &Path) -> Result<Vec<ParamRule>, RosArgsError> {
    let err = |why: String| RosArgsError::ParamsFile {
        path: path.display().to_string(),
        why,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let doc: Value = serde_yaml::from_str(&text).map_err(|e| err(format!("not YAML: {e}")))?;
    let mut sections = Vec::new();
    walk_sections(&doc, &mut Vec::new(), &mut sections).map_err(err)?;
    if sections.is_empty() {
        return Err(err("no `node_name: ros__parameters:` section".into()));
    }
    let mut rules = Vec::new();
    for wildcard in [true, false] {
        for (node, params) in &sections {
            if node.contains('*') != wildcard {
                continue;
            }
            for (name, value) in params {
                let origin = format!("params file {} ({node})", path.display());
                rules.push(ParamRule {
                    node: node.clone(),
                    name: name.clone(),
                    value: value.clone(),
                    origin,
                    strict: !wildcard,
                });
            }
        }
    }
    Ok(rules)
}

type Section = (String, Vec<(String, Value)>);

fn walk_sections(v: &Value, path: &mut Vec<String>, out: &mut Vec<Section>) -> Result<(), String> {
    let Value::Mapping(m) = v else {
        return Err(format!(
            "{}: expected node names (a mapping)",
            if path.is_empty() {
                "the top level".to_string()
            } else {
                path.join("/")
            }
        ));
    };
    for (k, v) in m {
        let key = k
            .as_str()
            .ok_or_else(|| format!("key {k:?} is not a string"))?;
        if key == "ros__parameters" {
            if path.is_empty() {
                return Err("ros__parameters must be under a node name".into());
            }
            let mut params = Vec::new();
            flatten(v, "", &mut params)?;
            out.push((normalize_node_key(&path.join("/")), params));
        } else {
            let n = path.len();
            path.extend(key.split('/').filter(|t| !t.is_empty()).map(str::to_string));
            if path.len() == n {
                return Err(format!("{key:?} is not a node name"));
            }
            walk_sections(v, path, out)?;
            path.truncate(n);
        }
    }
    Ok(())
}

/// Nested parameter maps are dotted names, as rcl reads them: `a: {b: 1}` is `a.b`.
fn flatten(v: &Value, prefix: &str, out: &mut Vec<(String, Value)>) -> Result<(), String> {
    let Value::Mapping(m) = v else {
        return Err(format!(
            "ros__parameters{} must be a mapping of names to values",
            if prefix.is_empty() {
                String::new()
            } else {
                format!(" at {prefix}")
            }
        ));
    };
    for (k, v) in m {
        let key = k
            .as_str()
            .ok_or_else(|| format!("parameter name {k:?} is not a string"))?;
        let name = if prefix.is_empty() {
            key.to_string()
        } else {
            format!("{prefix}.{key}")
        };
        match v {
            Value::Mapping(_) => flatten(v, &name, out)?,
            Value::Null => return Err(format!("parameter {name} has no value")),
            _ => out.push((name, v.clone())),
        }
    }
    Ok(())
}

/// What a parameter of this declared value's type is called in messages.
fn type_name(v: &ros2_client::ParameterValue) -> &'static str {
    use ros2_client::ParameterValue::*;
    match v {
        NotSet => "not set",
        Boolean(_) => "a bool",
        Integer(_) => "an integer",
        Double(_) => "a double",
        String(_) => "a string",
        ByteArray(_) => "a byte array",
        BooleanArray(_) => "a list of bools",
        IntegerArray(_) => "a list of integers",
        DoubleArray(_) => "a list of doubles",
        StringArray(_) => "a list of strings",
    }
}

fn yaml_text(v: &Value) -> String {
    serde_yaml::to_string(v)
        .map(|s| s.trim_end().to_string())
        .unwrap_or_else(|_| format!("{v:?}"))
}

fn as_i64(v: &Value) -> Option<i64> {
    v.as_i64()
}

/// A number, integers included (`-p rate:=2` for a double).
fn as_f64(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        _ => None,
    }
}

fn list<T>(v: &Value, each: impl Fn(&Value) -> Option<T>) -> Option<Vec<T>> {
    v.as_sequence()?.iter().map(each).collect()
}

/// The value of `o` as a parameter of `declared`'s type (an integer is taken for a double); a
/// type a YAML value can say (`NotSet` declared) when nothing is declared.
pub fn typed_value(
    o: &Override,
    declared: &ros2_client::ParameterValue,
) -> Result<ros2_client::ParameterValue, String> {
    use ros2_client::ParameterValue as P;
    let v = &o.value;
    let got = match declared {
        P::Boolean(_) => v.as_bool().map(P::Boolean),
        P::Integer(_) => as_i64(v).map(P::Integer),
        P::Double(_) => as_f64(v).map(P::Double),
        P::String(_) => v.as_str().map(|s| P::String(s.to_string())),
        P::ByteArray(_) => {
            list(v, |x| as_i64(x).and_then(|i| u8::try_from(i).ok())).map(P::ByteArray)
        }
        P::BooleanArray(_) => list(v, Value::as_bool).map(P::BooleanArray),
        P::IntegerArray(_) => list(v, as_i64).map(P::IntegerArray),
        P::DoubleArray(_) => list(v, as_f64).map(P::DoubleArray),
        P::StringArray(_) => list(v, |x| x.as_str().map(str::to_string)).map(P::StringArray),
        P::NotSet => infer(v),
    };
    got.ok_or_else(|| {
        format!(
            "parameter {} is {}, and {} gives {}",
            o.name,
            type_name(declared),
            o.origin,
            yaml_text(v)
        )
    })
}

fn infer(v: &Value) -> Option<ros2_client::ParameterValue> {
    use ros2_client::ParameterValue as P;
    Some(match v {
        Value::Bool(b) => P::Boolean(*b),
        Value::Number(n) if n.is_i64() => P::Integer(n.as_i64()?),
        Value::Number(n) => P::Double(n.as_f64()?),
        Value::String(s) => P::String(s.clone()),
        Value::Sequence(s) if s.iter().all(Value::is_bool) => {
            P::BooleanArray(list(v, Value::as_bool)?)
        }
        Value::Sequence(s) if s.iter().all(Value::is_i64) => P::IntegerArray(list(v, as_i64)?),
        Value::Sequence(s) if s.iter().all(Value::is_number) => P::DoubleArray(list(v, as_f64)?),
        Value::Sequence(s) if s.iter().all(Value::is_string) => {
            P::StringArray(list(v, |x| x.as_str().map(str::to_string))?)
        }
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::ParameterValue as P;

    fn os(v: &[&str]) -> Vec<OsString> {
        v.iter().map(OsString::from).collect()
    }

    fn ros(v: &[&str]) -> RosArgs {
        RosArgs::parse(v).unwrap()
    }

    #[test]
    fn the_ros_section_is_taken_out_of_the_command_line() {
        let (rest, r) = split(os(&[
            "panda_sim",
            "--object",
            "cube",
            "--ros-args",
            "-r",
            "__node:=sim2",
            "--",
            "--start",
            "0.5,0,0",
        ]))
        .unwrap();
        assert_eq!(
            rest,
            os(&["panda_sim", "--object", "cube", "--start", "0.5,0,0"])
        );
        assert_eq!(
            r.node_identity("/", "panda_sim"),
            ("/".to_string(), "sim2".to_string())
        );
        // To the end without `--`, and several sections.
        let (rest, r) = split(os(&[
            "x",
            "--ros-args",
            "-p",
            "a:=1",
            "--",
            "y",
            "--ros-args",
            "-p",
            "b:=2",
        ]))
        .unwrap();
        assert_eq!(rest, os(&["x", "y"]));
        assert_eq!(r.overrides_for("/x").len(), 2);
        let (rest, r) = split(os(&["x", "--flag"])).unwrap();
        assert_eq!(rest, os(&["x", "--flag"]));
        assert!(r.is_empty());
    }

    #[test]
    fn malformed_ros_arguments_are_errors_that_say_which() {
        assert_eq!(
            RosArgs::parse(&["-r"]).unwrap_err(),
            RosArgsError::MissingValue("-r".into())
        );
        assert!(matches!(
            RosArgs::parse(&["-r", "a=b"]),
            Err(RosArgsError::BadRemap { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["-r", "__ns:=relative"]),
            Err(RosArgsError::BadRemap { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["-r", "__node:=9lives"]),
            Err(RosArgsError::BadRemap { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["-r", "/a//b:=/c"]),
            Err(RosArgsError::BadRemap { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["-p", "rate"]),
            Err(RosArgsError::BadParam { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["-p", "rate:="]),
            Err(RosArgsError::BadParam { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["-p", "bad name:=1"]),
            Err(RosArgsError::BadParam { .. })
        ));
        assert!(matches!(
            RosArgs::parse(&["--log-level", "loud"]),
            Err(RosArgsError::BadLogLevel(_))
        ));
        assert!(matches!(
            RosArgs::parse(&["--enclave", "/x"]),
            Err(RosArgsError::Unsupported(_))
        ));
        let e = RosArgs::parse(&["--frobnicate"]).unwrap_err();
        assert!(e.to_string().contains("--frobnicate"), "{e}");
        let e = RosArgs::parse(&["--params-file", "/nonexistent/p.yaml"]).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/p.yaml"), "{e}");
    }

    #[test]
    fn names_expand_as_rcl_expands_them() {
        assert_eq!(
            expand_name("/object/pose", "/w1", "sim2").unwrap(),
            "/object/pose"
        );
        assert_eq!(
            expand_name("chatter", "/w1", "sim2").unwrap(),
            "/w1/chatter"
        );
        assert_eq!(expand_name("chatter", "/", "sim2").unwrap(), "/chatter");
        assert_eq!(
            expand_name("~/status", "/w1", "sim2").unwrap(),
            "/w1/sim2/status"
        );
        assert_eq!(expand_name("~", "/", "sim2").unwrap(), "/sim2");
        assert_eq!(
            expand_name("{node}/x", "/w1", "sim2").unwrap(),
            "/w1/sim2/x"
        );
        assert!(expand_name("/a/", "/", "n").is_err());
        assert!(expand_name("/1a", "/", "n").is_err());
    }

    #[test]
    fn remaps_apply_to_topics_and_services_the_first_match_winning() {
        let r = ros(&[
            "-r",
            "/object/pose:=/w1/object/pose",
            "-r",
            "/object/pose:=/other",
            "-r",
            "rosservice:///dynamics/predict:=/d2/predict",
            "-r",
            "mppi:/goal_pose:=/mppi_goal",
        ]);
        let t = |name, node| r.resolve(name, NameKind::Topic, "/", node).unwrap();
        assert_eq!(t("/object/pose", "panda_sim"), "/w1/object/pose");
        assert_eq!(t("/object/pose2d", "panda_sim"), "/object/pose2d");
        // A service rule leaves a topic of the same name alone, and the other way round.
        assert_eq!(t("/dynamics/predict", "mppi"), "/dynamics/predict");
        assert_eq!(
            r.resolve("/dynamics/predict", NameKind::Service, "/", "mppi")
                .unwrap(),
            "/d2/predict"
        );
        assert_eq!(
            r.resolve("/object/pose", NameKind::Service, "/", "x")
                .unwrap(),
            "/w1/object/pose"
        );
        // A rule for one node only.
        assert_eq!(t("/goal_pose", "mppi"), "/mppi_goal");
        assert_eq!(t("/goal_pose", "panda_sim"), "/goal_pose");
        // Relative rules match in the node's namespace.
        let r = ros(&["-r", "chatter:=talk", "-r", "__ns:=/w1"]);
        assert_eq!(
            r.resolve("/w1/chatter", NameKind::Topic, "/w1", "n")
                .unwrap(),
            "/w1/talk"
        );
        assert_eq!(
            r.resolve("chatter", NameKind::Topic, "/w1", "n").unwrap(),
            "/w1/talk"
        );
        assert_eq!(
            r.resolve("/chatter", NameKind::Topic, "/w1", "n").unwrap(),
            "/chatter"
        );
    }

    #[test]
    fn node_name_and_namespace_rules() {
        let r = ros(&["-r", "__node:=sim2", "-r", "__ns:=/w1"]);
        assert_eq!(
            r.node_identity("/", "panda_sim"),
            ("/w1".to_string(), "sim2".to_string())
        );
        // Node-prefixed rules match the name the node was made with.
        let r = ros(&["-r", "mppi:__node:=planner", "-r", "panda_sim:__ns:=/w2/"]);
        assert_eq!(
            r.node_identity("/", "mppi"),
            ("/".to_string(), "planner".to_string())
        );
        assert_eq!(
            r.node_identity("/", "panda_sim"),
            ("/w2".to_string(), "panda_sim".to_string())
        );
        assert_eq!(ros(&["-r", "__name:=x"]).node_identity("/", "y").1, "x");
        assert_eq!(ros(&["-r", "__ns:=/"]).node_identity("/a", "y").0, "/");
    }

    #[test]
    fn parameters_later_win_and_keep_their_origin() {
        let r = ros(&[
            "-p",
            "seed:=3",
            "-p",
            "explore:=true",
            "-p",
            "seed:=4",
            "-p",
            "mppi:horizon_steps:=7",
            "-p",
            "/w1/sim2:object_reset_pose:=[0.5, 0.1, 0]",
        ]);
        let o = r.overrides_for("/action_sampler");
        assert_eq!(
            o.iter().map(|o| o.name.as_str()).collect::<Vec<_>>(),
            ["seed", "explore"]
        );
        assert_eq!(o[0].value, Value::from(4));
        assert_eq!(o[0].origin, "-p seed:=4");
        assert_eq!(
            r.overrides_for("/mppi")
                .iter()
                .find(|o| o.name == "horizon_steps")
                .unwrap()
                .value,
            Value::from(7)
        );
        let sim = r.overrides_for("/w1/sim2");
        let pose = sim.iter().find(|o| o.name == "object_reset_pose").unwrap();
        assert_eq!(
            typed_value(pose, &P::DoubleArray(vec![])).unwrap(),
            P::DoubleArray(vec![0.5, 0.1, 0.0])
        );
        assert!(r
            .overrides_for("/sim2")
            .iter()
            .all(|o| o.name != "object_reset_pose"));
    }

    #[test]
    fn values_take_the_declared_type_or_say_why_not() {
        let o = |v: &str| Override {
            name: "p".into(),
            value: serde_yaml::from_str(v).unwrap(),
            origin: format!("-p p:={v}"),
            strict: true,
        };
        assert_eq!(
            typed_value(&o("2"), &P::Double(0.0)).unwrap(),
            P::Double(2.0)
        );
        assert_eq!(
            typed_value(&o("0.03"), &P::Double(0.0)).unwrap(),
            P::Double(0.03)
        );
        assert_eq!(typed_value(&o("7"), &P::Integer(0)).unwrap(), P::Integer(7));
        assert_eq!(
            typed_value(&o("true"), &P::Boolean(false)).unwrap(),
            P::Boolean(true)
        );
        assert_eq!(
            typed_value(&o("world"), &P::String(String::new())).unwrap(),
            P::String("world".into())
        );
        assert_eq!(
            typed_value(&o("[a, b]"), &P::StringArray(vec![])).unwrap(),
            P::StringArray(vec!["a".into(), "b".into()])
        );
        assert_eq!(
            typed_value(&o("[]"), &P::DoubleArray(vec![1.0])).unwrap(),
            P::DoubleArray(vec![])
        );
        assert_eq!(
            typed_value(&o("[1, 2]"), &P::NotSet).unwrap(),
            P::IntegerArray(vec![1, 2])
        );
        let e = typed_value(&o("0.5"), &P::Integer(0)).unwrap_err();
        assert_eq!(e, "parameter p is an integer, and -p p:=0.5 gives 0.5");
        assert!(typed_value(&o("yes please"), &P::Boolean(false))
            .unwrap_err()
            .contains("a bool"));
        assert!(typed_value(&o("[1, x]"), &P::DoubleArray(vec![]))
            .unwrap_err()
            .contains("a list of doubles"));
        assert!(typed_value(&o("1"), &P::String(String::new())).is_err());
    }

    #[test]
    fn params_files_in_the_ros2_form() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("params.yaml");
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    use_sim_time: true\n    seed: 1\naction_sampler:\n  ros__parameters:\n    seed: 9\n    plan:\n      margin_m: 0.01\n/w1:\n  sim2:\n    ros__parameters:\n      object_reset_pose: [0.6, 0.0, 0.0]\n/**/panda_*:\n  ros__parameters:\n    tf_hz: 10\n",
        )
        .unwrap();
        let r = ros(&["--params-file", f.to_str().unwrap()]);
        let a = r.overrides_for("/action_sampler");
        let get = |o: &[Override], n: &str| o.iter().find(|o| o.name == n).cloned();
        // The node's own section wins over the wildcard one, wherever it is in the file.
        assert_eq!(get(&a, "seed").unwrap().value, Value::from(9));
        assert!(get(&a, "seed").unwrap().strict);
        assert_eq!(get(&a, "plan.margin_m").unwrap().value, Value::from(0.01));
        assert_eq!(get(&a, "use_sim_time").unwrap().value, Value::from(true));
        assert!(!get(&a, "use_sim_time").unwrap().strict);
        let s = r.overrides_for("/w1/sim2");
        assert!(get(&s, "object_reset_pose").is_some());
        assert!(get(&s, "tf_hz").is_none());
        assert_eq!(
            get(&r.overrides_for("/w3/panda_sim"), "tf_hz")
                .unwrap()
                .value,
            Value::from(10)
        );
        assert!(get(&r.overrides_for("/w1/action_sampler"), "plan.margin_m").is_none());
        // -p after the file wins over it.
        let r = ros(&["--params-file", f.to_str().unwrap(), "-p", "seed:=5"]);
        assert_eq!(
            get(&r.overrides_for("/action_sampler"), "seed")
                .unwrap()
                .value,
            Value::from(5)
        );

        std::fs::write(&f, "action_sampler:\n  seed: 1\n").unwrap();
        let e = RosArgs::parse(&["--params-file", f.to_str().unwrap()]).unwrap_err();
        assert!(matches!(e, RosArgsError::ParamsFile { .. }), "{e}");
        std::fs::write(&f, "action_sampler:\n  ros__parameters: [1, 2]\n").unwrap();
        assert!(RosArgs::parse(&["--params-file", f.to_str().unwrap()])
            .unwrap_err()
            .to_string()
            .contains("mapping"));
    }

    #[test]
    fn node_keys_match_with_wildcards() {
        assert!(node_matches("/**", "/panda_sim"));
        assert!(node_matches("/**", "/w1/sim2"));
        assert!(node_matches("panda_sim", "/panda_sim"));
        assert!(!node_matches("panda_sim", "/w1/panda_sim"));
        assert!(node_matches("/**/panda_sim", "/w1/panda_sim"));
        assert!(node_matches("/**/panda_sim", "/panda_sim"));
        assert!(node_matches("/*", "/mppi"));
        assert!(!node_matches("/*", "/w1/mppi"));
        assert!(node_matches("/w*/sim*", "/w12/sim2"));
        assert!(!node_matches("/w*/sim*", "/x1/sim2"));
    }

    #[test]
    fn log_levels_become_tracing_directives() {
        let base = "info,rustdds=warn,mio=warn";
        assert_eq!(RosArgs::default().log_filter(base), base);
        assert_eq!(
            ros(&["--log-level", "DEBUG"]).log_filter(base),
            "debug,rustdds=warn,mio=warn"
        );
        assert_eq!(
            ros(&["--log-level", "graph.play:=debug", "--log-level", "fatal"]).log_filter(base),
            "error,rustdds=warn,mio=warn,graph::play=debug"
        );
        assert_eq!(
            ros(&["--log-level", "warn"]).log_filter("rustdds=debug"),
            "warn,rustdds=debug"
        );
        assert!(!ros(&["--disable-rosout-logs"]).rosout_logs());
        assert!(ros(&["--enable-external-lib-logs"]).rosout_logs());
    }
}
