//! Real furniture meshes for the renderer: OBJ files (read with `tobj`), keypoints placed on them
//! by a checked procedure per category (`placement.rs`), gathered in a library directory with a
//! train/test split by mesh (`library.rs`). `sweethome3d.rs` imports the CC-BY/CC0 catalogues of
//! Debian's `sweethome3d-furniture` into such a library; `keypointnet.rs` adds ShapeNet chairs
//! with KeypointNet's human-annotated keypoints (and measures the placement against them).
//!
//! Frame of a placed mesh (the skeletons' object frame, see `model/assets/3dinn_base_shapes.json`):
//! y up with the floor at 0, x and z centred on the bounding box, front towards +z, the object's
//! left towards +x. The renderer scales and moves it onto each sample's skeleton (`render`).

pub mod keypointnet;
pub mod library;
pub mod placement;
pub mod sweethome3d;

use std::path::Path;

use nalgebra::{Matrix3, Matrix3xX, Vector3};

use crate::error::{ModelError, Result};

pub use library::{LibraryMesh, MeshLibrary, MeshSplit};

/// A triangle mesh with one diffuse colour per OBJ material.
#[derive(Debug, Clone)]
pub struct FurnitureMesh {
    /// Vertices (3×V) in the frame above.
    pub vertices: Matrix3xX<f64>,
    pub triangles: Vec<[u32; 3]>,
    /// Per triangle, its index into `albedo`.
    pub triangle_material: Vec<u16>,
    /// The materials' diffuse colours (MTL `Kd`; mid grey where a material has none).
    pub albedo: Vec<[f32; 3]>,
}

const GREY: [f32; 3] = [0.6, 0.6, 0.6];

impl FurnitureMesh {
    /// Reads an OBJ file (and its MTL when present), applies `rotation` (row-major 3×3, the
    /// Sweet Home 3D catalogue's `modelRotation`) and moves it onto the floor, centred in x, z.
    pub fn load_obj(path: &Path, rotation: Option<[f64; 9]>) -> Result<FurnitureMesh> {
        Ok(Self::load_obj_with_shift(path, rotation)?.0)
    }

    /// `load_obj`, and the shift it applied after the rotation (to move points given in the
    /// OBJ's frame, such as annotated keypoints, with the mesh).
    pub fn load_obj_with_shift(path: &Path, rotation: Option<[f64; 9]>) -> Result<(FurnitureMesh, Vector3<f64>)> {
        let bad = |reason: String| ModelError::Mesh { path: path.to_path_buf(), reason };
        let options =
            tobj::LoadOptions { triangulate: true, ignore_points: true, ignore_lines: true, ..Default::default() };
        let (models, materials) = tobj::load_obj(path, &options).map_err(|e| bad(e.to_string()))?;
        // A missing or broken MTL file leaves the mesh grey; the geometry is what matters.
        let materials = materials.unwrap_or_default();
        let mut albedo: Vec<[f32; 3]> = materials.iter().map(|m| m.diffuse.unwrap_or(GREY)).collect();
        albedo.push(GREY);
        let default_material = (albedo.len() - 1) as u16;
        let mut points = Vec::new();
        let mut triangles = Vec::new();
        let mut triangle_material = Vec::new();
        for model in &models {
            let m = &model.mesh;
            let base = (points.len() / 3) as u32;
            points.extend(m.positions.iter().map(|&v| v as f64));
            let material = m.material_id.filter(|&i| i < materials.len()).map_or(default_material, |i| i as u16);
            for t in m.indices.chunks_exact(3) {
                triangles.push([base + t[0], base + t[1], base + t[2]]);
                triangle_material.push(material);
            }
        }
        if triangles.is_empty() {
            return Err(bad("no faces".into()));
        }
        if points.iter().any(|v| !v.is_finite()) {
            return Err(bad("a vertex is not finite".into()));
        }
        let mut vertices = Matrix3xX::from_column_slice(&points);
        if let Some(r) = rotation {
            vertices = Matrix3::from_row_slice(&r) * vertices;
        }
        let mut mesh = FurnitureMesh { vertices, triangles, triangle_material, albedo };
        let shift = mesh.centre_on_floor();
        if mesh.size().iter().any(|&s| s <= 0.0) {
            return Err(bad("flat or empty bounding box".into()));
        }
        Ok((mesh, shift))
    }

    /// Bounding-box extents `[x, y, z]`.
    pub fn size(&self) -> [f64; 3] {
        std::array::from_fn(|r| self.vertices.row(r).max() - self.vertices.row(r).min())
    }

    /// Moves the lowest vertex to y = 0 and the box's centre to x = z = 0; returns the shift.
    fn centre_on_floor(&mut self) -> Vector3<f64> {
        let v = &self.vertices;
        let shift = Vector3::new(
            -(v.row(0).max() + v.row(0).min()) / 2.0,
            -v.row(1).min(),
            -(v.row(2).max() + v.row(2).min()) / 2.0,
        );
        for mut c in self.vertices.column_iter_mut() {
            c += shift;
        }
        shift
    }

    /// Turns the mesh half a turn about the vertical (front becomes back, left becomes right).
    pub fn turn_around(&mut self) {
        for mut c in self.vertices.column_iter_mut() {
            c.x = -c.x;
            c.z = -c.z;
        }
    }

    /// Swaps x and z by a quarter turn about the vertical (x ← z, z ← −x).
    pub fn quarter_turn(&mut self) {
        for mut c in self.vertices.column_iter_mut() {
            let (x, z) = (c.x, c.z);
            c.x = z;
            c.z = -x;
        }
    }

    /// The unnormalised normal `(b − a) × (c − a)` of triangle `t` (zero for a degenerate one).
    pub fn face_normal(&self, t: usize) -> Vector3<f64> {
        let [a, b, c] = self.triangles[t].map(|i| self.vertices.column(i as usize).into_owned());
        (b - a).cross(&(c - a))
    }
}
