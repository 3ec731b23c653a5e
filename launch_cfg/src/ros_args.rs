//! The ROS 2 command line after `--ros-args` (ros2-client does not parse it): `-p name:=value`,
//! `-r from:=to` (with `__node:=` and `__ns:=`), `--params-file FILE`, `--log-level LEVEL`,
//! ended by `--` or the end. Arguments outside `--ros-args` sections are the program's own.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::error::LaunchError;
use crate::param_value::ParamValue;
use crate::params_file::ParamsFile;

/// What the ROS arguments say.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RosArgs {
    /// `-p` values in order (later wins).
    pub parameters: Vec<(String, ParamValue)>,
    /// `-r from:=to` topic and service remaps, in order.
    pub remaps: Vec<(String, String)>,
    /// `-r __node:=name`.
    pub node_name: Option<String>,
    /// `-r __ns:=/namespace`.
    pub namespace: Option<String>,
    pub params_files: Vec<PathBuf>,
    pub log_level: Option<String>,
    /// The arguments that are not ROS arguments, in order (the program's own).
    pub program_args: Vec<String>,
}

impl RosArgs {
    /// Parses `args` (without the program name).
    pub fn parse<I: IntoIterator<Item = String>>(args: I) -> Result<RosArgs, LaunchError> {
        let mut out = RosArgs::default();
        let mut it = args.into_iter();
        let mut in_ros = false;
        while let Some(a) = it.next() {
            if !in_ros {
                if a == "--ros-args" {
                    in_ros = true;
                } else {
                    out.program_args.push(a);
                }
                continue;
            }
            let mut value =
                |flag: &str| it.next().ok_or_else(|| LaunchError::Arguments(format!("{flag} needs a value")));
            match a.as_str() {
                "--" => in_ros = false,
                "--ros-args" => {}
                "-p" | "--param" => {
                    let v = value(&a)?;
                    let (name, text) = split_assign(&v)?;
                    out.parameters.push((name.to_string(), ParamValue::from_arg(name, text)?));
                }
                "-r" | "--remap" => {
                    let v = value(&a)?;
                    let (from, to) = split_assign(&v)?;
                    match from {
                        "__node" | "__name" => out.node_name = Some(to.to_string()),
                        "__ns" => out.namespace = Some(to.to_string()),
                        _ => out.remaps.push((from.to_string(), to.to_string())),
                    }
                }
                "--params-file" => out.params_files.push(PathBuf::from(value(&a)?)),
                "--log-level" => out.log_level = Some(value(&a)?),
                other => return Err(LaunchError::Arguments(format!("unknown ROS argument {other:?}"))),
            }
        }
        Ok(out)
    }

    /// The node's fully qualified name from its default name and namespace and the remaps.
    pub fn fully_qualified_name(&self, default_name: &str) -> String {
        let ns = self.namespace.as_deref().unwrap_or("/").trim_end_matches('/');
        let name = self.node_name.as_deref().unwrap_or(default_name);
        format!("{ns}/{name}")
    }

    /// Parameters of node `fqn`: `defaults`, then every `--params-file` in order, then `-p`.
    pub fn resolve_parameters(
        &self,
        fqn: &str,
        defaults: BTreeMap<String, ParamValue>,
    ) -> Result<BTreeMap<String, ParamValue>, LaunchError> {
        let mut out = defaults;
        for f in &self.params_files {
            out.extend(ParamsFile::read(f)?.parameters_for(fqn));
        }
        out.extend(self.parameters.iter().cloned());
        Ok(out)
    }

    /// A topic name after the remaps (exact match of the relative or absolute name).
    pub fn remap<'a>(&'a self, topic: &'a str) -> &'a str {
        self.remaps.iter().rev().find(|(from, _)| from == topic).map_or(topic, |(_, to)| to.as_str())
    }
}

fn split_assign(s: &str) -> Result<(&str, &str), LaunchError> {
    s.split_once(":=")
        .filter(|(k, _)| !k.is_empty())
        .ok_or_else(|| LaunchError::Arguments(format!("expected name:=value, got {s:?}")))
}
