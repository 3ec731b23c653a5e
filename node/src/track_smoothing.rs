//! Steady poses per track (`smoothing`): each track's pose goes through its own
//! [`PoseFilter`] (rotation on SO(3) and translation with constant-velocity Kalman filters, shape
//! and 1/f smoothed, a flip gate and an outlier gate), and the object's published pose, 3D
//! keypoints and covariance become the filter's. The 2D keypoints and the reprojected wireframe
//! stay the frame's own: they describe the image. The math is the model crate's; this file keeps
//! one filter per live track.

use std::collections::HashMap;

use inn3d_model::camera::angles_from_rotation;
use inn3d_model::pose_filter::{FilterSettings, FilterStep, PoseFilter, PoseMeasurement};
use nalgebra::Vector3;

use crate::pipeline::ObjectResult;

#[derive(Debug, Clone)]
pub struct TrackSmoother {
    settings: FilterSettings,
    filters: HashMap<u32, PoseFilter>,
}

impl TrackSmoother {
    pub fn new(settings: FilterSettings) -> TrackSmoother {
        TrackSmoother { settings, filters: HashMap::new() }
    }

    /// New settings (a runtime parameter change); the tracks keep their state.
    pub fn set_settings(&mut self, settings: FilterSettings) {
        self.settings = settings;
        for filter in self.filters.values_mut() {
            filter.set_settings(settings);
        }
    }

    /// Filters the poses of a frame stamped `stamp` (seconds) in place, each object by its
    /// `track_id`; returns what each filter did. Tracks not seen within `max_gap` are forgotten.
    pub fn apply(&mut self, stamp: f64, objects: &mut [ObjectResult]) -> Vec<FilterStep> {
        let max_gap = self.settings.max_gap;
        self.filters.retain(|_, f| (stamp - f.stamp()).abs() <= max_gap);
        objects.iter_mut().map(|o| self.filter(stamp, o)).collect()
    }

    /// One object's pose through its track's filter, rebuilt with its own model's skeleton and size
    /// prior.
    fn filter(&mut self, stamp: f64, o: &mut ObjectResult) -> FilterStep {
        let c = &o.pose.covariance;
        let params = &o.prediction.params;
        let m = PoseMeasurement {
            stamp,
            orientation: o.pose.orientation,
            position: o.pose.position,
            position_variance: Vector3::new(c[0], c[7], c[14]),
            rotation_variance: c[21],
            alpha: params.alpha.clone(),
            inv_focal: params.inv_focal,
        };
        let settings = self.settings;
        let filtered = match self.filters.get_mut(&o.track_id) {
            Some(filter) => filter.update(&m),
            None => {
                self.filters.insert(o.track_id, PoseFilter::start(settings, &m));
                return FilterStep::Started;
            }
        };
        // A shape the skeleton cannot build (it always can: alpha has the basis' length) keeps
        // the frame's own pose.
        let Ok(shape) = o.skeleton.shape(filtered.alpha.as_slice()) else { return filtered.step };
        o.pose = o.pose.placed(&shape, filtered.orientation, filtered.position, filtered.covariance, o.object_size);
        let elevation_hint = o.prediction.params.angles.elevation;
        let p = &mut o.prediction.params;
        p.angles = angles_from_rotation(filtered.orientation.to_rotation_matrix().matrix(), elevation_hint);
        p.alpha = filtered.alpha;
        p.inv_focal = filtered.inv_focal;
        o.prediction.shape = shape;
        filtered.step
    }
}
