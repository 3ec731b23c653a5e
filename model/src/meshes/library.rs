//! A mesh library: a directory with `library.json` and the OBJ/MTL files it names. Every mesh has
//! its placed keypoints, the basis fit's residual, its licence and creator, and a split: a
//! quarter of each category's meshes is kept for the test set and never rendered for training
//! (the Sweet Home 3D ones listed in `assets/heldout_meshes.txt`, else every fourth by id).
//! Loading re-runs the placement and refuses a library whose stored keypoints disagree with it
//! (one written by another version of the procedure).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use nalgebra::Matrix3xX;
use serde::{Deserialize, Serialize};

use super::FurnitureMesh;
use super::placement::place;
use crate::error::{ModelError, Result, io_error};
use crate::skeleton::Skeleton;

/// The held-out Sweet Home 3D meshes, frozen when the shipped models were trained: every fourth
/// placed mesh of each category by id at the time (see the file's header).
pub const HELD_OUT_MESHES: &str = include_str!("../../assets/heldout_meshes.txt");

pub const LIBRARY_FILE: &str = "library.json";

/// Which meshes a render uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshSplit {
    Train,
    Test,
}

impl std::str::FromStr for MeshSplit {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "train" => Ok(MeshSplit::Train),
            "test" => Ok(MeshSplit::Test),
            other => Err(ModelError::InvalidInput(format!("mesh split {other:?}: train or test"))),
        }
    }
}

/// One labelled mesh of a library.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LibraryMesh {
    pub id: String,
    pub category: String,
    pub name: String,
    /// OBJ file relative to the library directory.
    pub obj: PathBuf,
    /// Row-major 3×3 applied to the OBJ's vertices before placement (the catalogue's).
    pub rotation: Option<[f64; 9]>,
    /// Keypoints in the skeleton's order, in the placed mesh frame (`meshes` module docs).
    pub keypoints: Vec<[f64; 3]>,
    pub basis_residual: f64,
    /// Keypoints annotated by people (KeypointNet), not placed: loading keeps them as stored.
    #[serde(default)]
    pub annotated: bool,
    /// For an annotated mesh: the placement procedure's RMSE against the annotation over the
    /// diagonal (`None` where the procedure refused the mesh or none was run).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement_error: Option<f64>,
    pub split: MeshSplit,
    pub license: String,
    pub creator: String,
}

/// A mesh the import refused, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefusedMesh {
    pub id: String,
    pub category: String,
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshLibrary {
    /// Where the meshes come from, and their terms.
    pub source: String,
    pub meshes: Vec<LibraryMesh>,
    pub refused: Vec<RefusedMesh>,
}

/// A mesh ready to render: geometry in the placed frame and its keypoints (3×N).
#[derive(Debug, Clone)]
pub struct PlacedMesh {
    pub id: String,
    pub mesh: FurnitureMesh,
    pub keypoints: Matrix3xX<f64>,
}

impl MeshLibrary {
    /// The library at `dir` with `source` named among its sources (an empty one where there is
    /// none yet): importers add to what is there.
    pub fn read_or_new(dir: &Path, source: &str) -> Result<MeshLibrary> {
        let mut library = if dir.join(LIBRARY_FILE).is_file() {
            MeshLibrary::read(dir)?
        } else {
            MeshLibrary { source: String::new(), meshes: Vec::new(), refused: Vec::new() }
        };
        library.add_source(source);
        Ok(library)
    }

    /// Adds `mesh`, replacing an entry (placed or refused) of the same id.
    pub fn insert(&mut self, mesh: LibraryMesh) {
        self.forget(&mesh.id);
        self.meshes.push(mesh);
    }

    /// Records a refusal, replacing an entry of the same id.
    pub fn refuse(&mut self, refused: RefusedMesh) {
        self.forget(&refused.id);
        self.refused.push(refused);
    }

    fn forget(&mut self, id: &str) {
        self.meshes.retain(|m| m.id != id);
        self.refused.retain(|r| r.id != id);
    }

    /// Names `source` among the library's sources.
    pub fn add_source(&mut self, source: &str) {
        if !self.source.split("; ").any(|s| s == source) {
            self.source = if self.source.is_empty() { source.into() } else { format!("{}; {source}", self.source) };
        }
    }

