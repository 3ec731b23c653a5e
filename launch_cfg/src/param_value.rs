//! ROS 2 parameter values (rcl_interfaces/ParameterValue types) and how YAML maps onto them.

use yaml_rust2::Yaml;

use crate::error::LaunchError;

/// A parameter value, one of the ROS 2 parameter types.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The ROS 2 type name (`ros2 param describe` wording).
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "boolean",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::BoolArray(_) => "boolean array",
            ParamValue::IntegerArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StringArray(_) => "string array",
        }
    }

    /// A YAML scalar or sequence as a parameter (`name` for the error). Sequences must be
    /// homogeneous, except that integers and doubles mix into a double array, as in rcl.
    pub fn from_yaml(name: &str, y: &Yaml) -> Result<ParamValue, LaunchError> {
        let bad = |why: &str| LaunchError::Parameter { name: name.to_string(), reason: why.to_string() };
        Ok(match y {
            Yaml::Boolean(b) => ParamValue::Bool(*b),
            Yaml::Integer(i) => ParamValue::Integer(*i),
            Yaml::Real(r) => ParamValue::Double(parse_real(r).ok_or_else(|| bad("not a number"))?),
            Yaml::String(s) => ParamValue::String(s.clone()),
            Yaml::Array(items) if items.is_empty() => return Err(bad("an empty array has no type")),
            Yaml::Array(items) => {
                if items.iter().all(|i| matches!(i, Yaml::Boolean(_))) {
                    ParamValue::BoolArray(items.iter().filter_map(Yaml::as_bool).collect())
                } else if items.iter().all(|i| matches!(i, Yaml::Integer(_))) {
                    ParamValue::IntegerArray(items.iter().filter_map(Yaml::as_i64).collect())
                } else if items.iter().all(|i| matches!(i, Yaml::Integer(_) | Yaml::Real(_))) {
                    let v: Option<Vec<f64>> = items
                        .iter()
                        .map(|i| match i {
                            Yaml::Integer(n) => Some(*n as f64),
                            Yaml::Real(r) => parse_real(r),
                            _ => None,
                        })
                        .collect();
                    ParamValue::DoubleArray(v.ok_or_else(|| bad("not a number"))?)
                } else if items.iter().all(|i| matches!(i, Yaml::String(_))) {
                    ParamValue::StringArray(items.iter().filter_map(|i| i.as_str().map(str::to_string)).collect())
                } else {
                    return Err(bad("array elements must all be booleans, numbers or strings"));
                }
            }
            Yaml::Null => return Err(bad("null is not a parameter value")),
            Yaml::Hash(_) => return Err(bad("a mapping is not a parameter value")),
            Yaml::Alias(_) | Yaml::BadValue => return Err(bad("unsupported YAML value")),
        })
    }

    /// Parses a command-line value (`-p name:=value`) as YAML, as rcl does: `1` is an integer,
    /// `1.0` a double, `true` a boolean, `[1, 2]` an array, anything else a string.
    pub fn from_arg(name: &str, text: &str) -> Result<ParamValue, LaunchError> {
        let docs = yaml_rust2::YamlLoader::load_from_str(text).map_err(|e| LaunchError::Parameter {
            name: name.to_string(),
            reason: format!("{text:?} is not valid YAML: {e}"),
        })?;
        match docs.first() {
            None | Some(Yaml::Null) if text.trim().is_empty() => Ok(ParamValue::String(String::new())),
            Some(y) => ParamValue::from_yaml(name, y),
            None => Ok(ParamValue::String(text.to_string())),
        }
    }

    pub fn as_bool(&self) -> Option<bool> {
        if let ParamValue::Bool(b) = self { Some(*b) } else { None }
    }

    pub fn as_i64(&self) -> Option<i64> {
        if let ParamValue::Integer(i) = self { Some(*i) } else { None }
    }

    /// A double, or an integer widened to one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            ParamValue::Double(d) => Some(*d),
            ParamValue::Integer(i) => Some(*i as f64),
            _ => None,
        }
    }

    pub fn as_str(&self) -> Option<&str> {
        if let ParamValue::String(s) = self { Some(s) } else { None }
    }
}

/// YAML reals, including `.inf`, `-.inf` and `.nan`.
fn parse_real(r: &str) -> Option<f64> {
    match r {
        ".inf" | ".Inf" | ".INF" | "+.inf" => Some(f64::INFINITY),
        "-.inf" | "-.Inf" | "-.INF" => Some(f64::NEG_INFINITY),
        ".nan" | ".NaN" | ".NAN" => Some(f64::NAN),
        _ => r.parse().ok(),
    }
}
