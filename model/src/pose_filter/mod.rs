//! One tracked object's pose over time: rotation on SO(3) and translation with constant-velocity
//! Kalman filters, shape (alpha) and 1/f smoothed, and gates that keep a single bad frame from
//! moving the track.
//!
//! The rotation is an error-state filter: the state is an orientation and an angular rate; each
//! frame predicts `q⁻ = exp(ω·dt) · q`, measures the rotation vector `log(q_z · q⁻⁻¹)` (small
//! while the track follows), updates three [`Axis`] filters on it and folds the correction back
//! into the orientation. A single image fixes the view only up to the flips of the 3D-INN
//! interpreter (a side view read as a back view, 90–180° off), so a view more than `flip_gate`
//! from the prediction is held back: the track keeps its predicted pose until the new view has
//! persisted for `hold_frames` frames, then it switches to it. A translation more than
//! `outlier_gate` standard deviations from the prediction is held the same way.

mod constant_velocity;

use nalgebra::{DVector, UnitQuaternion, Vector3};

use constant_velocity::Axis;

/// How the filter follows a track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterSettings {
    /// Response time (s) of the rotation and translation filters: larger is steadier and slower
    /// to follow a change of speed; a constant speed is followed without lag at any value.
    pub time_constant: f64,
    /// Time constant (s) of the first-order smoothing of the shape and of 1/f.
    pub shape_time_constant: f64,
    /// A view further than this (radians) from the predicted one is held back.
    pub flip_gate: f64,
    /// A translation further than this many standard deviations of the innovation is held back.
    pub outlier_gate: f64,
    /// Frames a held-back view or translation must persist before the track takes it.
    pub hold_frames: u32,
    /// A gap (s) after which the track starts afresh from the new frame.
    pub max_gap: f64,
}

impl Default for FilterSettings {
    fn default() -> Self {
        FilterSettings {
            time_constant: 0.4,
            shape_time_constant: 1.0,
            flip_gate: 30f64.to_radians(),
            outlier_gate: 4.0,
            hold_frames: 5,
            max_gap: 1.0,
        }
    }
}

/// One frame's pose of the object, as the interpreter and the metric pose give it.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseMeasurement {
    /// Header time, seconds.
    pub stamp: f64,
    pub orientation: UnitQuaternion<f64>,
    pub position: Vector3<f64>,
    /// Variances of the position on the camera's x, y, z axes.
    pub position_variance: Vector3<f64>,
    /// Variance of the rotation about each axis (rad²).
    pub rotation_variance: f64,
    pub alpha: DVector<f64>,
    pub inv_focal: f64,
}

/// What the filter did with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FilterStep {
    /// The track's first frame (or the first after a gap or a jump back in time).
    Started,
    /// The frame was taken in.
    Followed,
    /// The view lay beyond the flip gate: the pose is the prediction.
    HeldView,
    /// The translation lay beyond the outlier gate: the pose is the prediction.
    HeldTranslation,
    /// A held-back view persisted for `hold_frames`: the track took it.
    SwitchedView,
    /// A held-back translation persisted for `hold_frames`: the track took it.
    MovedTranslation,
}

impl FilterStep {
    /// The diagnostics counter's name.
    pub fn as_str(self) -> &'static str {
        match self {
            FilterStep::Started => "started",
            FilterStep::Followed => "followed",
            FilterStep::HeldView => "view_flip_held",
            FilterStep::HeldTranslation => "translation_outlier_held",
            FilterStep::SwitchedView => "view_switched",
            FilterStep::MovedTranslation => "translation_jumped",
        }
    }
}

/// The track's pose after a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FilteredPose {
    pub orientation: UnitQuaternion<f64>,
    pub position: Vector3<f64>,
    /// Row-major 6×6 (x, y, z, rotation about x, y, z), from the filter.
    pub covariance: [f64; 36],
    pub alpha: DVector<f64>,
    pub inv_focal: f64,
    pub step: FilterStep,
}

/// A measurement held back by a gate: for how many frames it has persisted (each within the
/// gate of the one before), and for how many frames in a row the gate has held something back.
#[derive(Debug, Clone)]
struct Pending<T> {
    value: T,
    frames: u32,
    held: u32,
}

/// The filter of one track.
#[derive(Debug, Clone)]
pub struct PoseFilter {
    settings: FilterSettings,
    stamp: f64,
    orientation: UnitQuaternion<f64>,
    /// Error state of the rotation (its `x` is zero after every fold) and the angular rate.
    rotation: [Axis; 3],
    position: [Axis; 3],
    alpha: DVector<f64>,
    inv_focal: f64,
    held_view: Option<Pending<UnitQuaternion<f64>>>,
    held_position: Option<Pending<Vector3<f64>>>,
}

impl PoseFilter {
    /// A track started at `m`.
    pub fn start(settings: FilterSettings, m: &PoseMeasurement) -> PoseFilter {
        PoseFilter {
            settings,
            stamp: m.stamp,
            orientation: m.orientation,
            rotation: [Axis::start(0.0, m.rotation_variance); 3],
            position: std::array::from_fn(|i| Axis::start(m.position[i], m.position_variance[i])),
            alpha: m.alpha.clone(),
            inv_focal: m.inv_focal,
            held_view: None,
            held_position: None,
        }
    }

    /// New settings (a runtime parameter change); the state stays.
    pub fn set_settings(&mut self, settings: FilterSettings) {
        self.settings = settings;
    }

    /// The header time of the last frame taken.
    pub fn stamp(&self) -> f64 {
        self.stamp
    }

