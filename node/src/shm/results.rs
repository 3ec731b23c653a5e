//! Processed frames with their results over iceoryx2, for a consumer on the same host (a
//! manipulation process): one sample holds the object records and the frame's pixels, so the
//! consumer reads both in place and never sees results without their frame.

use iceoryx2::prelude::ipc;
use iceoryx2::sample::Sample;
use inn3d_model::crop::Interleaved8;

use super::frames::view_rows;
use super::layout::{
    FrameHeader, MAX_ALPHA, MAX_KEYPOINTS, ObjectRecord, PIXELS_ALIGNMENT, ResultsHeader, fixed_str, read_fixed_str,
};
use super::{ShmError, ShmPublisher, ShmSubscriber};
use crate::image::ImageError;
use crate::pipeline::ObjectResult;

/// The record of one object; keypoints and coefficients past the record's room are left out
/// (no shipped category has that many).
pub fn object_record(o: &ObjectResult, keypoint_score_threshold: f64) -> ObjectRecord {
    let mut r = ObjectRecord::default();
    let n = o.keypoints_image.ncols().min(MAX_KEYPOINTS);
    let p = &o.prediction;
    r.track_id = o.track_id;
    r.category_index = o.model_index as u32;
    r.num_keypoints = n as u32;
    r.metric = o.pose.metric as u32;
    r.detection_score = o.detection_score;
    r.confidence = p.confidence as f64;
    r.bbox = [o.bbox.cx, o.bbox.cy, o.bbox.width, o.bbox.height];
    r.position = [o.pose.position.x, o.pose.position.y, o.pose.position.z];
    let q = &o.pose.orientation;
    r.orientation = [q.i, q.j, q.k, q.w];
    r.inv_focal = p.params.inv_focal;
    for k in 0..n {
        r.keypoints_2d[k] = [o.keypoints_image[(0, k)], o.keypoints_image[(1, k)]];
        r.scores[k] = p.scores[k] as f64;
        if p.scores[k] as f64 >= keypoint_score_threshold {
            r.visible_mask |= 1 << k;
        }
        let c = o.pose.points.column(k);
        r.points_3d[k] = [c[0], c[1], c[2]];
    }
    let alpha = p.params.alpha.iter().take(MAX_ALPHA);
    r.num_alpha = alpha.len() as u32;
    for (slot, a) in r.alpha.iter_mut().zip(alpha) {
        *slot = *a;
    }
    r.detection_id = fixed_str(&o.detection_id).unwrap_or_else(|| {
        let mut id = [0u8; 32];
        let mut cut = o.detection_id.len().min(31);
        while !o.detection_id.is_char_boundary(cut) {
            cut -= 1;
        }
        id[..cut].copy_from_slice(&o.detection_id.as_bytes()[..cut]);
        id
    });
    r
}

/// Where the pixels start after `n` records.
fn pixels_offset(n: usize) -> usize {
    (n * size_of::<ObjectRecord>()).next_multiple_of(PIXELS_ALIGNMENT)
}

/// Publishes processed frames on an iceoryx2 service.
pub struct ResultsPublisher {
    inner: ShmPublisher<ResultsHeader>,
}

impl ResultsPublisher {
    pub fn new(node_name: &str, service_name: &str) -> Result<ResultsPublisher, ShmError> {
        Ok(ResultsPublisher { inner: ShmPublisher::new(node_name, service_name)? })
    }

    pub fn service_name(&self) -> &str {
        self.inner.service_name()
    }

    /// One sample: `records`, then `pixels` (the frame's rows as `frame` describes them).
    pub fn publish(
        &mut self,
        frame: FrameHeader,
        pixels: &[u8],
        category: &str,
        records: &[ObjectRecord],
        inference_ms: f64,
    ) -> Result<(), ShmError> {
        let offset = pixels_offset(records.len());
        let header = ResultsHeader {
            frame,
            num_objects: records.len() as u32,
            record_size: size_of::<ObjectRecord>() as u32,
            pixels_offset: offset as u64,
            pixels_len: pixels.len() as u64,
            inference_ms,
            category: fixed_str(category).unwrap_or([0; 32]),
        };
        // Room for a few more objects than this frame has, so the port is not remade every time
        // the object count grows.
        self.inner.reserve(pixels_offset(records.len().max(8)) + pixels.len())?;
        self.inner.publish(offset + pixels.len(), |payload| {
            let record_bytes: &[u8] = bytemuck::cast_slice(records);
            payload[..record_bytes.len()].copy_from_slice(record_bytes);
            payload[offset..].copy_from_slice(pixels);
            header
        })
    }
}

/// A received processed frame, in shared memory until dropped.
pub struct ResultsSample {
    sample: Sample<ipc::Service, [u8], ResultsHeader>,
}

impl ResultsSample {
    pub fn header(&self) -> &ResultsHeader {
        self.sample.user_header()
    }

    pub fn category(&self) -> String {
        read_fixed_str(&self.header().category)
    }

    /// The object records, read in place; an error when the sample's layout is not ours.
    pub fn objects(&self) -> Result<&[ObjectRecord], ShmError> {
        let h = self.header();
        let bytes = self.sample.payload();
        let records = (h.record_size as usize == size_of::<ObjectRecord>())
            .then(|| bytes.get(..h.num_objects as usize * size_of::<ObjectRecord>()))
            .flatten()
            .and_then(|b| bytemuck::try_cast_slice(b).ok());
        records.ok_or(ShmError::Records { objects: h.num_objects, record_size: h.record_size, payload: bytes.len() })
    }

    /// The frame's raw rows.
    pub fn pixels(&self) -> &[u8] {
        let h = self.header();
        let bytes = self.sample.payload();
        let start = (h.pixels_offset as usize).min(bytes.len());
        let end = (start + h.pixels_len as usize).min(bytes.len());
        &bytes[start..end]
    }

    /// The frame, checked like a sensor_msgs/Image.
    pub fn view(&self) -> Result<Interleaved8<'_>, ImageError> {
        view_rows(&self.header().frame, self.pixels())
    }
}

/// Receives processed frames (what a consumer process runs; `examples/iceoryx2_consumer.rs`).
pub struct ResultsSubscriber {
    inner: ShmSubscriber<ResultsHeader>,
}

impl ResultsSubscriber {
    pub fn new(node_name: &str, service_name: &str) -> Result<ResultsSubscriber, ShmError> {
        Ok(ResultsSubscriber { inner: ShmSubscriber::new(node_name, service_name)? })
    }

    /// Blocks until a processed frame is announced or `timeout` passes.
    pub fn wait(&self, timeout: std::time::Duration) -> Result<bool, ShmError> {
        self.inner.wait(timeout)
    }

    pub fn receive(&self) -> Result<Option<ResultsSample>, ShmError> {
        Ok(self.inner.receive()?.map(|sample| ResultsSample { sample }))
    }
}
