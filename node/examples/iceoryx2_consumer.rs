//! A consumer on the same host as inn3d_node (a grasp planner, say): reads each processed frame
//! and its objects from iceoryx2 shared memory, in place, and prints one line per object with the
//! colour of the image under its first keypoint: pixels and skeletons of the same frame, no copy.
//!
//! ```text
//! inn3d_node --ros-args -p iceoryx2_results_service:=inn3d/results &
//! cargo run --release -p inn3d-node --example iceoryx2_consumer -- inn3d/results [FRAMES]
//! ```
//! The layout (for a C, C++ or Python reader) is in the README, "Zero-copy frames over iceoryx2".

use std::time::Duration;

use anyhow::{Context, Result};
use inn3d_node::shm::results::ResultsSubscriber;

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let service = args.next().unwrap_or_else(|| "inn3d/results".into());
    let frames: usize = args.next().map(|n| n.parse()).transpose().context("FRAMES must be a number")?.unwrap_or(0);
    let results = ResultsSubscriber::new("inn3d_consumer_example", &service)?;
    println!("reading processed frames from iceoryx2 service {service:?}");
    let mut seen = 0;
    while frames == 0 || seen < frames {
        let Some(sample) = results.receive()? else {
            // Block until the node announces the next frame (no polling).
            results.wait(Duration::from_secs(1))?;
            continue;
        };
        seen += 1;
        let h = sample.header();
        let header = h.frame.header();
        let image = sample.view()?;
        let objects = sample.objects()?;
        println!(
            "frame {} stamp {}.{:09} {}x{} {}: {} {}(s), inference {:.1} ms",
            h.frame.sequence,
            header.stamp.sec,
            header.stamp.nanosec,
            image.width,
            image.height,
            header.frame_id,
            objects.len(),
            sample.category(),
            h.inference_ms,
        );
        for o in objects {
            let [x, y] = o.keypoints_2d[0];
            let (px, py) =
                (x.round().clamp(0.0, image.width as f64 - 1.0), y.round().clamp(0.0, image.height as f64 - 1.0));
            let at = py as usize * image.step + px as usize * image.bytes_per_pixel;
            let rgb = image.rgb_offsets.map(|c| image.data[at + c]);
            let [tx, ty, tz] = o.position;
            println!(
                "  track {:>3}: position ({tx:.2}, {ty:.2}, {tz:.2}){}, keypoint 0 at ({x:.0}, {y:.0}) over colour {rgb:?}",
                o.track_id,
                if o.metric == 1 { " m" } else { " (crop units)" },
            );
        }
    }
    Ok(())
}
