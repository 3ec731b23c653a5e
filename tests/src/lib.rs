//! The system tests (multi-process ROS 2 runs: mock camera → node → subscriber, the detector,
//! bad input, Cyclone DDS interop, bags, iceoryx2, real photos) are the `.rs` files beside this
//! crate, in `tests/`, with their helpers in `tests/common/` and the independent Python peers in
//! `tests/peers/`. They are `inn3d-node`'s `[[test]]` targets, so that cargo gives them the
//! paths of the node's binaries (`CARGO_BIN_EXE_*`); this crate only keeps the folder a
//! workspace member.
