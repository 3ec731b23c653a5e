//! MCAP files (rosbag2's default storage since Iron) through the `mcap` crate.

use std::path::Path;

use super::{BagError, BagMessage, ReadSummary};

pub(super) fn read(path: &Path, summary: &mut ReadSummary, f: &mut dyn FnMut(BagMessage<'_>)) -> Result<(), BagError> {
    let bytes = std::fs::read(path).map_err(|e| BagError::Open { path: path.into(), reason: e.to_string() })?;
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| BagError::Open { path: path.into(), reason: format!("not an MCAP file: {e}") })?;
    for message in stream {
        let message = match message {
            Ok(m) => m,
            Err(e) => {
                summary.stopped = Some(format!("{}: {e}", path.display()));
                return Ok(());
            }
        };
        let type_name = message.channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or_default();
        f(BagMessage { topic: &message.channel.topic, type_name, log_time: message.log_time, data: &message.data });
        summary.messages += 1;
    }
    Ok(())
}
