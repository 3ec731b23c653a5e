//! `ros2 param set` on a running node: which parameters may change, and the configuration after
//! a change.

use std::collections::BTreeMap;

use inn3d_launch::ParamValue;

use super::{ConfigError, NodeConfig, RUNTIME_PARAMETERS};

/// The configuration after setting `name` to `value` in `params` (the node's current values): a
/// runtime parameter with a valid value, or a start-up one set to the value it already has.
pub fn check_update(
    params: &BTreeMap<String, ParamValue>,
    name: &str,
    value: &ParamValue,
) -> Result<NodeConfig, ConfigError> {
    updated(params, name, value, RUNTIME_PARAMETERS, NodeConfig::from_params)
}

/// Any node's configuration after setting `name` to `value`: a parameter of `runtime` with a
/// value `parse` accepts, or another one set to the value it already has.
pub(crate) fn updated<T>(
    params: &BTreeMap<String, ParamValue>,
    name: &str,
    value: &ParamValue,
    runtime: &[&str],
    parse: impl Fn(&BTreeMap<String, ParamValue>) -> Result<T, ConfigError>,
) -> Result<T, ConfigError> {
    let current = params.get(name).ok_or_else(|| ConfigError::Unknown(name.into()))?;
    if !runtime.contains(&name) && current != value {
        return Err(ConfigError::ReadOnly(name.into()));
    }
    let mut updated = params.clone();
    updated.insert(name.into(), value.clone());
    parse(&updated)
}

/// `ros2 param set name value` on a node whose current values are `params`: the configuration
/// after it, with `params` updated; None when the value is the current one, or when `check`
/// refuses it (logged with the reason).
pub(crate) fn apply_update<T>(
    params: &mut BTreeMap<String, ParamValue>,
    name: String,
    value: ParamValue,
    check: impl Fn(&BTreeMap<String, ParamValue>, &str, &ParamValue) -> Result<T, ConfigError>,
) -> Option<T> {
    if params.get(&name) == Some(&value) {
        return None;
    }
    match check(params, &name, &value) {
        Ok(updated) => {
            tracing::info!(parameter = %name, value = ?value, "parameter set");
            params.insert(name, value);
            Some(updated)
        }
        Err(e) => {
            tracing::warn!(error = %e, "parameter change refused");
            None
        }
    }
}
