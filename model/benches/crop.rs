//! The crop sampler (`CropWindow::sample`) alone: a 640×480 rgb8 frame into the estimator's
//! 120×160 input at three box sizes (enlarging, about 2× smaller, 4× smaller: 1, 4 and 16
//! sub-samples per output pixel), and the detector's letterbox (the whole frame into 320×320).
//! Medians of repeated runs on one thread, µs per crop.
//!
//! `cargo bench --workspace --bench crop`

use std::hint::black_box;
use std::time::Duration;

use inn3d_model::crop::{BoxXywh, CropWindow, Interleaved8};

mod common;
use common::median_of;

fn main() {
    let (w, h) = (640, 480);
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| ((i * 7919 + i / 641) % 251) as u8).collect();
    let frame = Interleaved8::packed_rgb(&rgb, w, h).expect("frame");
    let cases = [
        ("estimator, 90×120 box (enlarging)", BoxXywh { cx: 320.0, cy: 240.0, width: 90.0, height: 120.0 }, [120, 160]),
        (
            "estimator, 240×320 box (2× smaller)",
            BoxXywh { cx: 320.0, cy: 240.0, width: 240.0, height: 320.0 },
            [120, 160],
        ),
        (
            "estimator, 480×640 box (4× smaller, half outside)",
            BoxXywh { cx: 320.0, cy: 240.0, width: 480.0, height: 640.0 },
            [120, 160],
        ),
        ("detector letterbox, whole frame", BoxXywh { cx: 320.0, cy: 240.0, width: 640.0, height: 480.0 }, [320, 320]),
    ];
    println!("crop sampler, 640×480 rgb8 frame, one thread (median)");
    println!("| crop | output | sub-samples per pixel | µs per crop |");
    println!("|---|---|---|---|");
    let mut out = Vec::new();
    for (name, bbox, size) in cases {
        let window = CropWindow::new(bbox, 1.0, size, [w, h]).expect("window");
        let n = (window.scale().floor().clamp(1.0, 4.0)) as usize;
        let median = median_of(Duration::from_secs(2), || {
            out.clear();
            window.sample(black_box(&frame), size, &mut out).expect("sample");
            black_box(&out);
        });
        let us = median.as_secs_f64() * 1e6;
        println!("| {name} | {}×{} | {} | {us:.0} |", size[0], size[1], n * n);
    }
}