    pub fn read(dir: &Path) -> Result<MeshLibrary> {
        let path = dir.join(LIBRARY_FILE);
        let text = match std::fs::read_to_string(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(ModelError::Mesh {
                    path,
                    reason: "no mesh library here; make one with `scripts/fetch-sweethome3d SH3D && inn3d meshes \
                             import --sweethome3d SH3D --out DIR`"
                        .into(),
                });
            }
            read => read.map_err(io_error(&path))?,
        };
        serde_json::from_str(&text).map_err(|e| ModelError::Mesh { path, reason: e.to_string() })
    }

    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(LIBRARY_FILE);
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| ModelError::Mesh { path: path.clone(), reason: e.to_string() })?;
        std::fs::write(&path, text).map_err(io_error(&path))
    }

    /// Gives every category's placed meshes their split (annotated meshes keep their data set's
    /// own). A category with meshes in [`HELD_OUT_MESHES`] holds out exactly those, so a stricter
    /// placement check that refuses a mesh moves no other mesh between training and test; any
    /// other category holds out every fourth of its meshes by id.
    pub fn assign_splits(&mut self) {
        let held_out: BTreeSet<&str> =
            HELD_OUT_MESHES.lines().map(str::trim).filter(|line| !line.is_empty() && !line.starts_with('#')).collect();
        self.meshes.sort_by(|a, b| (&a.category, &a.id).cmp(&(&b.category, &b.id)));
        let frozen: BTreeSet<String> =
            self.meshes.iter().filter(|m| held_out.contains(m.id.as_str())).map(|m| m.category.clone()).collect();
        let mut count: BTreeMap<String, usize> = Default::default();
        for m in self.meshes.iter_mut().filter(|m| !m.annotated) {
            let test = if frozen.contains(&m.category) {
                held_out.contains(m.id.as_str())
            } else {
                let i = count.entry(m.category.clone()).or_default();
                *i += 1;
                i.is_multiple_of(4)
            };
            m.split = if test { MeshSplit::Test } else { MeshSplit::Train };
        }
    }

    /// Loads the meshes of `skeleton`'s category in `split` from the library at `dir`.
    pub fn load(dir: &Path, skeleton: &Skeleton, split: MeshSplit) -> Result<Vec<PlacedMesh>> {
        let library = MeshLibrary::read(dir)?;
        let chosen: Vec<&LibraryMesh> =
            library.meshes.iter().filter(|m| m.category == skeleton.category && m.split == split).collect();
        if chosen.is_empty() {
            return Err(ModelError::Mesh {
                path: dir.join(LIBRARY_FILE),
                reason: format!("no {:?} mesh of category {} (import more meshes)", split, skeleton.category),
            });
        }
        chosen.into_iter().map(|m| m.load(dir, skeleton)).collect()
    }
}

impl LibraryMesh {
    /// Reads the OBJ; a placed mesh's keypoints are placed again and checked against the stored ones.
    pub fn load(&self, dir: &Path, skeleton: &Skeleton) -> Result<PlacedMesh> {
        let path = dir.join(&self.obj);
        let mut mesh = FurnitureMesh::load_obj(&path, self.rotation)?;
        let stored = Matrix3xX::from_iterator(self.keypoints.len(), self.keypoints.iter().flatten().copied());
        if self.annotated {
            if stored.ncols() != skeleton.num_keypoints() {
                return Err(ModelError::Mesh {
                    path,
                    reason: format!("{}: not {} keypoints", self.id, skeleton.num_keypoints()),
                });
            }
            return Ok(PlacedMesh { id: self.id.clone(), mesh, keypoints: stored });
        }
        let placement =
            place(skeleton, &mut mesh).map_err(|e| ModelError::Mesh { path: path.clone(), reason: e.to_string() })?;
        let tolerance = 1e-6 * Skeleton::diagonal(&placement.keypoints);
        if stored.shape() != placement.keypoints.shape() || (&stored - &placement.keypoints).amax() > tolerance {
            return Err(ModelError::Mesh {
                path,
                reason: format!(
                    "{}: its keypoints in {LIBRARY_FILE} differ from today's placement; import it again",
                    self.id
                ),
            });
        }
        Ok(PlacedMesh { id: self.id.clone(), mesh, keypoints: placement.keypoints })
    }
}

/// Copies the OBJ at `source` into `target_dir` with the MTL files beside it and those whose
/// lower-case name `also` accepts (a licence notice), keeping their names.
pub(super) fn copy_obj(source: &Path, target_dir: &Path, also: impl Fn(&str) -> bool) -> Result<()> {
    std::fs::create_dir_all(target_dir).map_err(io_error(target_dir))?;
    let source_dir = source.parent().unwrap_or(Path::new("."));
    for entry in std::fs::read_dir(source_dir).map_err(io_error(source_dir))? {
        let path = entry.map_err(io_error(source_dir))?.path();
        let name = path.file_name().unwrap_or_default().to_string_lossy().to_lowercase();
        if (path == source || name.ends_with(".mtl") || also(&name))
            && let Some(file) = path.file_name()
        {
            let target = target_dir.join(file);
            std::fs::copy(&path, &target).map_err(io_error(&target))?;
        }
    }
    Ok(())
}
