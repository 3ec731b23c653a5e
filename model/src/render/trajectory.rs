//! Smooth camera paths around one object, for the track filter's bench and `mock_camera`: the
//! object of a synthetic sample seen from a viewpoint that moves with time, with the exact truth
//! of every frame (the sample's parameters at that time).

use std::f64::consts::TAU;
use std::str::FromStr;

use crate::camera::project_shape;
use crate::error::{ModelError, Result};
use crate::synth::Sample;

/// How the camera moves about the object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Trajectory {
    /// Around the object at a steady 30°/s of azimuth, at the sample's elevation.
    Orbit,
    /// Sideways past the object and back (a triangle wave of the translation, 8 s per cycle),
    /// the view turning with it (parallax, ±15° of azimuth).
    Dolly,
    /// Held by hand at the sample's viewpoint: slow, smooth sway of a few degrees and pixels.
    Shake,
}

/// Azimuth rate of the orbit (rad/s).
const ORBIT_RATE: f64 = 30.0 * std::f64::consts::PI / 180.0;
/// The dolly's sideways reach (input-plane pixels), cycle (s) and view turn at its ends (rad).
const DOLLY_REACH: f64 = 30.0;
const DOLLY_PERIOD: f64 = 8.0;
const DOLLY_TURN: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// The hand's sway: a sum of sines at these frequencies (Hz), with these amplitudes on azimuth,
/// elevation, roll (degrees) and the translation's x and y (pixels).
const SHAKE_HZ: [f64; 3] = [0.4, 0.9, 1.7];
const SHAKE_DEGREES: [f64; 3] = [3.0, 2.0, 1.5];
const SHAKE_PIXELS: f64 = 4.0;

impl FromStr for Trajectory {
    type Err = ModelError;

    fn from_str(s: &str) -> Result<Trajectory> {
        match s {
            "orbit" => Ok(Trajectory::Orbit),
            "dolly" => Ok(Trajectory::Dolly),
            "shake" => Ok(Trajectory::Shake),
            other => Err(ModelError::InvalidConfig(format!("trajectory {other:?}: expected orbit, dolly or shake"))),
        }
    }
}

impl Trajectory {
    pub const ALL: [Trajectory; 3] = [Trajectory::Orbit, Trajectory::Dolly, Trajectory::Shake];

    pub fn as_str(self) -> &'static str {
        match self {
            Trajectory::Orbit => "orbit",
            Trajectory::Dolly => "dolly",
            Trajectory::Shake => "shake",
        }
    }

    /// `base` seen `time` seconds along the path (its shape unchanged); its 2D keypoints are
    /// projected again into an input plane of `image_size`. The heatmaps are the caller's.
    pub fn at(self, base: &Sample, image_size: [u32; 2], time: f64) -> Result<Sample> {
        let mut params = base.params.clone();
        match self {
            Trajectory::Orbit => params.angles.azimuth += ORBIT_RATE * time,
            Trajectory::Dolly => {
                let phase = (time / DOLLY_PERIOD).rem_euclid(1.0);
                // A triangle wave in [-1, 1] from 0: out, back past the start, in again, at a
                // constant speed.
                let side = if phase < 0.25 {
                    4.0 * phase
                } else if phase < 0.75 {
                    2.0 - 4.0 * phase
                } else {
                    4.0 * phase - 4.0
                };
                params.translation.x += DOLLY_REACH * side;
                params.angles.azimuth += DOLLY_TURN * side;
            }
            Trajectory::Shake => {
                // Each component gets its own phases, drawn from the sample's index so that
                // objects sway differently; zero at time 0, so the path starts at the sample.
                let sway = |component: u64| -> f64 {
                    SHAKE_HZ
                        .iter()
                        .enumerate()
                        .map(|(k, hz)| {
                            let phase = (base.index.wrapping_mul(7919) + component * 31 + k as u64 * 17) as f64 * 0.618;
                            ((TAU * hz * time + phase).sin() - phase.sin()) / SHAKE_HZ.len() as f64
                        })
                        .sum()
                };
                let a = &mut params.angles;
                a.azimuth += SHAKE_DEGREES[0].to_radians() * sway(0);
                a.elevation += SHAKE_DEGREES[1].to_radians() * sway(1);
                a.roll += SHAKE_DEGREES[2].to_radians() * sway(2);
                params.translation.x += SHAKE_PIXELS * sway(3);
                params.translation.y += SHAKE_PIXELS * sway(4);
            }
        }
        params.angles.azimuth = params.angles.azimuth.rem_euclid(TAU);
        let centre = image_size.map(|v| v as f64 / 2.0);
        let keypoints_2d = project_shape(&base.keypoints_3d, &params, centre)?;
        Ok(Sample { params, keypoints_2d, heatmaps: Vec::new(), ..base.clone() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Skeleton;
    use crate::synth::{Generator, SynthConfig};

    #[test]
    fn paths_move_smoothly_and_start_at_the_sample() {
        let chair = Skeleton::builtin("chair").unwrap();
        let base = Generator::new(chair.clone(), SynthConfig::default(), 5).unwrap().sample(3).unwrap();
        for t in Trajectory::ALL {
            let start = t.at(&base, chair.image_size, 0.0).unwrap();
            assert!((start.keypoints_2d.clone() - &base.keypoints_2d).abs().max() < 1e-6, "{t:?} starts at the sample");
            // A tenth of a second moves every keypoint by at most a few pixels.
            for k in 0..100 {
                let (a, b) = (k as f64 * 0.1, (k + 1) as f64 * 0.1);
                let step = t.at(&base, chair.image_size, b).unwrap().keypoints_2d
                    - t.at(&base, chair.image_size, a).unwrap().keypoints_2d;
                assert!(step.abs().max() < 12.0, "{t:?} jumps {} px at {a} s", step.abs().max());
            }
            assert_eq!(t.as_str().parse::<Trajectory>().unwrap(), t);
        }
        let orbit = Trajectory::Orbit.at(&base, chair.image_size, 3.0).unwrap();
        let turned = (orbit.params.angles.azimuth - base.params.angles.azimuth).rem_euclid(TAU);
        assert!((turned - 90f64.to_radians()).abs() < 1e-9);
    }
}
