//! Writes a file through a temporary sibling and a rename, so a failed write leaves no half file.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Calls `fill` with a buffered writer on `path`'s temporary sibling, then renames it over `path`.
/// On any error (creating the temporary file, `fill`, flushing, syncing or renaming) the temporary
/// file is removed and `path` is left as it was; the error ([`Error::Io`] naming `path`) says so.
pub fn write_atomic(path: &Path, fill: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>) -> Result<()> {
    let tmp = temporary_sibling(path);
    let result = (|| {
        let file = File::create(&tmp)?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        fill(&mut w)?;
        w.flush()?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        let kept =
            if path.exists() { "nothing was written; what was there is unchanged" } else { "nothing was written" };
        Error::io(path, std::io::Error::new(e.kind(), format!("{e} ({kept})")))
    })
}

/// Checks, before any work, that [`write_atomic`] can write `path`: its folder takes a file (the
/// temporary sibling is created and removed again) and `path` is not a folder. The error names
/// `path` and says that nothing was written.
pub fn check_writable(path: &Path) -> Result<()> {
    let tmp = temporary_sibling(path);
    if let Err(e) = File::create(&tmp) {
        return Err(Error::io(
            path,
            std::io::Error::new(e.kind(), format!("cannot be written: {e} (nothing was written)")),
        ));
    }
    let _ = std::fs::remove_file(&tmp);
    if path.is_dir() {
        return Err(Error::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::IsADirectory,
                "is a folder, not a file (nothing was written; what was there is unchanged)",
            ),
        ));
    }
    Ok(())
}

/// Encodes `img` as PNG and writes it with [`write_atomic`].
pub fn save_png_atomic(path: &Path, img: &image::DynamicImage) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| Error::parse(path, format!("cannot encode PNG: {e}")))?;
    write_atomic(path, |w| w.write_all(&bytes))
}

fn temporary_sibling(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        let err = write_atomic(&path, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("boom"))
        });
        let err = err.unwrap_err().to_string();
        assert!(
            err.contains("out.bin")
                && err.contains("boom")
                && err.contains("nothing was written")
                && !err.contains("unchanged"),
            "{err}"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_atomic(&path, |w| w.write_all(b"ok")).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"ok");
        // A failure over an existing file leaves it as it was, and says so.
        let err = write_atomic(&path, |w| {
            w.write_all(&[7u8; 3 << 20])?;
            Err(std::io::Error::new(std::io::ErrorKind::StorageFull, "no space left"))
        })
        .unwrap_err();
        assert!(matches!(&err, Error::Io { source, .. } if source.kind() == std::io::ErrorKind::StorageFull));
        assert!(err.to_string().contains("nothing was written; what was there is unchanged"), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), b"ok");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "the temporary file is gone");
    }

    #[test]
    fn a_directory_in_the_way_is_left_alone() {
        // Renaming a file over a non-empty directory fails after the data is written.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.ply");
        std::fs::create_dir(&path).unwrap();
        std::fs::write(path.join("keep"), b"x").unwrap();
        let err = write_atomic(&path, |w| w.write_all(b"data")).unwrap_err().to_string();
        assert!(err.contains("out.ply") && err.contains("nothing was written; what was there is unchanged"), "{err}");
        assert_eq!(std::fs::read(path.join("keep")).unwrap(), b"x");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "the temporary file is gone");
    }

    #[test]
    fn check_writable_finds_what_write_atomic_would_fail_on() {
        let dir = tempfile::tempdir().unwrap();
        check_writable(&dir.path().join("new.ply")).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "the probe is removed");
        let file = dir.path().join("file");
        std::fs::write(&file, b"x").unwrap();
        let e = check_writable(&file.join("x.ply")).unwrap_err().to_string();
        assert!(e.contains("file/x.ply") && e.contains("nothing was written"), "{e}");
        let e = check_writable(dir.path()).unwrap_err().to_string();
        assert!(e.contains("is a folder") && e.contains("unchanged"), "{e}");
        assert_eq!(std::fs::read(&file).unwrap(), b"x");
    }

    #[test]
    fn unwritable_folder_names_path() {
        let err = write_atomic(Path::new("/nonexistent-dir/x.ply"), |w| w.write_all(b"x")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent-dir/x.ply"), "{err}");
    }
}
