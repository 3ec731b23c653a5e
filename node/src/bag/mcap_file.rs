//! MCAP files (rosbag2's default storage since Iron) through the `mcap` crate's sans-I/O reader.
//!
//! Not through `mcap::MessageStream`: it sets no record length limit, so a damaged chunk whose
//! header claims exabytes made it reserve that much and abort the process (found by
//! `node/tests/fuzz_bags.rs`). Here every record, and every record inside a decompressed chunk,
//! is refused beyond [`RECORD_LIMIT`], and the schemas and channels are tracked as the reader
//! meets them.

use std::collections::HashMap;
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::{BagError, BagMessage, ReadSummary};

/// The largest record read (a message with its header, or a chunk's compressed or decompressed
/// data): a 4K RGB image is 25 MB, a recorder's chunks are a few MB.
const RECORD_LIMIT: usize = 256 << 20;

pub(super) fn read(path: &Path, summary: &mut ReadSummary, f: &mut dyn FnMut(BagMessage<'_>)) -> Result<(), BagError> {
    let bytes = std::fs::read(path).map_err(|e| BagError::Open { path: path.into(), reason: e.to_string() })?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(BagError::Open {
            path: path.into(),
            reason: "not an MCAP file: no MCAP magic at its start".into(),
        });
    }
    let stop = |summary: &mut ReadSummary, why: String| summary.stopped = Some(format!("{}: {why}", path.display()));
    let mut reader =
        LinearReader::new_with_options(LinearReaderOptions::default().with_record_length_limit(RECORD_LIMIT));
    let mut rest = bytes.as_slice();
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut channels: HashMap<u16, (String, u16)> = HashMap::new();
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let len = need.min(rest.len());
                reader.insert(len).copy_from_slice(&rest[..len]);
                reader.notify_read(len);
                rest = &rest[len..];
                continue;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => mcap::parse_record(opcode, data),
            Err(e) => Err(e),
        };
        match record {
            Ok(Record::Schema { header, .. }) => {
                schemas.insert(header.id, header.name);
            }
            Ok(Record::Channel(c)) => {
                channels.insert(c.id, (c.topic, c.schema_id));
            }
            Ok(Record::Message { header, data }) => {
                let Some((topic, schema_id)) = channels.get(&header.channel_id) else {
                    stop(summary, format!("a message on channel {} that was never declared", header.channel_id));
                    return Ok(());
                };
                let type_name = schemas.get(schema_id).map(String::as_str).unwrap_or_default();
                f(BagMessage { topic, type_name, log_time: header.log_time, data: &data });
                summary.messages += 1;
            }
            Ok(_) => {}
            Err(e) => {
                stop(summary, e.to_string());
                return Ok(());
            }
        }
    }
    Ok(())
}
