//! Keypoints on a furniture mesh that carries none, from its geometry alone. A mesh whose geometry
//! does not fit the procedure is refused with the reason, never labelled by a guess.
//!
//! Shared by the categories: the floor band (lowest 4 % of the height) holds the leg ends; in each
//! quadrant of the floor plan (front = +z, left = +x) a leg end is the centroid of the floor
//! vertices within 6 % of the footprint of that quadrant's outermost floor vertex. Then per category:
//! - **table**: the top corners are the outermost vertices, per quadrant, of the top band (highest
//!   6 %; a round top gives its points at 45°).
//! - **chair**: the back is the side where the highest 15 % of the vertices lie (the mesh is turned
//!   so that it is at −z); the seat is the height with the most horizontal surface between 15 %
//!   and 75 % of the height (2 % bins, area-weighted); its corners are the outermost vertices per
//!   quadrant within 5 % of that height; the back's top corners are the left- and rightmost vertices
//!   of the highest 6 %.
//! - **bed**: the chair's procedure, the headboard for the back and the mattress for the seat
//!   (`frame_*` corners, `headboard_top_*`).
//! - **sofa**: the chair's, and per side an arm (`sofa` below); a sofa without arms is refused.
//!
//! Checks, each refusing the mesh: every quadrant has its vertices; the legs stand apart, at the
//! floor and at 45 % and 60 % of the way up to the seat (a pedestal or a swivel column is not
//! four legs); a table is not flat and its top spans the object; chair seats hold enough
//! horizontal surface and lie in front of the back; and, for every category, the placed keypoints are a
//! shape of the category's basis: after the least-squares fit of `Y = Σ alpha_k B_k + t` the
//! residual is at most `MAX_BASIS_RESIDUAL` of the diagonal.

use std::collections::HashMap;

use nalgebra::{Matrix3xX, Vector3};

use super::FurnitureMesh;
use crate::skeleton::Skeleton;

/// Largest residual RMSE of the basis fit, as a fraction of the keypoints' diagonal.
pub const MAX_BASIS_RESIDUAL: f64 = 0.1;

/// Placed keypoints (3×N in the skeleton's order, the mesh frame) and the basis fit's residual.
#[derive(Debug, Clone)]
pub struct Placement {
    pub keypoints: Matrix3xX<f64>,
    /// RMSE of the basis fit over the diagonal.
    pub basis_residual: f64,
}

/// Why a mesh's keypoints could not be placed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlacementError {
    #[error("no keypoint placement procedure for {0:?} (table, chair, sofa, bed)")]
    NoProcedure(String),
    #[error("the procedure places no {0:?}")]
    Unplaced(String),
    /// The mesh lacks what the category's procedure looks for (legs, a top, a back rest, arms).
    #[error("{0}")]
    Shape(String),
    #[error(
        "the placed keypoints are no {category} of the basis: fit residual {residual:.3} of the diagonal (at most {MAX_BASIS_RESIDUAL})"
    )]
    OffBasis { category: String, residual: f64 },
}

/// Places `skeleton`'s keypoints on `mesh` (which may be turned to face +z), or says why not.
pub fn place(skeleton: &Skeleton, mesh: &mut FurnitureMesh) -> Result<Placement, PlacementError> {
    let named = match skeleton.category.as_str() {
        "table" => table(mesh)?,
        "chair" => chair(mesh)?,
        "sofa" => sofa(mesh)?,
        "bed" => bed(mesh)?,
        other => return Err(PlacementError::NoProcedure(other.to_string())),
    };
    let mut keypoints = Matrix3xX::zeros(skeleton.num_keypoints());
    for (i, name) in skeleton.keypoint_names.iter().enumerate() {
        let p = named.get(name.as_str()).ok_or_else(|| PlacementError::Unplaced(name.clone()))?;
        keypoints.set_column(i, p);
    }
    let basis_residual = skeleton.fit_shape(&keypoints).residual / Skeleton::diagonal(&keypoints);
    if basis_residual.is_nan() || basis_residual > MAX_BASIS_RESIDUAL {
        return Err(PlacementError::OffBasis { category: skeleton.category.clone(), residual: basis_residual });
    }
    Ok(Placement { keypoints, basis_residual })
}