    /// Takes in the frame `m` and returns the track's pose at its stamp.
    pub fn update(&mut self, m: &PoseMeasurement) -> FilteredPose {
        let dt = m.stamp - self.stamp;
        let s = self.settings;
        if !(dt > 0.0 && dt <= s.max_gap) || m.alpha.len() != self.alpha.len() {
            *self = PoseFilter::start(s, m);
            return self.pose(m, FilterStep::Started);
        }
        self.stamp = m.stamp;
        let view = self.take_rotation(m, dt);
        let translation = self.take_position(m, dt);
        let step = match (view, translation) {
            (FilterStep::Followed, FilterStep::Followed) => {
                let a = 1.0 - (-dt / s.shape_time_constant.max(1e-9)).exp();
                self.alpha += (&m.alpha - &self.alpha) * a;
                self.inv_focal += (m.inv_focal - self.inv_focal) * a;
                FilterStep::Followed
            }
            (FilterStep::Followed, other) => other,
            (view, _) => view,
        };
        self.pose(m, step)
    }

    /// The rotation part of a frame: predicted, gated, then updated or held.
    fn take_rotation(&mut self, m: &PoseMeasurement, dt: f64) -> FilterStep {
        let (r, tau) = (m.rotation_variance, self.settings.time_constant);
        let rate = Vector3::new(self.rotation[0].v, self.rotation[1].v, self.rotation[2].v);
        self.orientation = UnitQuaternion::from_scaled_axis(rate * dt) * self.orientation;
        for axis in &mut self.rotation {
            axis.x = 0.0;
            axis.predict(dt, r, tau);
        }
        let innovation = (m.orientation * self.orientation.inverse()).scaled_axis();
        if innovation.norm() > self.settings.flip_gate {
            return match hold(&mut self.held_view, m.orientation, self.settings.hold_frames, |a, b| {
                a.angle_to(b) <= self.settings.flip_gate
            }) {
                true => {
                    self.orientation = m.orientation;
                    self.rotation = [Axis::start(0.0, r); 3];
                    FilterStep::SwitchedView
                }
                false => FilterStep::HeldView,
            };
        }
        self.held_view = None;
        for (i, axis) in self.rotation.iter_mut().enumerate() {
            axis.update(innovation[i], r);
        }
        let correction = Vector3::new(self.rotation[0].x, self.rotation[1].x, self.rotation[2].x);
        self.orientation = UnitQuaternion::from_scaled_axis(correction) * self.orientation;
        FilterStep::Followed
    }

    /// The translation part of a frame: predicted, gated, then updated or held.
    fn take_position(&mut self, m: &PoseMeasurement, dt: f64) -> FilterStep {
        let tau = self.settings.time_constant;
        let mut distance2 = 0.0;
        for (i, axis) in self.position.iter_mut().enumerate() {
            axis.predict(dt, m.position_variance[i], tau);
            distance2 += (m.position[i] - axis.x).powi(2) / axis.innovation_variance(m.position_variance[i]);
        }
        let gate = self.settings.outlier_gate;
        if distance2.sqrt() > gate {
            let close = |a: &Vector3<f64>, b: &Vector3<f64>| {
                (0..3).map(|i| (a[i] - b[i]).powi(2) / (2.0 * m.position_variance[i])).sum::<f64>().sqrt() <= gate
            };
            return match hold(&mut self.held_position, m.position, self.settings.hold_frames, close) {
                true => {
                    self.position = std::array::from_fn(|i| Axis::start(m.position[i], m.position_variance[i]));
                    FilterStep::MovedTranslation
                }
                false => FilterStep::HeldTranslation,
            };
        }
        self.held_position = None;
        for (i, axis) in self.position.iter_mut().enumerate() {
            axis.update(m.position[i], m.position_variance[i]);
        }
        FilterStep::Followed
    }

    fn pose(&self, m: &PoseMeasurement, step: FilterStep) -> FilteredPose {
        let mut covariance = [0.0; 36];
        for i in 0..3 {
            covariance[i * 6 + i] = self.position[i].variance();
            covariance[(i + 3) * 6 + i + 3] = self.rotation[i].variance();
        }
        // Along the ray the metric pose's variance is mostly the size prior's, which every frame
        // shares: averaging frames cannot shrink it, so it stays at least the frame's own.
        covariance[2 * 6 + 2] = covariance[2 * 6 + 2].max(m.position_variance.z);
        FilteredPose {
            orientation: self.orientation,
            position: Vector3::new(self.position[0].x, self.position[1].x, self.position[2].x),
            covariance,
            alpha: self.alpha.clone(),
            inv_focal: self.inv_focal,
            step,
        }
    }
}

/// Holds back `value`: counts the frames it persists (each within `close` of the last held one;
/// another starts the count again) and says when it has persisted for `hold_frames`, or when
/// the gate has held back twice that many frames in a row whatever they showed (a track that
/// no measurement agrees with any more is not kept on its prediction for ever).
fn hold<T: Clone>(
    pending: &mut Option<Pending<T>>,
    value: T,
    hold_frames: u32,
    close: impl Fn(&T, &T) -> bool,
) -> bool {
    let hold_frames = hold_frames.max(1);
    let (frames, held) = match pending.as_ref() {
        Some(p) if close(&p.value, &value) => (p.frames + 1, p.held + 1),
        Some(p) => (1, p.held + 1),
        None => (1, 1),
    };
    if frames >= hold_frames || held >= 2 * hold_frames {
        *pending = None;
        return true;
    }
    *pending = Some(Pending { value, frames, held });
    false
}

#[cfg(test)]
mod tests;
