# One inn3d_node per category behind one 2D detector on a real robot: each node lifts the
# detections of its category's class (COCO class names, as YOLO and Detectron nodes write
# vision_msgs ObjectHypothesis.class_id) with the bundled model of that category, and publishes
# in its own namespace (/inn3d/<category>/keypoints, skeletons, detections_3d, markers,
# debug_image) so a subscriber gets one category per topic. The swivel chair is left out: a COCO
# detector calls it `chair` too.
#   inn3d_launch launch_cfg/objects.launch.yaml image:=/camera/color/image_raw \
#     camera_info:=/camera/color/camera_info detections:=/yolo/detections
# object_size is each category's typical skeleton diagonal in metres (the metric-scale prior):
# chair 0.5 x 0.5 x 0.9 m, sofa 2.0 x 0.9 x 0.85, bed 2.1 x 1.6 x 1.0, dining table
# 1.5 x 0.9 x 0.75, car 4.5 x 1.8 x 1.5.
launch:
  - arg: {name: image, default: /image}
  - arg: {name: detections, default: /detections}
  - arg: {name: camera_info, default: /camera_info}
  - node:
      exec: inn3d_node
      name: inn3d_chair
      namespace: /inn3d/chair
      param:
        - {from: params/inn3d.yaml}
        - {name: model_dir, value: $(dirname)/../models/chair}
        - {name: class_ids, value: [chair]}
        - {name: object_size, value: 1.1}
        - {name: tf_child_prefix, value: inn3d_chair}
      remap:
        - {from: image, to: $(var image)}
        - {from: detections, to: $(var detections)}
        - {from: camera_info, to: $(var camera_info)}
  - node:
      exec: inn3d_node
      name: inn3d_sofa
      namespace: /inn3d/sofa
      param:
        - {from: params/inn3d.yaml}
        - {name: model_dir, value: $(dirname)/../models/sofa}
        - {name: class_ids, value: [couch, sofa]}
        - {name: object_size, value: 2.35}
        - {name: tf_child_prefix, value: inn3d_sofa}
      remap:
        - {from: image, to: $(var image)}
        - {from: detections, to: $(var detections)}
        - {from: camera_info, to: $(var camera_info)}
  - node:
      exec: inn3d_node
      name: inn3d_bed
      namespace: /inn3d/bed
      param:
        - {from: params/inn3d.yaml}
        - {name: model_dir, value: $(dirname)/../models/bed}
        - {name: class_ids, value: [bed]}
        - {name: object_size, value: 2.8}
        - {name: tf_child_prefix, value: inn3d_bed}
      remap:
        - {from: image, to: $(var image)}
        - {from: detections, to: $(var detections)}
        - {from: camera_info, to: $(var camera_info)}
  - node:
      exec: inn3d_node
      name: inn3d_table
      namespace: /inn3d/table
      param:
        - {from: params/inn3d.yaml}
        - {name: model_dir, value: $(dirname)/../models/table}
        - {name: class_ids, value: [dining table, table]}
        - {name: object_size, value: 1.9}
        - {name: tf_child_prefix, value: inn3d_table}
      remap:
        - {from: image, to: $(var image)}
        - {from: detections, to: $(var detections)}
        - {from: camera_info, to: $(var camera_info)}
  - node:
      exec: inn3d_node
      name: inn3d_car
      namespace: /inn3d/car
      param:
        - {from: params/inn3d.yaml}
        - {name: model_dir, value: $(dirname)/../models/car}
        - {name: class_ids, value: [car]}
        - {name: object_size, value: 5.07}
        - {name: tf_child_prefix, value: inn3d_car}
      remap:
        - {from: image, to: $(var image)}
        - {from: detections, to: $(var detections)}
        - {from: camera_info, to: $(var camera_info)}
