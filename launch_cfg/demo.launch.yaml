# The README's first command (scripts/demo): the mock camera's rendered chairs → inn3d_node with
# the bundled model → inn3d_echo, which prints each frame's objects (keypoints, PCK against the
# mock camera's ground truth, pose) and writes the debug overlays as PNGs. Ends after `frames`.
#   inn3d_launch launch_cfg/demo.launch.yaml [out_dir:=runs/demo] [frames:=20] [objects:=2]
#     [trajectory:=orbit] (the camera circles the chairs, so each stays one track for the node's
#     pose filter; random draws new chairs every frame)
launch:
  - arg: {name: model_dir, default: ""}
  - arg: {name: out_dir, default: runs/demo}
  - arg: {name: frames, default: "20"}
  - arg: {name: objects, default: "2"}
  - arg: {name: rate, default: "4.0"}
  - arg: {name: trajectory, default: "orbit"}
  - node:
      exec: inn3d_node
      name: inn3d_node
      param:
        - {from: params/inn3d.yaml}
        - {name: model_dir, value: $(var model_dir)}
  - node:
      exec: inn3d_echo
      name: inn3d_echo
      on_exit: shutdown
      param:
        - {name: frames, value: $(var frames)}
        - {name: out_dir, value: $(var out_dir)}
        - {name: timeout, value: 60.0}
  - node:
      exec: mock_camera
      name: mock_camera
      param:
        - {name: model_dir, value: $(var model_dir)}
        - {name: frames, value: $(var frames)}
        - {name: objects, value: $(var objects)}
        - {name: rate, value: $(var rate)}
        - {name: start_delay, value: 3.0}
        - {name: trajectory, value: $(var trajectory)}
