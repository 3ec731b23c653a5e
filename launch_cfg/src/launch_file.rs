//! ROS 2 YAML launch files (the `launch:` list of ros2 launch's YAML front end), reduced to what
//! starting a pipeline of inn3d processes needs: `arg` declarations, `node` actions (`exec`,
//! `name`, `namespace`, `args`, `param` values and `from:` files, `remap`) and substitutions
//! `$(var NAME)`, `$(env NAME)` and `$(dirname)`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use yaml_rust2::{Yaml, YamlLoader};

use crate::error::LaunchError;

/// One process to start.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeAction {
    pub exec: String,
    pub name: Option<String>,
    pub namespace: Option<String>,
    /// The program's own arguments (before `--ros-args`).
    pub args: Vec<String>,
    /// `-p name:=value` (value as written, YAML).
    pub params: Vec<(String, String)>,
    pub params_files: Vec<PathBuf>,
    pub remaps: Vec<(String, String)>,
    /// `on_exit: shutdown` (as in ROS 2 launch): when this process exits, stop all the others.
    pub shutdown_on_exit: bool,
}

impl NodeAction {
    /// The command line after the program: its args, then `--ros-args` with name, namespace,
    /// parameter files, parameters and remaps.
    pub fn arguments(&self) -> Vec<String> {
        let mut a = self.args.clone();
        a.push("--ros-args".into());
        if let Some(n) = &self.name {
            a.extend(["-r".into(), format!("__node:={n}")]);
        }
        if let Some(ns) = &self.namespace {
            a.extend(["-r".into(), format!("__ns:={ns}")]);
        }
        for f in &self.params_files {
            a.extend(["--params-file".into(), f.display().to_string()]);
        }
        for (k, v) in &self.params {
            a.extend(["-p".into(), format!("{k}:={v}")]);
        }
        for (from, to) in &self.remaps {
            a.extend(["-r".into(), format!("{from}:={to}")]);
        }
        a
    }
}

/// A parsed launch file.
#[derive(Debug, Clone, PartialEq)]
pub struct LaunchFile {
    pub path: PathBuf,
    /// Declared arguments with their values (defaults, or the command line's `name:=value`).
    pub args: BTreeMap<String, String>,
    pub nodes: Vec<NodeAction>,
}

