//! A small z-buffered software rasteriser for the procedural objects: every skeleton edge is a
//! solid cylinder with rounded ends (a capsule), every joint a sphere, panels flat triangles, shaded with Lambert +
//! ambient light. Written by hand because the shapes are analytic: a per-pixel closest-point test
//! gives exact coverage, depth and normal without a mesh, which no raster crate does for us.

/// An RGB frame with a depth buffer (smaller depth is nearer the camera).
#[derive(Debug, Clone)]
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    /// Row-major RGB, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    pub depth: Vec<f32>,
}

/// A projected 3D point: image position (pixels), depth (camera units, smaller is nearer), and
/// the radius of the solid there, projected (pixels) and in camera units.
#[derive(Debug, Clone, Copy)]
pub struct Projected {
    pub x: f64,
    pub y: f64,
    pub depth: f64,
    pub radius: f64,
    pub world_radius: f64,
}

/// Surface colour and lighting of one solid.
#[derive(Debug, Clone, Copy)]
pub struct Material {
    pub albedo: [f32; 3],
    pub ambient: f32,
    /// Unit direction towards the light in view coordinates (x right, y down, z away from the camera).
    pub light: [f32; 3],
    pub light_colour: [f32; 3],
}

impl Canvas {
    pub fn new(width: usize, height: usize) -> Canvas {
        Canvas { width, height, rgb: vec![0; width * height * 3], depth: vec![f32::INFINITY; width * height] }
    }

    /// Whether the point `(x, y)` (pixels) lies inside the frame.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= 0.0 && y >= 0.0 && x < self.width as f64 && y < self.height as f64
    }

    /// Depth at pixel `(x, y)` (infinite where nothing was drawn or outside the frame).
    pub fn depth_at(&self, x: f64, y: f64) -> f32 {
        if !self.contains(x, y) {
            return f32::INFINITY;
        }
        self.depth[y.floor() as usize * self.width + x.floor() as usize]
    }

    /// Draws a capsule from `a` to `b` (radius interpolated along it) into the z-buffer.
    pub fn capsule(&mut self, a: Projected, b: Projected, material: &Material) {
        let pad = a.radius.max(b.radius) + 1.0;
        let (x0, x1) = self.span(a.x.min(b.x) - pad, a.x.max(b.x) + pad, self.width);
        let (y0, y1) = self.span(a.y.min(b.y) - pad, a.y.max(b.y) + pad, self.height);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len_sq = dx * dx + dy * dy;
        for row in y0..y1 {
            let py = row as f64 + 0.5;
            for col in x0..x1 {
                let px = col as f64 + 0.5;
                let t =
                    if len_sq > 1e-12 { (((px - a.x) * dx + (py - a.y) * dy) / len_sq).clamp(0.0, 1.0) } else { 0.0 };
                let (cx, cy) = (a.x + t * dx, a.y + t * dy);
                let radius = a.radius + t * (b.radius - a.radius);
                let (ox, oy) = (px - cx, py - cy);
                let dist_sq = ox * ox + oy * oy;
                if radius <= 0.0 || dist_sq >= radius * radius {
                    continue;
                }
                // The surface bulges towards the camera by sqrt(r² − d²): a cylinder's cross-section.
                let bulge = (radius * radius - dist_sq).sqrt();
                let centre_depth = a.depth + t * (b.depth - a.depth);
                let world_radius = a.world_radius + t * (b.world_radius - a.world_radius);
                let depth = centre_depth - bulge / radius * world_radius;
                let normal = [(ox / radius) as f32, (oy / radius) as f32, -(bulge / radius) as f32];
                self.write(col, row, depth as f32, shade(material, normal));
            }
        }
    }

    /// A flat triangle, its depth interpolated across the screen, shaded with the face normal
    /// `normal` (view coordinates; either side, it is turned towards the camera).
    pub fn triangle(&mut self, [a, b, c]: [Projected; 3], normal: [f32; 3], material: &Material) {
        let area = edge(a, b, c.x, c.y);
        if area.abs() < 1e-9 {
            return;
        }
        let (x0, x1) = self.span(a.x.min(b.x).min(c.x), a.x.max(b.x).max(c.x), self.width);
        let (y0, y1) = self.span(a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y), self.height);
        let facing = if normal[2] > 0.0 { normal.map(|v| -v) } else { normal };
        let colour = shade(material, facing);
        for row in y0..y1 {
            let py = row as f64 + 0.5;
            for col in x0..x1 {
                let px = col as f64 + 0.5;
                // Barycentric weights: each the signed area opposite its vertex.
                let (wa, wb) = (edge(b, c, px, py) / area, edge(c, a, px, py) / area);
                let wc = 1.0 - wa - wb;
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                let depth = wa * a.depth + wb * b.depth + wc * c.depth;
                self.write(col, row, depth as f32, colour);
            }
        }
    }

    /// A sphere is a capsule of zero length.
    pub fn sphere(&mut self, centre: Projected, material: &Material) {
        self.capsule(centre, centre, material);
    }

    fn span(&self, lo: f64, hi: f64, limit: usize) -> (usize, usize) {
        let lo = lo.floor().max(0.0).min(limit as f64) as usize;
        let hi = hi.ceil().max(0.0).min(limit as f64) as usize;
        (lo, hi)
    }

    fn write(&mut self, col: usize, row: usize, depth: f32, colour: [u8; 3]) {
        let i = row * self.width + col;
        if depth < self.depth[i] {
            self.depth[i] = depth;
            self.rgb[3 * i..3 * i + 3].copy_from_slice(&colour);
        }
    }
}

/// Twice the signed area of the triangle `(a, b, p)`.
fn edge(a: Projected, b: Projected, px: f64, py: f64) -> f64 {
    (b.x - a.x) * (py - a.y) - (b.y - a.y) * (px - a.x)
}

/// Lambert + ambient: `albedo · (ambient + light_colour · max(0, n·l))`.
fn shade(m: &Material, n: [f32; 3]) -> [u8; 3] {
    // Both point away from the surface: the normal towards the camera (−z), the light towards it.
    let lambert = (n[0] * m.light[0] + n[1] * m.light[1] + n[2] * m.light[2]).max(0.0);
    std::array::from_fn(|c| (255.0 * m.albedo[c] * (m.ambient + m.light_colour[c] * lambert)).clamp(0.0, 255.0) as u8)
}
