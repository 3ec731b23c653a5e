//! ShapeNet chairs with KeypointNet's annotated keypoints (qq456cvb/KeypointNet, MIT; the meshes
//! are ShapeNetCore.v2, non-commercial research terms, so none ships here: the user points at their
//! own copy). The annotation's ten chair points are named as in `skeleton::keypointnet` (ShapeNet
//! faces −z, turned by 180° about y into our frame); the mesh gets the same turn and the same shift
//! onto the floor. Each chair keeps KeypointNet's own split (its test chairs are test meshes), and
//! the placement procedure is run on it too: its error against the people's keypoints is the
//! measured accuracy of `placement.rs` on chairs.

use std::path::{Path, PathBuf};

use super::FurnitureMesh;
use super::library::{LibraryMesh, MeshLibrary, MeshSplit, RefusedMesh, copy_obj};
use super::placement::place;
use crate::error::{Result, io_error};
use crate::metrics::keypoint_rmse;
use crate::skeleton::{Skeleton, keypointnet};

const SOURCE: &str = "ShapeNetCore.v2 chairs (non-commercial research terms) with KeypointNet keypoints (MIT)";
/// 180° about y, row-major.
const TURN: [f64; 9] = [-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0];

/// `shapenet/<class>/<model id>/models/model_normalized.obj` of a ShapeNetCore.v2 chair.
fn obj_path(shapenet: &Path, model_id: &str) -> PathBuf {
    shapenet.join("03001627").join(model_id).join("models/model_normalized.obj")
}

/// Adds every chair of the KeypointNet `annotations` file whose ShapeNet mesh is under `shapenet`
/// to the library at `out` (created or added to; OBJ and MTL copied), returning the library and
/// how many annotated chairs had no mesh there.
pub fn import(annotations: &Path, shapenet: &Path, out: &Path) -> Result<(MeshLibrary, usize)> {
    let text = std::fs::read_to_string(annotations).map_err(io_error(annotations))?;
    let (chairs, unnamed) = keypointnet::read_chairs(&text)?;
    let splits = keypointnet::splits()?;
    let skeleton = Skeleton::builtin("chair")?;
    let mut library = MeshLibrary::read_or_new(out, SOURCE)?;
    let mut missing = 0;
    for id in unnamed.into_iter().filter(|id| obj_path(shapenet, id).is_file()) {
        library.refuse(RefusedMesh {
            id: format!("KeypointNet#{id}"),
            category: "chair".into(),
            reason: "its annotated points do not name the ten chair keypoints by geometry".into(),
        });
    }
    for chair in chairs {
        let source = obj_path(shapenet, &chair.model_id);
        if !source.is_file() {
            missing += 1;
            continue;
        }
        let (mesh, shift) = FurnitureMesh::load_obj_with_shift(&source, Some(TURN))?;
        let mut keypoints = chair.keypoints.clone();
        for mut c in keypoints.column_iter_mut() {
            c += shift;
        }
        let diagonal = Skeleton::diagonal(&keypoints);
        let mut placed_on = mesh.clone();
        let placement_error = place(&skeleton, &mut placed_on).ok().map(|p| keypoint_rmse(&p.keypoints, &keypoints));
        let relative = PathBuf::from("keypointnet").join(&chair.model_id).join("model_normalized.obj");
        copy_obj(&source, &out.join(relative.parent().unwrap_or(Path::new(""))), |_| false)?;
        let split = if splits.test.contains(&chair.model_id) { MeshSplit::Test } else { MeshSplit::Train };
        library.insert(LibraryMesh {
            id: format!("KeypointNet#{}", chair.model_id),
            category: "chair".into(),
            name: "ShapeNet chair".into(),
            obj: relative,
            rotation: Some(TURN),
            keypoints: keypoints.column_iter().map(|c| [c.x, c.y, c.z]).collect(),
            basis_residual: skeleton.fit_shape(&keypoints).residual / diagonal,
            annotated: true,
            placement_error,
            split,
            license: "ShapeNetCore.v2 terms of use (non-commercial research); keypoints: KeypointNet, MIT".into(),
            creator: "ShapeNet; KeypointNet annotators".into(),
        });
    }
    library.assign_splits();
    library.write(out)?;
    Ok((library, missing))
}
