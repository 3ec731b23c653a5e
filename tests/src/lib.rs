//! Cross-package tests. The multi-process ROS 2 tests (mock camera → node → subscriber, bad input,
//! Cyclone DDS interop, bags) live in `node/tests/`, where cargo gives them the paths of the
//! node's binaries; see ARCHITECTURE.md.
