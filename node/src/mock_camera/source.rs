//! Where `mock_camera`'s frames come from: rendered scenes with their truth, or a folder of
//! photos; and the bag that `-p bag:=DIR` writes of everything sent.

use inn3d_msgs::RosMessage;
use inn3d_msgs::inn3d_msgs::{ObjectKeypointsArray, Skeleton3DArray};
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::std_msgs::Header;
use inn3d_msgs::vision_msgs::Detection2DArray;

use super::MockCameraError;
use crate::bag::BagWriter;
use crate::image_folder::ImageFolder;
use crate::scene::SceneMaker;

/// What one published frame carries.
pub struct Frame {
    pub image: Image,
    pub detections: Option<Detection2DArray>,
    pub depth: Option<Image>,
    pub ground_truth: Option<(ObjectKeypointsArray, Skeleton3DArray)>,
}

pub enum Source {
    Scenes(Box<SceneMaker>),
    Folder(ImageFolder),
}

impl Source {
    pub fn describe(&self) -> String {
        match self {
            Source::Scenes(s) => format!("rendered {} scenes", s.model().category),
            Source::Folder(f) => format!("{} images of {}", f.len(), f.dir().display()),
        }
    }

    /// Frame `i`; a folder ends after its last file unless `repeat`.
    pub fn next(&mut self, header: &Header, i: usize, repeat: bool) -> Result<Option<Frame>, MockCameraError> {
        Ok(match self {
            Source::Scenes(maker) => {
                let s = maker.next(header)?;
                Some(Frame {
                    image: s.image,
                    detections: Some(s.detections),
                    depth: s.depth,
                    ground_truth: Some((s.keypoints, s.skeletons)),
                })
            }
            Source::Folder(folder) if repeat || i < folder.len() => {
                let (image, detections) = folder.frame(i % folder.len(), header)?;
                Some(Frame { image, detections, depth: None, ground_truth: None })
            }
            Source::Folder(_) => None,
        })
    }
}

/// The bag `-p bag:=DIR` writes, if any: each message under its absolute topic name, at its stamp.
pub struct Recorder(pub Option<BagWriter>);

impl Recorder {
    pub fn record<M: RosMessage>(&mut self, topic: &str, stamp_ns: i64, msg: &M) -> Result<(), MockCameraError> {
        if let Some(bag) = &mut self.0 {
            bag.write(topic, M::TYPE_NAME, stamp_ns.max(0) as u64, &msg.to_cdr()?)?;
        }
        Ok(())
    }
}
