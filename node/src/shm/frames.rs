//! Camera frames over iceoryx2: a camera (or `mock_camera`) publishes, the node subscribes and
//! crops each frame where it lies in shared memory.

use iceoryx2::prelude::ipc;
use iceoryx2::sample::Sample;
use inn3d_model::crop::Interleaved8;
use inn3d_msgs::sensor_msgs::Image;
use inn3d_msgs::std_msgs::Header;

use super::layout::{Encoding, FRAME_ID_BYTES, FrameHeader, fixed_str};
use super::{ShmError, ShmPublisher, ShmSubscriber};
use crate::image::{ImageError, view_bytes};

/// The header of a frame of `image`'s geometry; `sequence` counts the publisher's frames.
pub fn frame_header(header: &Header, image: &Image, sequence: u64) -> Result<FrameHeader, ShmError> {
    let encoding = Encoding::from_name(&image.encoding).ok_or_else(|| ShmError::Encoding(image.encoding.clone()))?;
    let frame_id: [u8; FRAME_ID_BYTES] =
        fixed_str(&header.frame_id).ok_or_else(|| ShmError::FrameIdTooLong(header.frame_id.clone()))?;
    Ok(FrameHeader {
        stamp_sec: header.stamp.sec,
        stamp_nanosec: header.stamp.nanosec,
        sequence,
        width: image.width,
        height: image.height,
        step: image.step,
        encoding: encoding as u32,
        frame_id,
    })
}

/// `rows` (a frame's payload) as `header` describes them, checked like a sensor_msgs/Image.
pub fn view_rows<'a>(header: &FrameHeader, rows: &'a [u8]) -> Result<Interleaved8<'a>, ImageError> {
    let encoding = match header.encoding_name() {
        "" => return Err(ImageError::Encoding(format!("code {}", header.encoding))),
        name => name,
    };
    view_bytes(rows, header.width, header.height, header.step, encoding)
}

/// Publishes frames on an iceoryx2 service.
pub struct FramePublisher {
    inner: ShmPublisher<FrameHeader>,
    sequence: u64,
}

impl FramePublisher {
    pub fn new(node_name: &str, service_name: &str) -> Result<FramePublisher, ShmError> {
        Ok(FramePublisher { inner: ShmPublisher::new(node_name, service_name)?, sequence: 0 })
    }

    pub fn service_name(&self) -> &str {
        self.inner.service_name()
    }

    pub fn subscribers(&self) -> usize {
        self.inner.subscribers()
    }

    /// Makes room for frames of `bytes` bytes now (and checks /dev/shm), not at the first frame.
    pub fn reserve(&mut self, bytes: usize) -> Result<(), ShmError> {
        self.inner.reserve(bytes)
    }

    /// Sends `image` (its header, geometry and data) as one sample: one copy, into the loan.
    pub fn publish(&mut self, image: &Image) -> Result<u64, ShmError> {
        let expected = image.step as usize * image.height as usize;
        if image.data.len() < expected {
            return Err(ShmError::Size { got: image.data.len(), step: image.step, height: image.height });
        }
        let sequence = self.sequence;
        let header = frame_header(&image.header, image, sequence)?;
        self.inner.publish_copy(header, &image.data[..expected])?;
        self.sequence += 1;
        Ok(sequence)
    }
}

/// A received frame, in shared memory until dropped.
pub struct ShmFrame {
    sample: Sample<ipc::Service, [u8], FrameHeader>,
}

impl std::fmt::Debug for ShmFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShmFrame").field("header", self.sample.user_header()).finish()
    }
}

impl ShmFrame {
    pub fn frame_header(&self) -> &FrameHeader {
        self.sample.user_header()
    }

    pub fn header(&self) -> Header {
        self.frame_header().header()
    }

    /// The pixels where they lie, checked like a sensor_msgs/Image.
    pub fn view(&self) -> Result<Interleaved8<'_>, ImageError> {
        view_rows(self.frame_header(), self.sample.payload())
    }

    /// The raw payload (rows of `step` bytes).
    pub fn bytes(&self) -> &[u8] {
        self.sample.payload()
    }
}

/// Receives frames from an iceoryx2 service.
pub struct FrameSubscriber {
    inner: ShmSubscriber<FrameHeader>,
}

impl FrameSubscriber {
    pub fn new(node_name: &str, service_name: &str) -> Result<FrameSubscriber, ShmError> {
        Ok(FrameSubscriber { inner: ShmSubscriber::new(node_name, service_name)? })
    }

    pub fn service_name(&self) -> &str {
        self.inner.service_name()
    }

    /// Blocks until a frame is announced or `timeout` passes.
    pub fn wait(&self, timeout: std::time::Duration) -> Result<bool, ShmError> {
        self.inner.wait(timeout)
    }

    pub fn receive(&self) -> Result<Option<ShmFrame>, ShmError> {
        Ok(self.inner.receive()?.map(|sample| ShmFrame { sample }))
    }

    /// Readable when a frame has been announced (see [`ShmSubscriber::wake_fd`]).
    pub fn wake_fd(&self) -> std::os::fd::RawFd {
        self.inner.wake_fd()
    }

    /// Consumes the waiting announcements; call before receiving.
    pub fn clear_wakeups(&self) -> Result<(), ShmError> {
        self.inner.clear_wakeups()
    }
}
