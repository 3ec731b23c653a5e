//! `mock_camera`'s parameters (ROS 2 names, types and defaults), read once at start.

use std::collections::BTreeMap;
use std::path::PathBuf;

use inn3d_launch::ParamValue;
use inn3d_model::contract::ModelJson;
use inn3d_model::depth::DepthEncoding;
use inn3d_model::meshes::MeshSplit;
use inn3d_model::metric_pose::typical_diagonal;
use inn3d_model::render::{MeshSource, RenderConfig, Trajectory};

use crate::config::{ConfigError, Reader};

/// Where the frames go: DDS, or the images over iceoryx2 shared memory (the rest on DDS).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    Dds,
    Iceoryx2,
}

/// What `-p depth:=true` asks for: the encoding and the objects' typical size (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthSettings {
    pub encoding: DepthEncoding,
    pub object_size: f64,
}

/// Every parameter, checked.
#[derive(Debug, Clone)]
pub struct MockCameraConfig {
    pub model_dir: Option<PathBuf>,
    pub rate: f64,
    /// Frames to send; 0: forever (a folder loops).
    pub frames: u64,
    pub width: usize,
    pub height: usize,
    pub objects: usize,
    pub seed: u64,
    pub frame_id: String,
    pub focal_length: f64,
    pub start_delay: f64,
    pub image_dir: Option<PathBuf>,
    /// Larger photos are scaled down to this side; 0: as they are.
    pub image_max_side: usize,
    /// How scenes are drawn: stick figures, or with `mesh_library` the meshes of its `mesh_split`.
    pub render: RenderConfig,
    /// A smooth camera path about the same objects; `None` (`random`): new objects every frame.
    pub trajectory: Option<Trajectory>,
    pub transport: Transport,
    /// The iceoryx2 service; empty: `inn3d/<image topic>`.
    pub iceoryx2_service: String,
    pub bag: Option<PathBuf>,
    /// Depth images parameters, before the model fills in a typical size (`object_size` 0).
    depth: Option<(DepthEncoding, f64)>,
}