/// The four quadrants of the floor plan: (x sign, z sign, "front"/"back", "left"/"right").
const QUADRANTS: [(f64, f64, &str, &str); 4] = [
    (1.0, 1.0, "front", "left"),
    (-1.0, 1.0, "front", "right"),
    (1.0, -1.0, "back", "left"),
    (-1.0, -1.0, "back", "right"),
];

fn table(mesh: &FurnitureMesh) -> Result<HashMap<String, Vector3<f64>>, PlacementError> {
    let [w, h, d] = mesh.size();
    if h < 0.15 * w.max(d) {
        return Err(PlacementError::Shape(format!("flat ({h:.3} high, {w:.3} × {d:.3}): no legs")));
    }
    let top = band(mesh, h * 0.94, h);
    let feet = leg_ends(mesh)?;
    legs_reach_up(mesh, &feet, 0.5 * h)?;
    let mut named = HashMap::new();
    for (&(sx, sz, fb, lr), foot) in QUADRANTS.iter().zip(&feet) {
        let corner =
            outermost(&top, sx, sz).ok_or_else(|| PlacementError::Shape(format!("no table top at the {fb} {lr}")))?;
        named.insert(format!("top_{fb}_{lr}"), corner);
        named.insert(format!("leg_{fb}_{lr}"), *foot);
    }
    let span = |axis: usize| extent(QUADRANTS.iter().map(|(_, _, fb, lr)| named[&format!("top_{fb}_{lr}")][axis]));
    if span(0) < 0.6 * w || span(2) < 0.6 * d {
        return Err(PlacementError::Shape(format!(
            "the top does not span the table ({:.2} × {:.2} of {w:.2} × {d:.2})",
            span(0),
            span(2)
        )));
    }
    Ok(named)
}

fn chair(mesh: &mut FurnitureMesh) -> Result<HashMap<String, Vector3<f64>>, PlacementError> {
    seat_and_back(mesh, "seat", ["top_left", "top_right"])
}

fn bed(mesh: &mut FurnitureMesh) -> Result<HashMap<String, Vector3<f64>>, PlacementError> {
    seat_and_back(mesh, "frame", ["headboard_top_left", "headboard_top_right"])
}

/// A chair's placement, then per side the arm: the vertices in the outer 15 % of the width,
/// above the seat and in front of the back; its top is their highest, its front and back ends
/// the front- and backmost of them within 5 % of the height below that top.
fn sofa(mesh: &mut FurnitureMesh) -> Result<HashMap<String, Vector3<f64>>, PlacementError> {
    let mut named = seat_and_back(mesh, "seat", ["top_left", "top_right"])?;
    let [w, h, d] = mesh.size();
    let seat_y = named["seat_front_left"].y;
    let back_z = named["top_left"].z.max(named["top_right"].z) + 0.1 * d;
    for (sx, lr) in [(1.0, "left"), (-1.0, "right")] {
        let arm: Vec<Vector3<f64>> = mesh
            .vertices
            .column_iter()
            .filter(|c| sx * c.x > 0.35 * w && c.y > seat_y + 0.05 * h && c.z > back_z)
            .map(|c| c.into_owned())
            .collect();
        let arm_y = arm.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        if arm.is_empty() || arm_y < seat_y + 0.1 * h {
            return Err(PlacementError::Shape(format!("no {lr} arm above the seat")));
        }
        let upper: Vec<&Vector3<f64>> = arm.iter().filter(|p| p.y >= arm_y - 0.05 * h).collect();
        let front =
            upper.iter().max_by(|a, b| a.z.total_cmp(&b.z)).ok_or_else(|| PlacementError::Shape("no arm".into()))?;
        let back_end = upper.iter().map(|p| p.z).fold(f64::MAX, f64::min);
        named.insert(format!("arm_front_{lr}"), Vector3::new(front.x, arm_y, front.z));
        named.insert(format!("arm_back_{lr}"), Vector3::new(front.x, arm_y, back_end));
    }
    Ok(named)
}

