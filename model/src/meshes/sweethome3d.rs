//! Imports furniture from Sweet Home 3D catalogues (Debian's `sweethome3d-furniture`: each `.sh3f`
//! a zip of OBJ/MTL models and a `PluginFurnitureCatalog.properties`; `scripts/fetch-sweethome3d`
//! unpacks them) into a mesh library. Pieces are chosen for a category by their English name,
//! their keypoints placed by `placement::place`; what the placement refuses is listed with why.
//! The catalogues are CC-BY 3.0 (Kator Legaz, Blendswap CC-BY, Scopia) or CC0 (Blendswap CC-0):
//! every library entry keeps its catalogue's licence line and the creator for attribution.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::FurnitureMesh;
use super::library::{LibraryMesh, MeshLibrary, MeshSplit, RefusedMesh, copy_obj};
use super::placement::place;
use crate::error::{ModelError, Result, io_error};
use crate::skeleton::Skeleton;

const CATALOGUE_FILE: &str = "PluginFurnitureCatalog.properties";
const SOURCE: &str = "Sweet Home 3D furniture catalogues (Debian sweethome3d-furniture), CC-BY 3.0 / CC0 per catalogue";

/// One piece of furniture of a catalogue.
#[derive(Debug, Clone, Default)]
pub struct CataloguePiece {
    pub id: String,
    pub name: String,
    /// The model's path inside the catalogue (leading `/` removed).
    pub model: String,
    pub rotation: Option<[f64; 9]>,
    pub creator: String,
}

/// A catalogue's pieces and its licence line.
#[derive(Debug, Clone)]
pub struct Catalogue {
    pub dir: PathBuf,
    pub license: String,
    pub pieces: Vec<CataloguePiece>,
}

/// Reads `dir/PluginFurnitureCatalog.properties` (Java properties: `key#N=value` per piece).
pub fn read_catalogue(dir: &Path) -> Result<Catalogue> {
    let path = dir.join(CATALOGUE_FILE);
    let bytes = std::fs::read(&path).map_err(io_error(&path))?;
    // The files are ISO-8859-1; the keys and the English names we match are ASCII.
    let text = String::from_utf8_lossy(&bytes);
    let mut license = String::new();
    let mut pieces: BTreeMap<usize, CataloguePiece> = BTreeMap::new();
    for line in text.lines().map(str::trim).filter(|l| !l.starts_with('#')) {
        let Some((key, value)) = line.split_once('=') else { continue };
        let (key, value) = (key.trim(), value.trim());
        let Some((field, index)) = key.split_once('#') else {
            if key == "license" {
                license = value.to_string();
            }
            continue;
        };
        let Ok(index) = index.parse::<usize>() else { continue };
        let piece = pieces.entry(index).or_default();
        match field {
            "id" => piece.id = value.to_string(),
            "name" => piece.name = value.to_string(),
            "model" => piece.model = value.trim_start_matches('/').to_string(),
            "creator" => piece.creator = value.to_string(),
            "modelRotation" => {
                let m: Vec<f64> = value.split_whitespace().filter_map(|v| v.parse().ok()).collect();
                piece.rotation = <[f64; 9]>::try_from(m).ok();
            }
            _ => {}
        }
    }
    let pieces = pieces.into_values().filter(|p| !p.id.is_empty() && !p.model.is_empty()).collect();
    Ok(Catalogue { dir: dir.to_path_buf(), license, pieces })
}

/// The categories `placement` has a procedure for.
pub const CATEGORIES: [&str; 4] = ["table", "chair", "sofa", "bed"];

/// The category a piece's English name says it is, if one we place keypoints for.
pub fn category_of(name: &str) -> Option<&'static str> {
    let lower = name.to_lowercase();
    let words: Vec<&str> = lower.split(|c: char| !c.is_alphanumeric()).collect();
    let has = |list: &[&str]| list.iter().any(|w| words.contains(w));
    // Named a table or a chair but not one: a cabinet, a fan, a bat, a game, a chaise longue.
    if has(&["table"]) && !has(&["bedside", "fan", "bat", "football", "tennis", "changing", "dressing"]) {
        return Some("table");
    }
    if has(&["chair", "armchair"]) && !has(&["wheelchair", "deck", "beach", "relax", "ottoman", "high"]) {
        return Some("chair");
    }
    if has(&["sofa", "couch", "settee"]) && !has(&["corner", "opened"]) {
        return Some("sofa");
    }
    if has(&["bed"]) && !has(&["bunk", "baby", "mezzanine", "hospital"]) {
        return Some("bed");
    }
    None
}

