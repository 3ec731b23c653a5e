//! The node's parameters over ROS: declared with their start-up values, checked by a validator
//! when `ros2 param set` arrives, and handed to the main loop as changes.

use std::sync::mpsc::{Receiver, channel};

use inn3d_launch::ParamValue;
use ros2_client::{NodeOptions, ParameterValue};

use crate::config::ConfigError;
use crate::node::Params;

/// Node options declaring `params`, with parameter services whose accepted changes arrive on
/// the returned channel. ros2-client's services call the validator (`check`: the node's
/// configuration after the change, against the start-up values), then the set action.
pub fn declare<T>(
    params: &Params,
    check: impl Fn(&Params, &str, &ParamValue) -> Result<T, ConfigError> + Send + Sync + 'static,
    waker: std::sync::Arc<mio::Waker>,
) -> (NodeOptions, Receiver<(String, ParamValue)>) {
    let (changes_tx, changes_rx) = channel::<(String, ParamValue)>();
    let startup = params.clone();
    let mut options = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(true)
        .parameter_validator(Box::new(move |name, value| {
            let value = param_value(value).ok_or_else(|| format!("parameter {name}: unsupported type"))?;
            check(&startup, name, &value).map(|_| ()).map_err(|e| e.to_string())
        }))
        .parameter_set_action(Box::new(move |name, value| {
            if let Some(value) = param_value(value) {
                let _ = changes_tx.send((name.to_string(), value));
                let _ = waker.wake();
            }
            Ok(())
        }));
    for (name, value) in params {
        options = options.declare_parameter(name, ros_value(value));
    }
    (options, changes_rx)
}

/// A ROS parameter value as ours; None for types no parameter of ours has (byte arrays, unset).
fn param_value(v: &ParameterValue) -> Option<ParamValue> {
    Some(match v.clone() {
        ParameterValue::Boolean(b) => ParamValue::Bool(b),
        ParameterValue::Integer(i) => ParamValue::Integer(i),
        ParameterValue::Double(d) => ParamValue::Double(d),
        ParameterValue::String(s) => ParamValue::String(s),
        ParameterValue::BooleanArray(a) => ParamValue::BoolArray(a),
        ParameterValue::IntegerArray(a) => ParamValue::IntegerArray(a),
        ParameterValue::DoubleArray(a) => ParamValue::DoubleArray(a),
        ParameterValue::StringArray(a) => ParamValue::StringArray(a),
        _ => return None,
    })
}

fn ros_value(v: &ParamValue) -> ParameterValue {
    match v.clone() {
        ParamValue::Bool(b) => ParameterValue::Boolean(b),
        ParamValue::Integer(i) => ParameterValue::Integer(i),
        ParamValue::Double(d) => ParameterValue::Double(d),
        ParamValue::String(s) => ParameterValue::String(s),
        ParamValue::BoolArray(a) => ParameterValue::BooleanArray(a),
        ParamValue::IntegerArray(a) => ParameterValue::IntegerArray(a),
        ParamValue::DoubleArray(a) => ParameterValue::DoubleArray(a),
        ParamValue::StringArray(a) => ParameterValue::StringArray(a),
    }
}

/// Hands the waiting parameter changes to `core` (the loaded node's `set_parameter`), or, while
/// none is loaded, applies them to `params` as `check` allows; true when any arrived.
pub(crate) fn take_changes<T>(
    changes: &Receiver<(String, ParamValue)>,
    params: &mut Params,
    mut core: Option<impl FnMut(String, ParamValue)>,
    check: impl Fn(&Params, &str, &ParamValue) -> Result<T, ConfigError> + Copy,
) -> bool {
    let mut busy = false;
    for (name, value) in changes.try_iter() {
        busy = true;
        match core.as_mut() {
            Some(set) => set(name, value),
            None => {
                crate::config::apply_update(params, name, value, check);
            }
        }
    }
    busy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_type_survives_the_round_trip() {
        let values = [
            ParamValue::Bool(true),
            ParamValue::Integer(-3),
            ParamValue::Double(0.25),
            ParamValue::String("ort".into()),
            ParamValue::BoolArray(vec![true, false]),
            ParamValue::IntegerArray(vec![1, 2]),
            ParamValue::DoubleArray(vec![0.5]),
            ParamValue::StringArray(vec!["chair".into()]),
        ];
        for v in values {
            assert_eq!(param_value(&ros_value(&v)), Some(v));
        }
        assert_eq!(param_value(&ParameterValue::NotSet), None);
    }
}
