//! `inn3d_launch FILE [name:=value ...]`: starts every `node` of a ROS 2 YAML launch file as a
//! process with its `--ros-args`, prefixes their output with the node name, and stops all when
//! one exits with an error, or one marked `on_exit: shutdown` exits (or when all have exited). Programs are looked up next to this
//! binary first (where cargo puts the workspace's binaries), then on PATH.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use inn3d_launch::{LaunchFile, NodeAction};

fn program(exec: &str, launch_dir: &Path) -> PathBuf {
    if exec.contains('/') {
        return launch_dir.join(exec);
    }
    let own = std::env::current_exe().ok().and_then(|p| p.parent().map(|d| d.join(exec)));
    own.filter(|p| p.exists()).unwrap_or_else(|| PathBuf::from(exec))
}

fn spawn(node: &NodeAction, launch_dir: &Path) -> Result<Child> {
    let path = program(&node.exec, launch_dir);
    let label = node.name.clone().unwrap_or_else(|| node.exec.clone());
    let mut child = Command::new(&path)
        .args(node.arguments())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {label} ({})", path.display()))?;
    for stream in [
        child.stdout.take().map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        child.stderr.take().map(|s| Box::new(s) as _),
    ]
    .into_iter()
    .flatten()
    {
        let label = label.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines().map_while(Result::ok) {
                println!("[{label}] {line}");
            }
        });
    }
    eprintln!("[inn3d_launch] started {label} (pid {})", child.id());
    Ok(child)
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let Some(file) = args.next() else { bail!("usage: inn3d_launch FILE [name:=value ...]") };
    let mut overrides = BTreeMap::new();
    for a in args {
        let (k, v) = a.split_once(":=").with_context(|| format!("launch arguments are name:=value, got {a:?}"))?;
        overrides.insert(k.to_string(), v.to_string());
    }
    let launch = LaunchFile::read(Path::new(&file), &overrides)?;
    if launch.nodes.is_empty() {
        bail!("{file}: no nodes to launch");
    }
    let dir = launch.path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let mut children: Vec<(String, Child, bool)> = Vec::new();
    for node in &launch.nodes {
        match spawn(node, &dir) {
            Ok(c) => children.push((node.name.clone().unwrap_or_else(|| node.exec.clone()), c, node.shutdown_on_exit)),
            Err(e) => {
                children.iter_mut().for_each(|(_, c, _)| drop(c.kill()));
                return Err(e);
            }
        }
    }
    let (mut failure, mut shutdown) = (None, false);
    while !children.is_empty() && failure.is_none() && !shutdown {
        std::thread::sleep(Duration::from_millis(50));
        let mut i = 0;
        while i < children.len() {
            if let Some(status) = children[i].1.try_wait()? {
                let (name, _, shutdown_on_exit) = children.remove(i);
                eprintln!("[inn3d_launch] {name} exited: {status}");
                if !status.success() {
                    failure = Some((name, status));
                    break;
                }
                if shutdown_on_exit {
                    shutdown = true;
                    break;
                }
            } else {
                i += 1;
            }
        }
    }
    for (name, mut c, _) in children {
        eprintln!("[inn3d_launch] stopping {name}");
        let _ = c.kill();
        let _ = c.wait();
    }
    if let Some((name, status)) = failure {
        bail!("{name} failed ({status})");
    }
    Ok(())
}
