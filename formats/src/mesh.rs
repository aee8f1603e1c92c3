//! The vertices of a collision mesh — binary or ASCII STL (read with `stl_io`) or Wavefront OBJ (its
//! `v` lines) — and where a URDF's `<mesh filename>` points: `package://<package>/<path>`, `file://`, or
//! a path relative to the URDF.

use nalgebra::Point3;
use std::path::{Path, PathBuf};

/// The file a URDF mesh `filename` names, from the URDF's folder `base_dir`: `file://` paths as given;
/// `package://<package>/<rest>` found as `<root>/<package>/<rest>` or `<root>/<rest>` for each root of
/// `ROS_PACKAGE_PATH`, then the URDF's folder and its parents (a package's `urdf/` beside its
/// `meshes/`); other names relative to `base_dir`.
pub fn resolve_mesh(filename: &str, base_dir: &Path) -> Result<PathBuf, String> {
    if let Some(path) = filename.strip_prefix("file://") {
        return Ok(PathBuf::from(path));
    }
    let Some(rest) = filename.strip_prefix("package://") else {
        return Ok(base_dir.join(filename));
    };
    let (package, inner) = rest.split_once('/').unwrap_or((rest, ""));
    let mut roots: Vec<PathBuf> = std::env::var_os("ROS_PACKAGE_PATH")
        .map(|v| std::env::split_paths(&v).collect())
        .unwrap_or_default();
    roots.extend(base_dir.ancestors().take(3).map(Path::to_path_buf));
    roots
        .iter()
        .flat_map(|root| [root.join(package).join(inner), root.join(inner)])
        .find(|p| p.is_file())
        .ok_or_else(|| {
            format!(
                "{filename}: no {inner} of package {package} under ROS_PACKAGE_PATH or beside the URDF \
                 ({})",
                base_dir.display()
            )
        })
}

/// The vertices of the mesh at `path` (`.stl` or `.obj`, by extension, any case), in its units.
pub fn mesh_vertices(path: &Path) -> Result<Vec<Point3<f64>>, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let read = || std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()));
    match ext.as_str() {
        "stl" => {
            let bytes = read()?;
            let mesh = stl_io::read_stl(&mut std::io::Cursor::new(bytes))
                .map_err(|e| format!("{}: not STL: {e}", path.display()))?;
            Ok(mesh
                .vertices
                .iter()
                .map(|v| Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])))
                .collect())
        }
        // OBJ's geometric vertices are its `v x y z [w]` lines; faces, normals and textures do not
        // change a hull.
        "obj" => {
            let text = String::from_utf8(read()?)
                .map_err(|_| format!("{}: OBJ is not UTF-8 text", path.display()))?;
            text.lines()
                .enumerate()
                .filter_map(|(k, l)| l.strip_prefix("v ").map(|rest| (k, rest)))
                .map(|(k, rest)| {
                    let v: Vec<f64> = rest
                        .split_whitespace()
                        .take(3)
                        .map(str::parse)
                        .collect::<Result<_, _>>()
                        .map_err(|e| format!("{} line {}: {e}", path.display(), k + 1))?;
                    match v.as_slice() {
                        [x, y, z] => Ok(Point3::new(*x, *y, *z)),
                        _ => Err(format!(
                            "{} line {}: a vertex needs x y z",
                            path.display(),
                            k + 1
                        )),
                    }
                })
                .collect()
        }
        other => Err(format!(
            "{}: a .{other} mesh is not read (STL or OBJ; convert COLLADA with e.g. meshlab)",
            path.display()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn package_paths_resolve_beside_the_urdf_and_unknown_formats_are_named() {
        let dir = tempfile::tempdir().expect("tempdir");
        let pkg = dir.path().join("ex1_description");
        std::fs::create_dir_all(pkg.join("urdf")).expect("dirs");
        std::fs::create_dir_all(pkg.join("meshes")).expect("dirs");
        std::fs::write(
            pkg.join("meshes/boom.obj"),
            "# boom\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n",
        )
        .expect("write");
        let found = resolve_mesh(
            "package://ex1_description/meshes/boom.obj",
            &pkg.join("urdf"),
        )
        .expect("beside the urdf");
        assert_eq!(found, pkg.join("meshes/boom.obj"));
        let v = mesh_vertices(&found).expect("obj");
        assert_eq!(v.len(), 4);
        assert_eq!(v[3], Point3::new(0.0, 0.0, 1.0));
        assert!(resolve_mesh("package://other/meshes/x.stl", &pkg.join("urdf")).is_err());
        let dae = pkg.join("meshes/arm.dae");
        std::fs::write(&dae, "<COLLADA/>").expect("write");
        assert!(mesh_vertices(&dae).is_err_and(|e| e.contains(".dae")));
    }
}
