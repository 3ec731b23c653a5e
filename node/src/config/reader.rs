//! Typed reads of the parameter map, with an error naming the parameter and the type it needs.

use std::collections::BTreeMap;

use inn3d_launch::ParamValue;
use inn3d_model::infer::Spinning;
use inn3d_model::infer::int8::Int8Mode;

use super::ConfigError;

/// Typed reads of a parameter map whose every name has a default.
pub(crate) struct Reader<'a>(pub(crate) &'a BTreeMap<String, ParamValue>);

impl Reader<'_> {
    fn get(&self, name: &str) -> &ParamValue {
        self.0.get(name).unwrap_or_else(|| panic!("parameter {name} has a default"))
    }

    fn wrong(&self, name: &str, expected: &'static str) -> ConfigError {
        ConfigError::Type { name: name.into(), expected, got: self.get(name).type_name() }
    }

    pub(crate) fn string(&self, name: &str) -> Result<String, ConfigError> {
        self.get(name).as_str().map(str::to_string).ok_or_else(|| self.wrong(name, "string"))
    }

    /// `auto`, or a bool (also written as the string `true` or `false`).
    pub(crate) fn int8_mode(&self, name: &str) -> Result<Int8Mode, ConfigError> {
        self.bool_or_named(name, Int8Mode::On, Int8Mode::Off, "auto, true or false")
    }

    /// `during_run`, or a bool (also written as the string `true` or `false`).
    pub(crate) fn spinning(&self, name: &str) -> Result<Spinning, ConfigError> {
        self.bool_or_named(name, Spinning::Always, Spinning::Off, "false, during_run or true")
    }

    /// A bool (`on` or `off`), or a string that `T` parses.
    fn bool_or_named<T: std::str::FromStr<Err = inn3d_model::ModelError>>(
        &self,
        name: &str,
        on: T,
        off: T,
        expected: &'static str,
    ) -> Result<T, ConfigError> {
        match self.get(name) {
            ParamValue::Bool(true) => Ok(on),
            ParamValue::Bool(false) => Ok(off),
            ParamValue::String(text) => text
                .parse()
                .map_err(|e: inn3d_model::ModelError| ConfigError::Value { name: name.into(), reason: e.to_string() }),
            _ => Err(self.wrong(name, expected)),
        }
    }

    /// A string parameter that names one of `choices`.
    pub(crate) fn choice<T: Copy>(&self, name: &str, choices: &[(&str, T)]) -> Result<T, ConfigError> {
        let value = self.string(name)?;
        choices.iter().find(|(text, _)| *text == value).map(|(_, v)| *v).ok_or_else(|| {
            let names: Vec<&str> = choices.iter().map(|(text, _)| *text).collect();
            ConfigError::Value { name: name.into(), reason: format!("{value:?}: expected {}", names.join(" or ")) }
        })
    }

    pub(crate) fn strings(&self, name: &str) -> Result<Vec<String>, ConfigError> {
        match self.get(name) {
            ParamValue::StringArray(v) => Ok(v.clone()),
            _ => Err(self.wrong(name, "string array")),
        }
    }

    /// A double array (an integer array too; an empty array of any type is empty).
    pub(crate) fn doubles(&self, name: &str) -> Result<Vec<f64>, ConfigError> {
        match self.get(name) {
            ParamValue::DoubleArray(v) => Ok(v.clone()),
            ParamValue::IntegerArray(v) => Ok(v.iter().map(|&i| i as f64).collect()),
            ParamValue::StringArray(v) if v.iter().all(|s| s.is_empty()) => Ok(Vec::new()),
            _ => Err(self.wrong(name, "double array")),
        }
    }

    pub(crate) fn bool(&self, name: &str) -> Result<bool, ConfigError> {
        self.get(name).as_bool().ok_or_else(|| self.wrong(name, "boolean"))
    }

    pub(crate) fn double(&self, name: &str) -> Result<f64, ConfigError> {
        self.get(name).as_f64().ok_or_else(|| self.wrong(name, "double"))
    }

    pub(crate) fn integer(&self, name: &str) -> Result<i64, ConfigError> {
        self.get(name).as_i64().ok_or_else(|| self.wrong(name, "integer"))
    }

    pub(crate) fn positive(&self, name: &str) -> Result<usize, ConfigError> {
        let v = self.integer(name)?;
        usize::try_from(v)
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| ConfigError::Value { name: name.into(), reason: format!("{v} must be a positive integer") })
    }
}
