//! ROS 2 parameter files: `node_name: {ros__parameters: {...}}`, node names fully qualified
//! (`/ns/node`), relative (`node`) or with wildcards (`/**`, `/**/node`, `/ns/*`); nested
//! mappings flatten to dotted names (`qos: {depth: 5}` is `qos.depth`).

use std::collections::BTreeMap;
use std::path::Path;

use yaml_rust2::{Yaml, YamlLoader};

use crate::error::LaunchError;
use crate::param_value::ParamValue;

/// One `node_name:` section of a file.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSection {
    pub pattern: String,
    pub parameters: BTreeMap<String, ParamValue>,
}

/// A parsed parameter file, its sections in file order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ParamsFile {
    pub sections: Vec<NodeSection>,
}

impl ParamsFile {
    pub fn read(path: &Path) -> Result<ParamsFile, LaunchError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| LaunchError::File { path: path.to_path_buf(), reason: e.to_string() })?;
        ParamsFile::parse(&text).map_err(|e| LaunchError::File { path: path.to_path_buf(), reason: e.to_string() })
    }

    pub fn parse(text: &str) -> Result<ParamsFile, LaunchError> {
        let docs = YamlLoader::load_from_str(text).map_err(|e| LaunchError::Arguments(format!("invalid YAML: {e}")))?;
        let mut file = ParamsFile::default();
        for doc in &docs {
            let Yaml::Hash(nodes) = doc else {
                return Err(LaunchError::Arguments("a parameter file is a mapping of node names".into()));
            };
            for (name, body) in nodes {
                let pattern =
                    name.as_str().ok_or_else(|| LaunchError::Arguments("node names must be strings".into()))?;
                let params = &body["ros__parameters"];
                let Yaml::Hash(params) = params else {
                    return Err(LaunchError::Parameter {
                        name: pattern.to_string(),
                        reason: "expected `ros__parameters:` with a mapping under the node name".into(),
                    });
                };
                let mut parameters = BTreeMap::new();
                flatten("", params, &mut parameters)?;
                file.sections.push(NodeSection { pattern: pattern.to_string(), parameters });
            }
        }
        Ok(file)
    }

    /// The parameters for the node with fully qualified name `node` (e.g. `/inn3d_node`), every
    /// matching section applied in file order (a later one overrides an earlier one).
    pub fn parameters_for(&self, node: &str) -> BTreeMap<String, ParamValue> {
        let mut out = BTreeMap::new();
        for s in &self.sections {
            if node_matches(&s.pattern, node) {
                out.extend(s.parameters.iter().map(|(k, v)| (k.clone(), v.clone())));
            }
        }
        out
    }
}

fn flatten(
    prefix: &str,
    map: &yaml_rust2::yaml::Hash,
    out: &mut BTreeMap<String, ParamValue>,
) -> Result<(), LaunchError> {
    for (k, v) in map {
        let key = match k {
            Yaml::String(s) => s.clone(),
            Yaml::Integer(i) => i.to_string(),
            _ => return Err(LaunchError::Arguments(format!("parameter names must be strings, got {k:?}"))),
        };
        let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
        match v {
            Yaml::Hash(inner) => flatten(&name, inner, out)?,
            _ => {
                let value = ParamValue::from_yaml(&name, v)?;
                out.insert(name, value);
            }
        }
    }
    Ok(())
}

/// rcl's node-name matching: `/**` any number of namespace levels, `*` one token; a pattern
/// without a leading `/` is relative to the root namespace.
pub fn node_matches(pattern: &str, node: &str) -> bool {
    let pattern = if pattern.starts_with('/') { pattern.to_string() } else { format!("/{pattern}") };
    let p: Vec<&str> = pattern.split('/').filter(|s| !s.is_empty()).collect();
    let n: Vec<&str> = node.split('/').filter(|s| !s.is_empty()).collect();
    matches(&p, &n)
}

fn matches(p: &[&str], n: &[&str]) -> bool {
    match (p.first(), n.first()) {
        (None, None) => true,
        (Some(&"**"), _) => matches(&p[1..], n) || (!n.is_empty() && matches(p, &n[1..])),
        (Some(&"*"), Some(_)) => matches(&p[1..], &n[1..]),
        (Some(a), Some(b)) if a == b => matches(&p[1..], &n[1..]),
        _ => false,
    }
}
