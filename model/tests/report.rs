//! `inn3d report` (issue 21): the results pages' tables are generated from the measured JSON
//! beside them, so a number in docs/ cannot drift from its measurement.

use std::fs;
use std::path::{Path, PathBuf};

use inn3d_model::report::report;

fn docs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs")
}

#[test]
fn every_generated_table_in_docs_is_current() {
    let readme = Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md");
    let summary = report(&[readme, docs()], false).unwrap();
    assert!(summary.blocks >= 20, "the README and results pages lost their generated tables: {summary:?}");
    assert!(summary.stale.is_empty(), "not current (run `inn3d report`): {:?}", summary.stale);
}

#[test]
fn a_changed_measurement_makes_its_page_stale_until_regenerated() {
    let dir = std::env::temp_dir().join(format!("inn3d-report-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    let json = fs::read_to_string(docs().join("results/rendered_chair.json")).unwrap();
    fs::write(dir.join("r.json"), &json).unwrap();
    let page = "# A page\n\nProse by hand.\n\n<!-- generated: rendered r.json\n  3D-INN => 3D-INN (shipped)\n-->\nold table\n<!-- end generated -->\n\nMore prose.\n";
    fs::write(dir.join("page.md"), page).unwrap();

    let first = report(std::slice::from_ref(&dir), false).unwrap();
    assert_eq!((first.pages, first.blocks, first.stale.len()), (1, 1, 1));
    assert_eq!(fs::read_to_string(dir.join("page.md")).unwrap(), page, "a check changes nothing");
    report(std::slice::from_ref(&dir), true).unwrap();
    let written = fs::read_to_string(dir.join("page.md")).unwrap();
    assert!(written.starts_with("# A page\n\nProse by hand.\n") && written.ends_with("\n\nMore prose.\n"));
    assert!(written.contains("| 3D-INN (shipped) | 1000 | 73.3 | 60.6 |"), "{written}");
    assert!(!written.contains("old table"));
    assert!(report(std::slice::from_ref(&dir), false).unwrap().stale.is_empty());

    let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
    value["evaluation"]["rows"][0]["pck"] = serde_json::json!(0.5);
    fs::write(dir.join("r.json"), value.to_string()).unwrap();
    assert_eq!(
        report(std::slice::from_ref(&dir), false).unwrap().stale.len(),
        1,
        "a new measurement makes the page stale"
    );
    report(std::slice::from_ref(&dir), true).unwrap();
    assert!(fs::read_to_string(dir.join("page.md")).unwrap().contains("| 3D-INN (shipped) | 1000 | 50.0 |"));

    fs::write(dir.join("page.md"), page.replace("3D-INN =>", "no such row =>")).unwrap();
    let err = report(std::slice::from_ref(&dir), false).unwrap_err().to_string();
    assert!(err.contains("no row labelled"), "{err}");
    fs::remove_dir_all(&dir).unwrap();
}
