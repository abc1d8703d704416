//! Writes files through temporary siblings and renames, so a failed write leaves no half file, and
//! files that belong together go in together ([`Staged`]).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Calls `fill` with a buffered writer on `path`'s temporary sibling, then renames it over `path`.
/// On any error (creating the temporary file, `fill`, flushing, syncing or renaming) the temporary
/// file is removed and `path` is left as it was; the error ([`Error::Io`] naming `path`) says so.
pub fn write_atomic(path: &Path, fill: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>) -> Result<()> {
    let mut staged = Staged::default();
    staged.write(path, fill)?;
    staged.commit()
}

/// Files that belong together (a Bundler file and its image list, a COLMAP model's three files),
/// each written to a temporary sibling by [`Staged::write`] and renamed over its path by
/// [`Staged::commit`] only when all of them were written: a failure while writing any of them
/// leaves every path as it was. Dropping a `Staged` without committing removes its temporary
/// files.
#[derive(Debug, Default)]
pub struct Staged {
    /// (temporary sibling, path), in the order written.
    files: Vec<(PathBuf, PathBuf)>,
}

impl Staged {
    /// Writes `path`'s content, through `fill`, to its temporary sibling (flushed and synced).
    /// On error the temporary file is removed; the error names `path` and says that nothing was
    /// written.
    pub fn write(&mut self, path: &Path, fill: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>) -> Result<()> {
        let tmp = temporary_sibling(path);
        let result = (|| {
            let file = File::create(&tmp)?;
            let mut w = BufWriter::with_capacity(1 << 20, file);
            fill(&mut w)?;
            w.flush()?;
            w.into_inner().map_err(|e| e.into_error())?.sync_all()
        })();
        match result {
            Ok(()) => {
                self.files.push((tmp, path.to_path_buf()));
                Ok(())
            }
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                Err(nothing_written(path, e))
            }
        }
    }

    /// Renames every staged file over its path. A path taken by a folder is refused before any
    /// rename, so that the files go in together or not at all; a rename that still fails (rare:
    /// the temporary file sits in the same folder) leaves the files before it replaced and says
    /// which.
    pub fn commit(mut self) -> Result<()> {
        if let Some((_, path)) = self.files.iter().find(|(_, p)| p.is_dir()) {
            let e = std::io::Error::new(std::io::ErrorKind::IsADirectory, "a folder is in the way");
            return Err(nothing_written(path, e));
        }
        let files = std::mem::take(&mut self.files);
        for (k, (tmp, path)) in files.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, path) {
                for (t, _) in &files[k..] {
                    let _ = std::fs::remove_file(t);
                }
                if k == 0 {
                    return Err(nothing_written(path, e));
                }
                let done: Vec<String> = files[..k].iter().map(|(_, p)| p.display().to_string()).collect();
                return Err(Error::io(
                    path,
                    std::io::Error::new(
                        e.kind(),
                        format!("{e} (already replaced: {}; this file is unchanged)", done.join(", ")),
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// An [`Error::Io`] on `path` that says nothing was written (and that what was there stays).
fn nothing_written(path: &Path, e: std::io::Error) -> Error {
    let kept = if path.exists() { "nothing was written; what was there is unchanged" } else { "nothing was written" };
    Error::io(path, std::io::Error::new(e.kind(), format!("{e} ({kept})")))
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
    fn staged_files_go_in_together_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.out"), dir.path().join("list.txt"));
        std::fs::write(&a, b"old a").unwrap();
        std::fs::write(&b, b"old b").unwrap();
        // The second file fails while written: neither changes, no temporary file stays.
        let mut s = Staged::default();
        s.write(&a, |w| w.write_all(b"new a")).unwrap();
        let e = s.write(&b, |_| Err(std::io::Error::other("boom"))).unwrap_err().to_string();
        assert!(e.contains("list.txt") && e.contains("unchanged"), "{e}");
        drop(s);
        assert_eq!((std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap()), (b"old a".to_vec(), b"old b".to_vec()));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
        // A folder where the second file goes: refused before the first is renamed.
        let c = dir.path().join("c.txt");
        std::fs::create_dir(&c).unwrap();
        let mut s = Staged::default();
        s.write(&a, |w| w.write_all(b"new a")).unwrap();
        s.write(&c, |w| w.write_all(b"new c")).unwrap();
        let e = s.commit().unwrap_err().to_string();
        assert!(e.contains("c.txt") && e.contains("folder"), "{e}");
        assert_eq!(std::fs::read(&a).unwrap(), b"old a");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
        // Both written: both in.
        let mut s = Staged::default();
        s.write(&a, |w| w.write_all(b"new a")).unwrap();
        s.write(&b, |w| w.write_all(b"new b")).unwrap();
        s.commit().unwrap();
        assert_eq!((std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap()), (b"new a".to_vec(), b"new b".to_vec()));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
    }

    #[test]
    fn unwritable_folder_names_path() {
        let err = write_atomic(Path::new("/nonexistent-dir/x.ply"), |w| w.write_all(b"x")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent-dir/x.ply"), "{err}");
    }
}
