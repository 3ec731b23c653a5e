//! The bag readers on arbitrary files (issue 22, fuzzing): MCAP and sqlite3 bag files with bytes
//! changed or cut, and `metadata.yaml` with its text changed. The invariants: no panic; a bag
//! opens and reads (possibly stopping early, `ReadSummary::stopped`), or is refused with a
//! `BagError`; a read never yields more messages than the file could hold; what a read yields
//! round-trips through our writer. Each target says how many of its inputs were accepted, and
//! fails when none was.
//! `PROPTEST_CASES` sets the cases (`scripts/fuzz` runs 100,000 per target).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use fuzz_runner::fuzz;
use inn3d_node::bag::{Bag, BagMetadata, BagWriter};
use proptest::prelude::*;

#[path = "../../tests/common/fuzz_runner.rs"]
mod fuzz_runner;

const TYPE: &str = "vision_msgs/msg/Detection2DArray";

/// A bag written by our writer: three messages on two topics, as a directory.
fn mcap_bag() -> &'static (PathBuf, Vec<u8>, String) {
    static BAG: OnceLock<(PathBuf, Vec<u8>, String)> = OnceLock::new();
    BAG.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep().join("bag");
        let mut w = BagWriter::create(&dir).unwrap();
        for (i, topic) in ["/a", "/b", "/a"].iter().enumerate() {
            w.write(topic, TYPE, 1_000 + i as u64, &[0, 1, 0, 0, i as u8, 0, 0, 0]).unwrap();
        }
        w.finish().unwrap();
        let file = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.extension().is_some_and(|e| e == "mcap"))
            .unwrap();
        let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        (file.clone(), std::fs::read(&file).unwrap(), yaml)
    })
}

/// A rosbag2 sqlite3 file of three messages, as the sqlite3 plugin lays it out.
fn sqlite_bag() -> &'static Vec<u8> {
    static DB: OnceLock<Vec<u8>> = OnceLock::new();
    DB.get_or_init(|| {
        let path = tempfile::tempdir().unwrap().keep().join("bag_0.db3");
        let db = rusqlite::Connection::open(&path).unwrap();
        db.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, \
             serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL, data BLOB NOT NULL);
             INSERT INTO topics VALUES (1, '/a', 'vision_msgs/msg/Detection2DArray', 'cdr', '');
             INSERT INTO messages VALUES (1, 1, 1000, x'0001000001000000'), (2, 1, 1001, x'0001000002000000'), (3, 1, 1002, x'0001000003000000');",
        )
        .unwrap();
        drop(db);
        std::fs::read(&path).unwrap()
    })
}

/// `bytes` with `flips` applied and cut at `truncate`.
fn damaged(bytes: &[u8], flips: &[(prop::sample::Index, u8)], truncate: Option<prop::sample::Index>) -> Vec<u8> {
    let mut bytes = bytes.to_vec();
    for (at, value) in flips {
        let i = at.index(bytes.len());
        bytes[i] = *value;
    }
    if let Some(at) = truncate {
        bytes.truncate(at.index(bytes.len()));
    }
    bytes
}

/// One message as read: topic, type, log time, data.
type Owned = (String, String, u64, Vec<u8>);

/// Every message of the bag at `path`, if it opened and read.
fn messages(path: &Path) -> Option<Vec<Owned>> {
    let bag = Bag::open(path).ok()?;
    let mut out = Vec::new();
    bag.read(|m| {
        assert!(m.data.len() < 1 << 20);
        out.push((m.topic.to_string(), m.type_name.to_string(), m.log_time, m.data.to_vec()));
    })
    .ok()?;
    Some(out)
}

