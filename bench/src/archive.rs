//! Extraction of an FMU archive into a private temporary directory, removed when dropped.
//! Every entry name is checked before anything is written: absolute paths, `..` components and
//! drive prefixes are refused (zip slip).

use std::fs::File;
use std::io;
use std::path::{Component, Path, PathBuf};

use tempfile::TempDir;

use crate::error::{Error, Result};

/// An FMU unpacked into a private temporary directory (deleted on drop).
#[derive(Debug)]
pub struct ExtractedFmu {
    dir: TempDir,
}

impl ExtractedFmu {
    /// Unpacks `fmu` into a new temporary directory.
    pub fn extract(fmu: &Path) -> Result<ExtractedFmu> {
        Ok(ExtractedFmu {
            dir: extract_archive(fmu, "harpoon-bench-fmu-")?,
        })
    }

    /// The extraction directory.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

/// Unpacks the zip archive `fmu` (an FMU, an SSP) into a new temporary directory named
/// `{prefix}...`, deleted when the returned handle drops.
pub fn extract_archive(fmu: &Path, prefix: &str) -> Result<TempDir> {
    {
        if fmu.is_dir() {
            return Err(Error::NotAZip {
                path: fmu.to_path_buf(),
                detail: "this is a directory (an extracted FMU?); give the .fmu archive, or zip the directory's contents: (cd DIR && zip -r ../NAME.fmu .)".into(),
            });
        }
        let file = File::open(fmu).map_err(|source| Error::FmuUnreadable {
            path: fmu.to_path_buf(),
            source,
        })?;
        let not_zip = |e: zip::result::ZipError| Error::NotAZip {
            path: fmu.to_path_buf(),
            detail: e.to_string(),
        };
        let mut archive = zip::ZipArchive::new(file).map_err(not_zip)?;
        let mut names = Vec::with_capacity(archive.len());
        for i in 0..archive.len() {
            let entry = archive.by_index_raw(i).map_err(not_zip)?;
            let name = entry.name().to_string();
            let rel = safe_relative_path(&name).ok_or_else(|| Error::UnsafeEntry {
                path: fmu.to_path_buf(),
                entry: name.clone(),
            })?;
            names.push((rel, entry.is_dir()));
        }
        let dir = tempfile::Builder::new()
            .prefix(prefix)
            .tempdir()
            .map_err(|e| Error::Output {
                path: std::env::temp_dir(),
                detail: format!("cannot create a temporary directory to extract {} ({e}); set TMPDIR to a writable directory", fmu.display()),
            })?;
        for (i, (rel, is_dir)) in names.into_iter().enumerate() {
            let out = dir.path().join(&rel);
            if is_dir {
                std::fs::create_dir_all(&out).map_err(|e| Error::output(&out, e))?;
                continue;
            }
            if let Some(parent) = out.parent() {
                std::fs::create_dir_all(parent).map_err(|e| Error::output(parent, e))?;
            }
            let mut entry = archive.by_index(i).map_err(not_zip)?;
            let mut target = File::create(&out).map_err(|e| Error::output(&out, e))?;
            io::copy(&mut entry, &mut target).map_err(|e| Error::NotAZip {
                path: fmu.to_path_buf(),
                detail: format!("entry '{}': {e}", rel.display()),
            })?;
        }
        Ok(dir)
    }
}

/// The entry name as a relative path, or None if it is absolute, has `..`, a root or a prefix.
pub fn safe_relative_path(name: &str) -> Option<PathBuf> {
    if name.is_empty() || name.contains('\0') || name.contains('\\') {
        return None;
    }
    let path = Path::new(name);
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::Normal(part) => out.push(part),
            Component::CurDir => {}
            Component::ParentDir | Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    if out.as_os_str().is_empty() || name.as_bytes().get(1) == Some(&b':') {
        return None;
    }
    Some(out)
}
