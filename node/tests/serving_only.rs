//! The node links no training code: `inn3d-model` without its `train` feature gives the node
//! no burn (issue 21). `cargo build -p inn3d-node` alone builds the serving crates only.

use std::process::Command;

#[test]
fn the_node_depends_on_no_training_crate() {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let out = Command::new(env!("CARGO"))
        .args(["tree", "--offline", "--locked", "-p", "inn3d-node", "-e", "normal", "--prefix", "none"])
        .args(["--manifest-path", manifest])
        .output()
        .expect("cargo runs");
    assert!(out.status.success(), "cargo tree failed: {}", String::from_utf8_lossy(&out.stderr));
    let tree = String::from_utf8_lossy(&out.stdout);
    let crates: std::collections::BTreeSet<&str> = tree.lines().filter_map(|l| l.split(' ').next()).collect();
    assert!(crates.contains("inn3d-model") && crates.contains("ort"), "not the node's tree: {tree}");
    for training in ["burn", "burn-flex", "burn-autodiff", "burn-optim"] {
        assert!(!crates.contains(training), "the node depends on {training}");
    }
}

/// The CLI's crates come into the node's tree only where the node or ros2-client (which parses
/// ROS arguments with clap) names them, never through `inn3d-model`: its `train` feature holds
/// them too.
#[test]
fn the_model_crate_brings_the_node_no_cli_crate() {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    for cli in ["clap", "indicatif", "tracing-subscriber"] {
        let out = Command::new(env!("CARGO"))
            .args(["tree", "--offline", "--locked", "-p", "inn3d-node", "-e", "normal", "--prefix", "none", "-i", cli])
            .args(["--manifest-path", manifest])
            .output()
            .expect("cargo runs");
        assert!(out.status.success(), "cargo tree -i {cli} failed: {}", String::from_utf8_lossy(&out.stderr));
        let dependents = String::from_utf8_lossy(&out.stdout);
        assert!(!dependents.contains("inn3d-model"), "{cli} reaches the node through inn3d-model:\n{dependents}");
    }
}
