//! Occluders drawn in front of the object, nearer than anything of it, so the z-buffer marks
//! what they hide and the labels stay exact: a bar crossing the object's box somewhere, and a
//! table as the chairs of room photos stand behind their tables.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::materials::random_material;
use super::raster::{Canvas, Material, Projected};

/// The keypoints' box on the canvas and a depth nearer than any of the object's solids.
struct Front {
    x: [f64; 2],
    y: [f64; 2],
    near: f64,
}

impl Front {
    fn of(points: &[Projected]) -> Front {
        let (x0, x1) = points.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p.x), hi.max(p.x)));
        let (y0, y1) = points.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p.y), hi.max(p.y)));
        let near = points.iter().map(|p| p.depth - 4.0 * p.world_radius.abs()).fold(f64::MAX, f64::min) - 1.0;
        Front { x: [x0, x1], y: [y0, y1], near }
    }
}

/// A bar in front of everything, crossing the object's box somewhere.
pub fn bar(canvas: &mut Canvas, points: &[Projected], rng: &mut ChaCha8Rng) {
    let Front { x: [x0, x1], y: [y0, y1], near } = Front::of(points);
    let radius = rng.random_range(0.04..0.12) * (x1 - x0).max(y1 - y0).max(1.0);
    let end = |rng: &mut ChaCha8Rng| Projected {
        x: rng.random_range(x0..=x1.max(x0 + 1.0)),
        y: rng.random_range(y0..=y1.max(y0 + 1.0)),
        depth: near,
        radius,
        world_radius: 0.0,
    };
    let (a, b) = (end(rng), end(rng));
    canvas.capsule(a, b, &random_material(rng));
}

/// A table: its top seen edge-on or a little from above, crossing the object's box between a
/// third and three-quarters of its height, on two legs that reach below the box.
pub fn table(canvas: &mut Canvas, points: &[Projected], material: &Material, rng: &mut ChaCha8Rng) {
    let Front { x: [x0, x1], y: [y0, y1], near } = Front::of(points);
    let (w, h) = ((x1 - x0).max(1.0), (y1 - y0).max(1.0));
    // The top: a band across part of the box, its near edge lower than its far edge when seen
    // from above.
    let top_y = y0 + rng.random_range(0.35..0.75) * h;
    let thickness = rng.random_range(0.03..0.08) * h;
    let seen_from_above = rng.random_range(0.0..0.12) * h;
    let (left, right) = if rng.random_bool(0.5) {
        (x0 - rng.random_range(0.0..0.6) * w, x0 + rng.random_range(0.5..1.2) * w)
    } else {
        (x0 + rng.random_range(-0.2..0.5) * w, x1 + rng.random_range(0.0..0.6) * w)
    };
    let corner = |x: f64, y: f64| Projected { x, y, depth: near, radius: 0.0, world_radius: 0.0 };
    let quad = [
        corner(left, top_y - seen_from_above),
        corner(right, top_y - seen_from_above),
        corner(right, top_y + thickness),
        corner(left, top_y + thickness),
    ];
    let (above, edge) = ([0.0, -0.8, -0.6], [0.0, 0.0, -1.0]);
    canvas.triangle([quad[0], quad[1], quad[2]], if seen_from_above > thickness { above } else { edge }, material);
    canvas.triangle([quad[0], quad[2], quad[3]], edge, material);
    // Two legs from under the top to below the box, at or near the top's ends.
    let leg_radius = rng.random_range(0.015..0.04) * w.max(h);
    let inset = rng.random_range(0.02..0.15) * (right - left);
    for x in [left + inset, right - inset] {
        let end = |y: f64| Projected { x, y, depth: near, radius: leg_radius, world_radius: 0.0 };
        canvas.capsule(end(top_y + thickness), end(y1 + rng.random_range(0.05..0.4) * h), material);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_table_covers_part_of_the_box_and_is_nearer_than_the_object() {
        let points: Vec<Projected> = [(40.0, 40.0), (80.0, 40.0), (40.0, 120.0), (80.0, 120.0)]
            .map(|(x, y)| Projected { x, y, depth: 50.0, radius: 2.0, world_radius: 0.1 })
            .to_vec();
        for seed in 0..20 {
            let mut canvas = Canvas::new(120, 160);
            let m = Material { albedo: [0.5; 3], ambient: 0.3, light: [0.0, 0.0, -1.0], light_colour: [1.0; 3] };
            table(&mut canvas, &points, &m, &mut ChaCha8Rng::seed_from_u64(seed));
            let covered: Vec<f32> = canvas.depth.iter().copied().filter(|d| d.is_finite()).collect();
            assert!(!covered.is_empty(), "seed {seed}: nothing drawn");
            assert!(covered.iter().all(|&d| d < 50.0), "seed {seed}: drawn behind the object");
            let box_rows = (40..120).filter(|&r| (40..80).any(|c| canvas.depth[r * 120 + c].is_finite())).count();
            assert!(box_rows < 80, "seed {seed}: the whole box is hidden");
        }
    }
}
