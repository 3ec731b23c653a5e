# Real photos in one command: a folder of photos (or, with the mock camera left out and `image`
# remapped, a camera) → inn3d_detector (COCO boxes) → inn3d_node (3D skeletons) → inn3d_echo,
# which prints each frame's objects and writes the overlays. The model's category picks the
# detector's class: chair (and swivel chair), couch for a sofa, dining table for a table.
#   inn3d_launch launch_cfg/photos.launch.yaml image_dir:=PHOTOS [model_dir:=models/chair_photo] [coco_class:=chair] [frames:=10] [out_dir:=runs/photos]
launch:
  - arg: {name: image_dir}
  - arg: {name: model_dir, default: models/chair_photo}
  - arg: {name: coco_class, default: chair}
  - arg: {name: out_dir, default: runs/photos}
  - arg: {name: frames, default: "10"}
  - arg: {name: rate, default: "1.0"}
  - node:
      exec: inn3d_detector
      name: inn3d_detector
      param:
        - {from: params/detector.yaml}
        - {name: classes, value: ["$(var coco_class)"]}
  - node:
      exec: inn3d_node
      name: inn3d_node
      param:
        - {from: params/inn3d.yaml}
        - {name: model_dir, value: $(var model_dir)}
        - {name: class_ids, value: ["$(var coco_class)"]}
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
        - {name: model_dir, value: $(var model_dir)}
        - {name: frames, value: $(var frames)}
        - {name: rate, value: $(var rate)}
        - {name: start_delay, value: 4.0}