/// Legs, a seat (or a bed's frame) named `{seat}_{front|back}_{left|right}` and the back's (or
/// headboard's) top corners `tops` (left, right): the chair procedure of the module docs.
fn seat_and_back(
    mesh: &mut FurnitureMesh,
    seat: &str,
    tops: [&str; 2],
) -> Result<HashMap<String, Vector3<f64>>, PlacementError> {
    let [w, h, d] = mesh.size();
    let high = band(mesh, h * 0.85, h);
    let back_z = high.iter().map(|p| p.z).sum::<f64>() / high.len().max(1) as f64;
    if back_z.abs() < 0.1 * d {
        return Err(PlacementError::Shape(format!(
            "no back rest: the highest vertices are centred (z {back_z:.3} of depth {d:.3})"
        )));
    }
    if back_z > 0.0 {
        mesh.turn_around();
    }
    let feet = leg_ends(mesh)?;
    let seat_y = seat_height(mesh, w * d)?;
    legs_reach_up(mesh, &feet, seat_y)?;
    let seat_band = band(mesh, seat_y - 0.05 * h, seat_y + 0.05 * h);
    let mut named = HashMap::new();
    for (&(sx, sz, fb, lr), foot) in QUADRANTS.iter().zip(&feet) {
        let mut corner = outermost(&seat_band, sx, sz)
            .ok_or_else(|| PlacementError::Shape(format!("no {seat} at the {fb} {lr}")))?;
        corner.y = seat_y;
        named.insert(format!("{seat}_{fb}_{lr}"), corner);
        named.insert(format!("leg_{fb}_{lr}"), *foot);
    }
    let top = band(mesh, h * 0.94, h);
    let by_x = |sign: f64| top.iter().copied().max_by(|a, b| (sign * a.x).total_cmp(&(sign * b.x)));
    let (left, right) = (
        by_x(1.0).ok_or_else(|| PlacementError::Shape("no back top".into()))?,
        by_x(-1.0).ok_or_else(|| PlacementError::Shape("no back top".into()))?,
    );
    if left.x - right.x < 0.2 * w {
        return Err(PlacementError::Shape(format!(
            "the back's top is narrow ({:.3} of width {w:.3})",
            left.x - right.x
        )));
    }
    let seat_front = (named[&format!("{seat}_front_left")].z + named[&format!("{seat}_front_right")].z) / 2.0;
    if left.z.max(right.z) >= seat_front {
        return Err(PlacementError::Shape(format!("the back's top is not behind the {seat}'s front")));
    }
    named.insert(tops[0].into(), left);
    named.insert(tops[1].into(), right);
    Ok(named)
}

/// Leg ends in `QUADRANTS` order: per quadrant, the centroid of the floor vertices near the
/// outermost one; refused when a quadrant has none or the legs do not stand apart.
fn leg_ends(mesh: &FurnitureMesh) -> Result<Vec<Vector3<f64>>, PlacementError> {
    let [w, h, d] = mesh.size();
    let floor = band(mesh, 0.0, 0.04 * h);
    let radius = 0.06 * w.max(d);
    let mut feet = Vec::new();
    for &(sx, sz, fb, lr) in &QUADRANTS {
        let outer =
            outermost(&floor, sx, sz).ok_or_else(|| PlacementError::Shape(format!("no leg at the {fb} {lr}")))?;
        let near: Vec<&Vector3<f64>> =
            floor.iter().filter(|p| (p.x - outer.x).hypot(p.z - outer.z) <= radius && in_quadrant(p, sx, sz)).collect();
        feet.push(near.iter().copied().sum::<Vector3<f64>>() / near.len() as f64);
    }
    // Left-right and front-back distances between neighbouring legs.
    let apart_x = (feet[0].x - feet[1].x).min(feet[2].x - feet[3].x);
    let apart_z = (feet[0].z - feet[2].z).min(feet[1].z - feet[3].z);
    if apart_x < 0.3 * w || apart_z < 0.3 * d {
        return Err(PlacementError::Shape(format!(
            "the legs do not stand apart ({apart_x:.3} of width {w:.3}, {apart_z:.3} of depth {d:.3}): not four legs"
        )));
    }
    Ok(feet)
}