impl LaunchFile {
    /// Reads `path`; `overrides` are the command line's `name:=value` launch arguments.
    pub fn read(path: &Path, overrides: &BTreeMap<String, String>) -> Result<LaunchFile, LaunchError> {
        let file_err = |reason: String| LaunchError::File { path: path.to_path_buf(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| file_err(e.to_string()))?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::parse(&text, &dir, overrides)
            .map(|mut f| {
                f.path = path.to_path_buf();
                f
            })
            .map_err(|e| file_err(e.to_string()))
    }

    pub fn parse(text: &str, dir: &Path, overrides: &BTreeMap<String, String>) -> Result<LaunchFile, LaunchError> {
        let bad = |why: String| LaunchError::Arguments(why);
        let docs = YamlLoader::load_from_str(text).map_err(|e| bad(format!("invalid YAML: {e}")))?;
        let Some(Yaml::Array(actions)) = docs.first().map(|d| &d["launch"]) else {
            return Err(bad("expected a top-level `launch:` list".into()));
        };
        let mut file = LaunchFile { path: PathBuf::new(), args: BTreeMap::new(), nodes: Vec::new() };
        for action in actions {
            if let Yaml::Hash(h) = &action["arg"] {
                let name = scalar(&h_get(h, "name")).ok_or_else(|| bad("`arg` needs a name".into()))?;
                let value = match overrides.get(&name) {
                    Some(v) => v.clone(),
                    None => scalar(&h_get(h, "default"))
                        .ok_or_else(|| bad(format!("launch argument {name} has no default and was not given")))?,
                };
                file.args.insert(name, value);
            } else if let Yaml::Hash(_) = &action["node"] {
                file.nodes.push(node(&action["node"], dir, &file.args)?);
            } else {
                return Err(bad(format!("unsupported launch action {action:?} (supported: arg, node)")));
            }
        }
        for k in overrides.keys() {
            if !file.args.contains_key(k) {
                return Err(bad(format!("launch argument {k} is not declared in the file")));
            }
        }
        Ok(file)
    }
}

fn h_get(h: &yaml_rust2::yaml::Hash, key: &str) -> Yaml {
    h.get(&Yaml::String(key.into())).cloned().unwrap_or(Yaml::BadValue)
}

/// A scalar as text (numbers and booleans as YAML writes them).
fn scalar(y: &Yaml) -> Option<String> {
    match y {
        Yaml::String(s) | Yaml::Real(s) => Some(s.clone()),
        Yaml::Integer(i) => Some(i.to_string()),
        Yaml::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

/// A parameter value as `-p` text: scalars as written, sequences in flow style.
fn value_text(y: &Yaml) -> Option<String> {
    match y {
        Yaml::Array(items) => {
            let parts: Option<Vec<String>> = items.iter().map(scalar).collect();
            Some(format!("[{}]", parts?.join(", ")))
        }
        other => scalar(other),
    }
}

fn substitute(text: &str, dir: &Path, args: &BTreeMap<String, String>) -> Result<String, LaunchError> {
    let mut out = String::new();
    let mut rest = text;
    while let Some(start) = rest.find("$(") {
        out.push_str(&rest[..start]);
        let end = rest[start..].find(')').ok_or_else(|| LaunchError::Arguments(format!("unclosed $( in {text:?}")))?;
        let inner = rest[start + 2..start + end].trim();
        let mut words = inner.split_whitespace();
        let value = match (words.next(), words.next()) {
            (Some("var"), Some(name)) => {
                args.get(name).cloned().ok_or_else(|| LaunchError::Arguments(format!("$(var {name}): not declared")))?
            }
            (Some("env"), Some(name)) => std::env::var(name).unwrap_or_default(),
            (Some("dirname"), None) => dir.display().to_string(),
            _ => return Err(LaunchError::Arguments(format!("unsupported substitution $({inner})"))),
        };
        out.push_str(&value);
        rest = &rest[start + end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

fn node(y: &Yaml, dir: &Path, args: &BTreeMap<String, String>) -> Result<NodeAction, LaunchError> {
    let bad = |why: String| LaunchError::Arguments(why);
    let sub =
        |y: &Yaml| -> Result<Option<String>, LaunchError> { scalar(y).map(|s| substitute(&s, dir, args)).transpose() };
    let exec = sub(&y["exec"])?.ok_or_else(|| bad("`node` needs `exec`".into()))?;
    let program_args = match sub(&y["args"])? {
        Some(a) => shlex::split(&a).ok_or_else(|| bad(format!("{exec}: unbalanced quotes in args {a:?}")))?,
        None => Vec::new(),
    };
    let mut action = NodeAction {
        exec: exec.clone(),
        name: sub(&y["name"])?,
        namespace: sub(&y["namespace"])?,
        args: program_args,
        params: Vec::new(),
        params_files: Vec::new(),
        remaps: Vec::new(),
        shutdown_on_exit: match sub(&y["on_exit"])?.as_deref() {
            None => false,
            Some("shutdown") => true,
            Some(other) => return Err(bad(format!("{exec}: on_exit {other:?}: only `shutdown` is supported"))),
        },
    };
    for p in y["param"].as_vec().map(Vec::as_slice).unwrap_or_default() {
        if let Some(from) = sub(&p["from"])? {
            action.params_files.push(dir.join(from));
            continue;
        }
        let name = sub(&p["name"])?.ok_or_else(|| bad(format!("{exec}: a param needs `name` or `from`")))?;
        let value = value_text(&p["value"]).ok_or_else(|| bad(format!("{exec}: param {name} needs a value")))?;
        action.params.push((name, substitute(&value, dir, args)?));
    }
    for r in y["remap"].as_vec().map(Vec::as_slice).unwrap_or_default() {
        match (sub(&r["from"])?, sub(&r["to"])?) {
            (Some(f), Some(t)) => action.remaps.push((f, t)),
            _ => return Err(bad(format!("{exec}: a remap needs `from` and `to`"))),
        }
    }
    Ok(action)
}