pub fn defaults() -> BTreeMap<String, ParamValue> {
    use ParamValue::*;
    [
        ("model_dir", String("".into())),
        ("rate", Double(5.0)),
        ("frames", Integer(0)),
        ("width", Integer(640)),
        ("height", Integer(480)),
        ("objects", Integer(1)),
        ("seed", Integer(1000)),
        ("frame_id", String("camera_optical_frame".into())),
        ("focal_length", Double(525.0)),
        ("start_delay", Double(0.0)),
        ("image_dir", String("".into())),
        ("image_max_side", Integer(0)),
        ("mesh_library", String("".into())),
        ("mesh_split", String("test".into())),
        ("trajectory", String("random".into())),
        ("transport", String("dds".into())),
        ("iceoryx2_service", String("".into())),
        ("bag", String("".into())),
        ("depth", Bool(false)),
        ("depth_encoding", String("16UC1".into())),
        ("object_size", Double(0.0)),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// A path parameter; empty is none.
fn path(r: &Reader, name: &str) -> Result<Option<PathBuf>, ConfigError> {
    Ok(Some(r.string(name)?).filter(|s| !s.is_empty()).map(PathBuf::from))
}

fn value(name: &str, reason: String) -> ConfigError {
    ConfigError::Value { name: name.into(), reason }
}

/// A non-negative integer parameter.
fn count(r: &Reader, name: &str) -> Result<u64, ConfigError> {
    let v = r.integer(name)?;
    u64::try_from(v).map_err(|_| value(name, format!("{v} must be ≥ 0")))
}

impl MockCameraConfig {
    pub fn from_params(p: &BTreeMap<String, ParamValue>) -> Result<MockCameraConfig, ConfigError> {
        let r = Reader(p);
        let rate = r.double("rate")?;
        if !(rate.is_finite() && rate > 0.0) {
            return Err(value("rate", format!("{rate} must be > 0")));
        }
        let image_dir = path(&r, "image_dir")?;
        let transport = r.choice("transport", &[("dds", Transport::Dds), ("iceoryx2", Transport::Iceoryx2)])?;
        let trajectory = match r.string("trajectory")?.as_str() {
            "random" => None,
            other => Some(other.parse().map_err(|e: inn3d_model::ModelError| value("trajectory", e.to_string()))?),
        };
        let depth = match r.bool("depth")? {
            false => None,
            true if image_dir.is_some() => return Err(value("depth", "photos from image_dir have no depth".into())),
            true => {
                let encoding = r.string("depth_encoding")?;
                let encoding = DepthEncoding::from_ros(&encoding)
                    .ok_or_else(|| value("depth_encoding", format!("{encoding:?}: expected 16UC1 or 32FC1")))?;
                Some((encoding, r.double("object_size")?))
            }
        };
        Ok(MockCameraConfig {
            model_dir: path(&r, "model_dir")?,
            rate,
            frames: count(&r, "frames")?,
            width: r.positive("width")?,
            height: r.positive("height")?,
            objects: count(&r, "objects")? as usize,
            seed: count(&r, "seed")?,
            frame_id: r.string("frame_id")?,
            focal_length: r.double("focal_length")?,
            start_delay: r.double("start_delay")?.max(0.0),
            image_dir,
            image_max_side: count(&r, "image_max_side")? as usize,
            render: scene_render(&r)?,
            trajectory,
            transport,
            iceoryx2_service: r.string("iceoryx2_service")?,
            bag: path(&r, "bag")?,
            depth,
        })
    }

    /// The depth images asked for, each object at a true size about `object_size` (0: the
    /// category's typical size).
    pub fn depth(&self, model: &ModelJson) -> Option<DepthSettings> {
        self.depth.map(|(encoding, size)| {
            let object_size = match size {
                s if s > 0.0 && s.is_finite() => s,
                _ => typical_diagonal(&model.category).unwrap_or(1.0),
            };
            DepthSettings { encoding, object_size }
        })
    }
}

/// How scenes are drawn: stick figures, or with `mesh_library` the meshes of its `mesh_split`
/// (`inn3d meshes import`; the held-out test meshes by default).
fn scene_render(r: &Reader) -> Result<RenderConfig, ConfigError> {
    let Some(library) = path(r, "mesh_library")? else { return Ok(RenderConfig::default()) };
    let split: MeshSplit = r.string("mesh_split")?.parse().map_err(|e| value("mesh_split", format!("{e}")))?;
    let meshes = MeshSource { library, split, probability: 1.0 };
    Ok(RenderConfig { meshes: Some(meshes), ..RenderConfig::default() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_and_bad_values_name_the_parameter() {
        let c = MockCameraConfig::from_params(&defaults()).unwrap();
        assert_eq!((c.rate, c.frames, c.width, c.height, c.transport), (5.0, 0, 640, 480, Transport::Dds));
        assert!(c.trajectory.is_none() && c.depth.is_none() && c.bag.is_none() && c.image_dir.is_none());
        let with = |name: &str, v: ParamValue| {
            let mut p = defaults();
            p.insert(name.into(), v);
            MockCameraConfig::from_params(&p)
        };
        for (name, v) in [
            ("rate", ParamValue::Double(0.0)),
            ("frames", ParamValue::Integer(-1)),
            ("transport", ParamValue::String("udp".into())),
            ("trajectory", ParamValue::String("spiral".into())),
            ("depth_encoding", ParamValue::String("8UC1".into())),
            ("width", ParamValue::String("wide".into())),
        ] {
            let mut p = defaults();
            p.insert("depth".into(), ParamValue::Bool(true));
            p.insert(name.into(), v);
            let e = MockCameraConfig::from_params(&p).unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
        }
        let orbit = with("trajectory", ParamValue::String("orbit".into())).unwrap();
        assert!(orbit.trajectory.is_some());
        let mut photos_with_depth = defaults();
        photos_with_depth.insert("image_dir".into(), ParamValue::String("photos".into()));
        photos_with_depth.insert("depth".into(), ParamValue::Bool(true));
        assert!(MockCameraConfig::from_params(&photos_with_depth).unwrap_err().to_string().contains("depth"));
    }
}
