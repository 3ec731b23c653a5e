//! rosbag2's sqlite3 storage (`.db3`, the default before Iron): tables `topics(id, name, type,
//! serialization_format, …)` and `messages(id, topic_id, timestamp, data)`, read in timestamp order.

use std::path::Path;

use rusqlite::{Connection, OpenFlags};

use super::{BagError, BagMessage, ReadSummary};

pub(super) fn read(path: &Path, summary: &mut ReadSummary, f: &mut dyn FnMut(BagMessage<'_>)) -> Result<(), BagError> {
    let open_err = |e: rusqlite::Error| BagError::Open { path: path.into(), reason: e.to_string() };
    if !path.exists() {
        return Err(BagError::Open { path: path.into(), reason: "no such file".into() });
    }
    let db = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(open_err)?;
    let mut statement = db
        .prepare(
            "SELECT t.name, t.type, m.timestamp, m.data FROM messages m JOIN topics t ON m.topic_id = t.id \
             ORDER BY m.timestamp, m.id",
        )
        .map_err(open_err)?;
    let mut rows = statement.query([]).map_err(open_err)?;
    loop {
        let row = match rows.next() {
            Ok(Some(row)) => row,
            Ok(None) => return Ok(()),
            Err(e) => {
                summary.stopped = Some(format!("{}: {e}", path.display()));
                return Ok(());
            }
        };
        let fields = (|| -> rusqlite::Result<(String, String, i64, Vec<u8>)> {
            Ok((row.get(0)?, row.get(1)?, row.get(2)?, row.get(3)?))
        })();
        match fields {
            Ok((topic, type_name, timestamp, data)) => {
                f(BagMessage { topic: &topic, type_name: &type_name, log_time: timestamp.max(0) as u64, data: &data });
                summary.messages += 1;
            }
            Err(e) => {
                summary.stopped = Some(format!("{}: {e}", path.display()));
                return Ok(());
            }
        }
    }
}