/// Every catalogue under `root` (directories holding `PluginFurnitureCatalog.properties`, at
/// most two levels down), sorted by path.
pub fn find_catalogues(root: &Path) -> Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    let mut stack = vec![(root.to_path_buf(), 0)];
    while let Some((dir, depth)) = stack.pop() {
        if dir.join(CATALOGUE_FILE).is_file() {
            found.push(dir);
            continue;
        }
        if depth < 2 {
            for entry in std::fs::read_dir(&dir).map_err(io_error(&dir))? {
                let path = entry.map_err(io_error(&dir))?.path();
                if path.is_dir() {
                    stack.push((path, depth + 1));
                }
            }
        }
    }
    found.sort();
    Ok(found)
}

/// Imports the table, chair, sofa and bed pieces of every catalogue under `root` into the library
/// at `out` (created, or added to; their OBJ and MTL files copied there), calling `progress` once
/// per piece tried.
pub fn import(root: &Path, out: &Path, mut progress: impl FnMut(&str)) -> Result<MeshLibrary> {
    let catalogues = find_catalogues(root)?;
    if catalogues.is_empty() {
        return Err(ModelError::Mesh {
            path: root.to_path_buf(),
            reason: format!("no {CATALOGUE_FILE} here (unpack the .sh3f files: scripts/fetch-sweethome3d)"),
        });
    }
    let mut library = MeshLibrary::read_or_new(out, SOURCE)?;
    let skeletons: BTreeMap<&str, Skeleton> =
        CATEGORIES.iter().map(|&c| Ok((c, Skeleton::builtin(c)?))).collect::<Result<_>>()?;
    for dir in &catalogues {
        let catalogue = read_catalogue(dir)?;
        for piece in &catalogue.pieces {
            let Some(category) = category_of(&piece.name) else { continue };
            progress(&piece.id);
            let skeleton = &skeletons[category];
            let refuse = |reason: String| RefusedMesh { id: piece.id.clone(), category: category.into(), reason };
            let source = dir.join(&piece.model);
            let mut mesh = match FurnitureMesh::load_obj(&source, piece.rotation) {
                Ok(m) => m,
                Err(e) => {
                    library.refuse(refuse(e.to_string()));
                    continue;
                }
            };
            match place(skeleton, &mut mesh) {
                Ok(placement) => {
                    let obj = copy_model(&source, dir, out)?;
                    library.insert(LibraryMesh {
                        id: piece.id.clone(),
                        category: category.into(),
                        name: piece.name.clone(),
                        obj,
                        rotation: piece.rotation,
                        keypoints: placement.keypoints.column_iter().map(|c| [c.x, c.y, c.z]).collect(),
                        basis_residual: placement.basis_residual,
                        annotated: false,
                        placement_error: None,
                        split: MeshSplit::Train,
                        license: catalogue.license.clone(),
                        creator: piece.creator.clone(),
                    });
                }
                Err(e) => library.refuse(refuse(e.to_string())),
            }
        }
    }
    library.assign_splits();
    library.write(out)?;
    Ok(library)
}

/// Copies the OBJ at `source`, the MTL and licence files beside it and the catalogue's
/// LICENSE.TXT into `out`, keeping the path below the catalogue directory `catalogue`; returns
/// the OBJ's path relative to `out`.
fn copy_model(source: &Path, catalogue: &Path, out: &Path) -> Result<PathBuf> {
    let relative = source.strip_prefix(catalogue).unwrap_or(source);
    let catalogue_name = Path::new(catalogue.file_name().unwrap_or_default());
    let relative = catalogue_name.join(relative);
    // The geometry, its materials, and the model's own licence notice (Blend Swap's).
    copy_obj(source, &out.join(relative.parent().unwrap_or(Path::new(""))), |name| name.contains("license"))?;
    let licence = catalogue.join("LICENSE.TXT");
    if licence.is_file() {
        let target = out.join(catalogue_name).join("LICENSE.TXT");
        std::fs::copy(&licence, &target).map_err(io_error(&target))?;
    }
    Ok(relative)
}

#[cfg(test)]
mod tests {
    use super::category_of;

    #[test]
    fn names_choose_the_category_by_whole_words() {
        assert_eq!(category_of("Oak table"), Some("table"));
        assert_eq!(category_of("Tablet"), None);
        assert_eq!(category_of("Bedside table"), None);
        assert_eq!(category_of("Armchair"), Some("chair"));
        assert_eq!(category_of("Wheelchair"), None);
        assert_eq!(category_of("Sofa 3 seats"), Some("sofa"));
        assert_eq!(category_of("Corner sofa"), None);
        assert_eq!(category_of("Bed"), Some("bed"));
        assert_eq!(category_of("Bunk bed"), None);
        assert_eq!(category_of("Bedroom lamp"), None);
    }
}
