//! What the model crate's benches share.

use std::time::{Duration, Instant};

/// The median time of `run` over at least 5 and at most 200 calls within `budget`, after one
/// warm-up call.
pub fn median_of(budget: Duration, mut run: impl FnMut()) -> Duration {
    run();
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 5 || (start.elapsed() < budget && times.len() < 200) {
        let t = Instant::now();
        run();
        times.push(t.elapsed());
    }
    times.sort();
    times[times.len() / 2]
}
