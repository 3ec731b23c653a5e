//! # inn3d-model
//!
//! The ML core of inn3d, after "3D Interpreter Networks for Viewer-Centered Wireframe Modeling"
//! (Wu et al., IJCV): category skeletons with base shapes (`Y = Σ alpha_k B_k`), the paper's
//! camera model and projection layer, synthetic 3D data with keypoint heatmaps, the optimisation
//! baseline the paper compares with, and the evaluation metrics. No ROS in here.
//!
//! ```
//! use inn3d_model::{camera, skeleton::Skeleton, synth::{Generator, SynthConfig}};
//!
//! let chair = Skeleton::builtin("chair").unwrap();
//! let generator = Generator::new(chair.clone(), SynthConfig::default(), 7).unwrap();
//! let sample = generator.sample(0).unwrap();
//! // The projection layer maps the generating parameters to the 2D keypoints (Eq. 2).
//! let x = camera::project(&chair, &sample.params).unwrap();
//! assert_eq!(x.ncols(), chair.num_keypoints());
//! ```

pub mod backbone;
pub mod baseline;
pub mod camera;
pub mod coco;
pub mod contract;
pub mod crop;
pub mod depth;
pub mod detect;
pub mod draw;
pub mod error;
pub mod estimator_graph;
pub mod eval;
pub mod export;
pub mod flip;
pub mod heatmap;
pub mod hypotheses;
pub mod image_objects;
pub mod infer;
pub mod lift;
pub mod lifter;
pub mod meshes;
pub mod metric_pose;
pub mod metrics;
#[cfg(feature = "train")]
pub mod nn;
pub mod plot;
pub mod pose_filter;
pub mod predict;
pub mod refine;
pub mod render;
pub mod report;
pub mod retrieve;
pub mod skeleton;
pub mod synth;
#[cfg(feature = "train")]
pub mod train;

pub use error::{ModelError, Result};
