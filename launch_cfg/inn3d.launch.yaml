# The inn3d pipeline: a camera (here the mock camera; remap `image`, `detections` and
# `camera_info` to a real driver and detector instead) and the 3D interpreter node.
#   inn3d_launch launch_cfg/inn3d.launch.yaml [model_dir:=models/chair_photo] [rate:=5.0] [frames:=0]
#     [trajectory:=orbit|dolly|shake|random]
# An empty model_dir means the bundled chair model (models/chair_photo).
launch:
  - arg: {name: model_dir, default: ""}
  - arg: {name: rate, default: "5.0"}
  - arg: {name: frames, default: "0"}
  # The mock camera circles its object (the node's track filter then has one object to follow);
  # random draws new objects every frame.
  - arg: {name: trajectory, default: "orbit"}
  - node:
      exec: mock_camera
      name: mock_camera
      param:
        - {name: model_dir, value: $(var model_dir)}
        - {name: rate, value: $(var rate)}
        - {name: frames, value: $(var frames)}
        - {name: trajectory, value: $(var trajectory)}
  - node:
      exec: inn3d_node
      name: inn3d_node
      param:
        - {from: params/inn3d.yaml}
        - {name: model_dir, value: $(var model_dir)}
