//! A constant-velocity Kalman filter on independent axes: per axis the state is (value, rate),
//! the process is white acceleration noise, the measurement is the value.
//!
//! Written here rather than taken from a crate: each axis is a 2×2 filter in closed form (a few
//! lines), the rotation's axes are error states that `PoseFilter` re-centres on SO(3) after every
//! update, and the process noise is tied to the measurement's own variance through one time
//! constant (below), which the general-purpose Kalman crates do not model.

/// The process noise that gives the filter a response time `time_constant` seconds: for the
/// continuous white-acceleration model with measurement noise density `r·dt`, the steady-state
/// filter is a second-order system of natural frequency `(q / (r·dt))^¼` (damping 1/√2), so
/// `q = r·dt / τ⁴`. It follows ramps with no steady-state lag (a constant rate is its model).
fn process_noise(measurement_variance: f64, dt: f64, time_constant: f64) -> f64 {
    measurement_variance * dt / time_constant.powi(4)
}

/// One axis: value `x`, rate `v`, and their covariance `[[pxx, pxv], [pxv, pvv]]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    pub x: f64,
    pub v: f64,
    pxx: f64,
    pxv: f64,
    pvv: f64,
}

/// The rate's prior variance at the start of a track, per second squared of the value's variance:
/// nothing is known of the motion yet, so the first frames set it.
const INITIAL_RATE_VARIANCE_PER_VALUE_VARIANCE: f64 = 100.0;

impl Axis {
    /// An axis started at the measured `x` with its `variance`, at rest but unsure of its rate.
    pub fn start(x: f64, variance: f64) -> Axis {
        Axis { x, v: 0.0, pxx: variance, pxv: 0.0, pvv: INITIAL_RATE_VARIANCE_PER_VALUE_VARIANCE * variance }
    }

    /// The state `dt` seconds on; `r` is the measurement variance the process noise is tied to.
    pub fn predict(&mut self, dt: f64, r: f64, time_constant: f64) {
        let q = process_noise(r, dt, time_constant);
        self.x += self.v * dt;
        let pxx = self.pxx + 2.0 * dt * self.pxv + dt * dt * self.pvv + q * dt.powi(3) / 3.0;
        let pxv = self.pxv + dt * self.pvv + q * dt * dt / 2.0;
        let pvv = self.pvv + q * dt;
        (self.pxx, self.pxv, self.pvv) = (pxx, pxv, pvv);
    }

    /// The innovation's variance for a measurement of variance `r`.
    pub fn innovation_variance(&self, r: f64) -> f64 {
        self.pxx + r
    }

    /// Takes in the measurement `z` of variance `r`.
    pub fn update(&mut self, z: f64, r: f64) {
        let s = self.innovation_variance(r);
        let (kx, kv) = (self.pxx / s, self.pxv / s);
        let y = z - self.x;
        self.x += kx * y;
        self.v += kv * y;
        let (pxx, pxv, pvv) = (self.pxx, self.pxv, self.pvv);
        self.pxx = (1.0 - kx) * pxx;
        self.pxv = (1.0 - kx) * pxv;
        self.pvv = pvv - kv * pxv;
    }

    /// The value's variance.
    pub fn variance(&self) -> f64 {
        self.pxx
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// A ramp seen through unit noise at 10 Hz: the filter has no lag on it, and its frame-to-
    /// frame steps scatter several times less than the measurements'.
    #[test]
    fn follows_a_ramp_without_lag_and_with_less_jitter() {
        let (dt, tau, rate) = (0.1, 0.4, 2.0);
        let noise = Normal::new(0.0, 1.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let truth: Vec<f64> = (0..2000).map(|k| rate * k as f64 * dt).collect();
        let z: Vec<f64> = truth.iter().map(|t| t + noise.sample(&mut rng)).collect();
        let mut axis = Axis::start(z[0], 1.0);
        let (mut est, mut rates) = (vec![axis.x], vec![axis.v]);
        for &zk in &z[1..] {
            axis.predict(dt, 1.0, tau);
            axis.update(zk, 1.0);
            est.push(axis.x);
            rates.push(axis.v);
        }
        let settled = 100..truth.len();
        let bias: f64 = settled.clone().map(|k| est[k] - truth[k]).sum::<f64>() / settled.len() as f64;
        assert!(bias.abs() < 0.1, "lag shows as a bias of {bias}");
        let jitter = |s: &[f64]| {
            let d: Vec<f64> = settled.clone().skip(1).map(|k| (s[k] - s[k - 1]) - (truth[k] - truth[k - 1])).collect();
            (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt()
        };
        let ratio = jitter(&z) / jitter(&est);
        assert!(ratio > 3.0, "jitter only {ratio:.2}x lower");
        let mean_rate = settled.clone().map(|k| rates[k]).sum::<f64>() / settled.len() as f64;
        assert!((mean_rate - rate).abs() < 0.1, "mean rate {mean_rate}");
    }
}