/// Refuses a pedestal or a swivel column (`height`: a seat's height, half a table's): the mesh's
/// cross-section at 45 % of `height` must spread over half the distance between the leg ends, in
/// both directions, and at 60 % over 0.4 of it (a pedestal whose feet flare up past mid-height: a kids' swivel desk chair spans 0.06
/// there, a pedestal table on four feet 0.27, every four-legged piece of the Debian catalogues
/// ≥ 0.48).
fn legs_reach_up(mesh: &FurnitureMesh, feet: &[Vector3<f64>], height: f64) -> Result<(), PlacementError> {
    for (level, least) in [(0.45, 0.5), (0.6, 0.4)] {
        let section = cross_section(mesh, level * height);
        for (axis, name) in [(0, "left-right"), (2, "front-back")] {
            let (spread, apart) = (extent(section.iter().map(|p| p[axis])), extent(feet.iter().map(|p| p[axis])));
            if section.is_empty() || spread < least * apart {
                return Err(PlacementError::Shape(format!(
                    "a pedestal, not legs: {spread:.3} {name} at height {:.3} against {apart:.3} between the leg ends",
                    level * height
                )));
            }
        }
    }
    Ok(())
}

/// The seat's height: the 2 % height bin between 15 % and 75 % of the height with the most
/// horizontal area (the area-weighted mean height in it), refused below 15 % of `footprint`.
fn seat_height(mesh: &FurnitureMesh, footprint: f64) -> Result<f64, PlacementError> {
    let h = mesh.size()[1];
    let (lo, bin) = (0.15 * h, 0.02 * h);
    let bins = 30;
    let mut area = vec![0.0; bins];
    let mut moment = vec![0.0; bins];
    for t in 0..mesh.triangles.len() {
        let n = mesh.face_normal(t);
        let a = n.norm() / 2.0;
        if a <= 0.0 || (n.y / n.norm()).abs() < 0.8 {
            continue;
        }
        let y = mesh.triangles[t].iter().map(|&i| mesh.vertices[(1, i as usize)]).sum::<f64>() / 3.0;
        let b = ((y - lo) / bin).floor();
        if b >= 0.0 && (b as usize) < bins {
            area[b as usize] += a;
            moment[b as usize] += a * y;
        }
    }
    let best = (0..bins).max_by(|&a, &b| area[a].total_cmp(&area[b])).unwrap_or(0);
    // Meshes often hold the seat's top and bottom faces both: upward and downward count alike
    // (|n_y|), and the seat's thickness stays inside one or two bins.
    if area[best] < 0.15 * footprint {
        return Err(PlacementError::Shape(format!(
            "no seat: at most {:.3} of horizontal surface at one height (footprint {footprint:.3})",
            area[best]
        )));
    }
    Ok(moment[best] / area[best])
}

/// Where the triangles' edges cross the height `y` (a leg may have no vertex there).
fn cross_section(mesh: &FurnitureMesh, y: f64) -> Vec<Vector3<f64>> {
    let mut points = Vec::new();
    for tri in &mesh.triangles {
        let v = tri.map(|i| mesh.vertices.column(i as usize).into_owned());
        for (a, b) in [(v[0], v[1]), (v[1], v[2]), (v[2], v[0])] {
            if (a.y - y) * (b.y - y) < 0.0 {
                points.push(a + (b - a) * ((y - a.y) / (b.y - a.y)));
            }
        }
    }
    points
}

/// Largest minus smallest of `values` (−∞ for none).
fn extent(values: impl Iterator<Item = f64> + Clone) -> f64 {
    values.clone().fold(f64::MIN, f64::max) - values.fold(f64::MAX, f64::min)
}

/// Vertices with height in `[lo, hi]`.
fn band(mesh: &FurnitureMesh, lo: f64, hi: f64) -> Vec<Vector3<f64>> {
    mesh.vertices.column_iter().filter(|c| c.y >= lo && c.y <= hi).map(|c| c.into_owned()).collect()
}

fn in_quadrant(p: &Vector3<f64>, sx: f64, sz: f64) -> bool {
    sx * p.x > 0.0 && sz * p.z > 0.0
}

/// The point of the quadrant `(sx, sz)` farthest along the diagonal `(sx, 0, sz)`.
fn outermost(points: &[Vector3<f64>], sx: f64, sz: f64) -> Option<Vector3<f64>> {
    points
        .iter()
        .filter(|p| in_quadrant(p, sx, sz))
        .max_by(|a, b| (sx * a.x + sz * a.z).total_cmp(&(sx * b.x + sz * b.z)))
        .copied()
}
