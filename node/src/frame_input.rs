//! A frame as the node received it: a sensor_msgs/Image over DDS, or a sample in iceoryx2
//! shared memory. Both are read in place (`view`) by the crop; a frame republished with its
//! results keeps its header and raw rows.

use inn3d_model::crop::Interleaved8;
use inn3d_msgs::builtin_interfaces::Time;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::std_msgs::Header;

use crate::image::{ImageError, view};
use crate::shm::ShmError;
use crate::shm::frames::{ShmFrame, frame_header};
use crate::shm::layout::FrameHeader;

#[derive(Debug)]
pub enum InputFrame {
    /// A DDS message and the number of images received before it.
    Dds(Image, u64),
    Shm(ShmFrame),
}

impl InputFrame {
    pub fn header(&self) -> Header {
        match self {
            InputFrame::Dds(image, _) => image.header.clone(),
            InputFrame::Shm(frame) => frame.header(),
        }
    }

    /// The stamp alone, without copying the frame_id (the sync and the load shedding read it per
    /// message).
    pub fn stamp_ns(&self) -> i64 {
        match self {
            InputFrame::Dds(image, _) => image.header.stamp.as_nanos(),
            InputFrame::Shm(frame) => {
                let h = frame.frame_header();
                Time { sec: h.stamp_sec, nanosec: h.stamp_nanosec }.as_nanos()
            }
        }
    }

    /// The pixels where they lie, checked.
    pub fn view(&self) -> Result<Interleaved8<'_>, ImageError> {
        match self {
            InputFrame::Dds(image, _) => view(image),
            InputFrame::Shm(frame) => frame.view(),
        }
    }

    /// The frame's header for a shared-memory sample, and its raw rows.
    pub fn shm_parts(&self) -> Result<(FrameHeader, &[u8]), ShmError> {
        match self {
            InputFrame::Dds(image, sequence) => {
                let rows = (image.step as usize * image.height as usize).min(image.data.len());
                Ok((frame_header(&image.header, image, *sequence)?, &image.data[..rows]))
            }
            InputFrame::Shm(frame) => Ok((*frame.frame_header(), frame.bytes())),
        }
    }

    pub fn describe(&self) -> (u32, u32, String) {
        match self {
            InputFrame::Dds(image, _) => (image.width, image.height, image.encoding.clone()),
            InputFrame::Shm(frame) => {
                let h = frame.frame_header();
                (h.width, h.height, h.encoding_name().to_string())
            }
        }
    }
}