/// Opens and reads the bag at `path`; the number of messages read, if it opened. What it read
/// must round-trip: written again by our writer and read back, the same messages in the same
/// order. The writer refuses (with an error) a type it has no schema for, e.g. one whose name the
/// damage changed; the others must come back.
fn read(path: &Path) -> Option<u64> {
    let read = messages(path)?;
    let dir = tempfile::tempdir().unwrap();
    let mut writer = BagWriter::create(&dir.path().join("again")).unwrap();
    let written: Vec<Owned> = read
        .iter()
        .filter(|(topic, type_name, log_time, data)| writer.write(topic, type_name, *log_time, data).is_ok())
        .cloned()
        .collect();
    writer.finish().unwrap();
    assert_eq!(messages(&dir.path().join("again")), Some(written), "what was read round-trips");
    Some(read.len() as u64)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("inn3d-fuzz-bags-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn the_fixtures_read_whole() {
    let (file, _, _) = mcap_bag();
    assert_eq!(read(file), Some(3));
    assert_eq!(read(file.parent().unwrap()), Some(3));
    let db = scratch("whole.db3");
    std::fs::write(&db, sqlite_bag()).unwrap();
    assert_eq!(read(&db), Some(3));
}

#[test]
fn the_writer_refuses_a_topic_that_its_metadata_could_not_carry_back() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = BagWriter::create(&dir.path().join("bag")).unwrap();
    for topic in ["/\0", "", "/a\nb"] {
        assert!(w.write(topic, TYPE, 1, &[0, 1, 0, 0]).is_err(), "{topic:?}");
    }
    w.write("/a", TYPE, 1, &[0, 1, 0, 0]).unwrap();
    w.finish().unwrap();
    assert_eq!(read(&dir.path().join("bag")), Some(1));
}

#[test]
fn metadata_naming_files_outside_the_bag_is_refused() {
    let (file, mcap, yaml) = mcap_bag();
    let name = file.file_name().unwrap().to_str().unwrap();
    for outside in ["../elsewhere.mcap", "/etc/hostname"] {
        let dir = scratch(&format!("outside-{}", outside.len()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(name), mcap).unwrap();
        std::fs::write(dir.join("metadata.yaml"), yaml.replace(&format!("- {name}"), &format!("- {outside}"))).unwrap();
        let err = Bag::open(&dir).unwrap_err().to_string();
        assert!(err.contains("leaves the bag directory"), "{err}");
    }
}

fn flips() -> impl Strategy<Value = Vec<(prop::sample::Index, u8)>> {
    proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..8)
}

/// A damaged copy of `bytes` in a file `name`: it reads (no more messages than its bytes can hold,
/// what it read round-trips) or is refused.
fn damaged_file_reads_or_is_refused(
    name: &str,
    bytes: &[u8],
    (flips, truncate): (Vec<(prop::sample::Index, u8)>, Option<prop::sample::Index>),
) -> Result<bool, TestCaseError> {
    let path = scratch(name);
    let bytes = damaged(bytes, &flips, truncate);
    std::fs::write(&path, &bytes).unwrap();
    let Some(n) = read(&path) else { return Ok(false) };
    prop_assert!(n as usize <= bytes.len() / 8, "{n} messages from {} bytes", bytes.len());
    Ok(true)
}

#[test]
fn a_damaged_mcap_file_reads_or_is_refused() {
    let damage = (flips(), proptest::option::weighted(0.3, any::<prop::sample::Index>()));
    fuzz(("damaged mcap", file!()), damage, |d| damaged_file_reads_or_is_refused("fuzz.mcap", &mcap_bag().1, d));
}

#[test]
fn a_damaged_sqlite3_file_reads_or_is_refused() {
    let damage = (flips(), proptest::option::weighted(0.3, any::<prop::sample::Index>()));
    fuzz(("damaged sqlite3", file!()), damage, |d| damaged_file_reads_or_is_refused("fuzz.db3", sqlite_bag(), d));
}

#[test]
fn a_changed_metadata_yaml_reads_or_is_refused() {
    let edits = proptest::collection::vec((any::<prop::sample::Index>(), "[ -~\n]{0,6}"), 1..5);
    let changes = (edits, proptest::option::weighted(0.2, any::<prop::sample::Index>()));
    fuzz(("changed metadata.yaml", file!()), changes, |(edits, truncate)| {
        let (file, mcap, yaml) = mcap_bag();
        let dir = scratch("yaml-bag");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(file.file_name().unwrap()), mcap).unwrap();
        let mut text: Vec<char> = yaml.chars().collect();
        for (at, insert) in &edits {
            let i = at.index(text.len());
            text.splice(i..(i + insert.len()).min(text.len()), insert.chars());
        }
        if let Some(at) = truncate {
            text.truncate(at.index(text.len()));
        }
        std::fs::write(dir.join("metadata.yaml"), text.into_iter().collect::<String>()).unwrap();
        if let Ok(metadata) = BagMetadata::read(&dir) {
            prop_assert!(metadata.relative_file_paths.iter().all(|f| !f.is_empty()));
        }
        let Some(n) = read(&dir) else { return Ok(false) };
        prop_assert!(n <= 3, "{n} messages from a bag of three");
        Ok(true)
    });
}
