//! QoS of every topic from the parameters, as rclcpp's QoS overrides spell them:
//! `qos_overrides.<topic>.<publisher|subscription>.<policy>` with the policies `reliability`
//! (`reliable`, `best_effort`), `history` (`keep_last`, `keep_all`), `depth` (an integer) and
//! `durability` (`volatile`, `transient_local`). In a params file:
//!
//! ```yaml
//! /**:
//!   ros__parameters:
//!     qos_overrides:
//!       /image:
//!         subscription:
//!           reliability: reliable
//!           depth: 2
//! ```
//!
//! `<topic>` is the absolute name after remapping (what `ros2 topic list` shows). Read at
//! start-up only, as in rclcpp; a topic without overrides keeps the node's own QoS.

use std::collections::BTreeMap;

use inn3d_launch::ParamValue;
use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};

use crate::config::ConfigError;

/// The parameters' prefix.
pub const PREFIX: &str = "qos_overrides.";

/// Which end of a topic an override is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Endpoint {
    Publisher,
    Subscription,
}

/// What the overrides of one endpoint set (unset: the node's own).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QosOverride {
    pub reliable: Option<bool>,
    pub keep_all: Option<bool>,
    pub depth: Option<usize>,
    pub transient_local: Option<bool>,
}

/// Every override in the parameters, by absolute topic and endpoint.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct QosOverrides(BTreeMap<(String, Endpoint), QosOverride>);

impl QosOverrides {
    /// The `qos_overrides.*` parameters of `params`; a malformed name or value is an error that
    /// names it.
    pub fn from_params(params: &BTreeMap<String, ParamValue>) -> Result<QosOverrides, ConfigError> {
        let mut out = QosOverrides::default();
        for (name, value) in params.iter().filter(|(name, _)| name.starts_with(PREFIX)) {
            let bad = |reason: String| ConfigError::Value { name: name.clone(), reason };
            let mut parts = name[PREFIX.len()..].rsplitn(3, '.');
            let (Some(policy), Some(endpoint), Some(topic)) = (parts.next(), parts.next(), parts.next()) else {
                return Err(bad("expected qos_overrides.<topic>.<publisher|subscription>.<policy>".into()));
            };
            if !topic.starts_with('/') {
                return Err(bad(format!("topic {topic:?}: an absolute name (after remapping) is expected")));
            }
            let endpoint = match endpoint {
                "publisher" => Endpoint::Publisher,
                "subscription" => Endpoint::Subscription,
                other => return Err(bad(format!("{other:?}: expected publisher or subscription"))),
            };
            let text = || value.as_str().ok_or_else(|| bad(format!("expected a string, got {}", value.type_name())));
            let pick = |yes: &str, no: &str| {
                let text = text()?;
                choose(text, yes, no).ok_or_else(|| bad(format!("{text:?}: expected {yes} or {no}")))
            };
            let entry = out.0.entry((topic.to_string(), endpoint)).or_default();
            match policy {
                "reliability" => entry.reliable = Some(pick("reliable", "best_effort")?),
                "history" => entry.keep_all = Some(pick("keep_all", "keep_last")?),
                "durability" => entry.transient_local = Some(pick("transient_local", "volatile")?),
                "depth" => {
                    let depth = value.as_i64().filter(|d| *d > 0);
                    entry.depth = Some(depth.ok_or_else(|| bad("expected a positive integer".into()))? as usize);
                }
                other => {
                    return Err(bad(format!("{other:?}: expected reliability, history, depth or durability")));
                }
            }
        }
        Ok(out)
    }

    /// `base` with the overrides of `topic` (absolute) at `endpoint` applied.
    pub fn apply(&self, topic: &str, endpoint: Endpoint, base: QosProfile) -> QosProfile {
        let Some(o) = self.0.get(&(topic.to_string(), endpoint)) else { return base };
        let mut qos = base;
        if let Some(reliable) = o.reliable {
            qos.reliability = match reliable {
                true => Reliability::Reliable { when_full: WhenFull::DEFAULT },
                false => Reliability::BestEffort,
            };
        }
        let depth = match qos.history {
            History::KeepLast { depth } => depth,
            History::KeepAll => 1,
        };
        qos.history = match (o.keep_all, o.depth) {
            (Some(true), _) => History::KeepAll,
            (_, Some(depth)) => History::KeepLast { depth },
            (Some(false), None) => History::KeepLast { depth },
            (None, None) => qos.history,
        };
        if let Some(transient_local) = o.transient_local {
            qos.durability = if transient_local { Durability::TransientLocal } else { Durability::Volatile };
        }
        qos
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// `yes` or `no` by which of the two names `text` is; neither is `None`.
fn choose(text: &str, yes: &str, no: &str) -> Option<bool> {
    match text {
        t if t == yes => Some(true),
        t if t == no => Some(false),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(entries: &[(&str, ParamValue)]) -> BTreeMap<String, ParamValue> {
        entries.iter().map(|(k, v)| (k.to_string(), v.clone())).collect()
    }

    #[test]
    fn overrides_apply_to_their_topic_and_end_only() {
        let p = params(&[
            ("qos_overrides./image.subscription.reliability", ParamValue::String("reliable".into())),
            ("qos_overrides./image.subscription.depth", ParamValue::Integer(2)),
            ("qos_overrides./skeletons.publisher.durability", ParamValue::String("transient_local".into())),
            ("qos_overrides./skeletons.publisher.history", ParamValue::String("keep_all".into())),
            ("model_dir", ParamValue::String("".into())),
        ]);
        let o = QosOverrides::from_params(&p).unwrap();
        let base = crate::ros::input_qos(false, 5);
        let image = o.apply("/image", Endpoint::Subscription, base.clone());
        assert!(matches!(image.reliability, Reliability::Reliable { .. }));
        assert_eq!(image.history, History::KeepLast { depth: 2 });
        assert_eq!(image.durability, base.durability);
        assert_eq!(o.apply("/image", Endpoint::Publisher, base.clone()), base, "another end");
        assert_eq!(o.apply("/camera_info", Endpoint::Subscription, base.clone()), base, "another topic");
        let out = o.apply("/skeletons", Endpoint::Publisher, crate::ros::output_qos(10));
        assert_eq!((out.durability, out.history), (Durability::TransientLocal, History::KeepAll));
        assert!(QosOverrides::from_params(&params(&[])).unwrap().is_empty());
    }

    #[test]
    fn malformed_overrides_are_named() {
        for (name, value, says) in [
            ("qos_overrides./image.subscription.reliability", ParamValue::String("sometimes".into()), "sometimes"),
            ("qos_overrides./image.subscriber.depth", ParamValue::Integer(2), "subscriber"),
            ("qos_overrides./image.subscription.depth", ParamValue::Integer(0), "positive"),
            ("qos_overrides./image.subscription.deadline", ParamValue::Integer(1), "deadline"),
            ("qos_overrides.image.subscription.depth", ParamValue::Integer(1), "absolute"),
            ("qos_overrides.depth", ParamValue::Integer(1), "expected qos_overrides"),
        ] {
            let e = QosOverrides::from_params(&params(&[(name, value)])).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains(says), "{e}");
        }
    }
}
