# Real photos in one command: a folder of photos (or, with the mock camera left out and `image`
# remapped, a camera) → inn3d_detector (COCO boxes) → one inn3d_node lifting every category it is
# given (`models`: each detection goes to the model of its class; a chair's and a swivel chair's
# class is chair, a sofa's couch, a table's dining table) → inn3d_echo, which prints each frame's
# objects with their category and writes the overlays.
#   inn3d_launch launch_cfg/photos.launch.yaml image_dir:=PHOTOS [models:="[chair_photo, sofa]"] [classes:="[chair, couch]"] [frames:=10] [out_dir:=runs/photos]
launch:
  - arg: {name: image_dir}
  - arg: {name: models, default: "[chair_photo, sofa, table, bed]"}
  - arg: {name: classes, default: "[chair, couch, dining table, bed]"}
  - arg: {name: out_dir, default: runs/photos}
  - arg: {name: frames, default: "10"}
  - arg: {name: rate, default: "1.0"}
  - node:
      exec: inn3d_detector
      name: inn3d_detector
      param:
        - {from: params/detector.yaml}
        - {name: classes, value: $(var classes)}
  - node:
      exec: inn3d_node
      name: inn3d_node
      param:
        - {from: params/inn3d.yaml}
        - {name: models, value: $(var models)}
  - node:
      exec: inn3d_echo
      name: inn3d_echo
      on_exit: shutdown
      param:
        - {name: frames, value: $(var frames)}
        - {name: out_dir, value: $(var out_dir)}
        - {name: timeout, value: 120.0}
  - node:
      exec: mock_camera
      name: mock_camera
      param:
        - {name: image_dir, value: $(var image_dir)}
        # Photos as a camera's frames: best-effort DDS loses most 20-megapixel rgb8 frames.
        - {name: image_max_side, value: 960}
        - {name: frames, value: $(var frames)}
        - {name: rate, value: $(var rate)}
        - {name: start_delay, value: 4.0}
