//! Atomic file writes: a temporary file beside the target, synced, then renamed over it.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files being written now, for [`remove_temporary_files`].
static IN_FLIGHT: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

#[doc(hidden)] // not part of the API (semver-exempt): the pcabody tool's signal handler
#[cfg(feature = "cli")]
/// Removes the temporary files of the writes in progress and exits the process with `code`:
/// for a signal handler (SIGINT, SIGTERM), so an interrupted write leaves nothing behind. No
/// write can create a temporary file once this has begun.
pub fn exit_removing_temporary_files(code: i32) -> ! {
    let mut in_flight = lock_in_flight();
    for path in in_flight.drain(..) {
        let _ = fs::remove_file(path);
    }
    std::process::exit(code) // with the lock held: no new temporary file can appear
}

fn lock_in_flight() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    IN_FLIGHT
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Creates `tmp` and records it, as one step under the lock.
fn create_tracked(tmp: &Path) -> io::Result<fs::File> {
    let mut in_flight = lock_in_flight();
    let file = fs::File::create(tmp)?;
    in_flight.push(tmp.to_path_buf());
    Ok(file)
}

fn untrack(tmp: &Path) {
    let mut in_flight = lock_in_flight();
    if let Some(i) = in_flight.iter().position(|p| p == tmp) {
        in_flight.swap_remove(i);
    }
}

/// How the temporary files of this crate's writers end: `.{name}.{pid}-{n}.pcabody-tmp`. A
/// file that does not end so (a user's `.keep.glb.2024.tmp`) is never taken for one.
const TEMPORARY_SUFFIX: &str = ".pcabody-tmp";

/// How old an unlocked temporary file must be to be taken for a dead writer's: a writer locks
/// its temporary file the moment it has made it, and holds the lock until the rename.
const STALE_AFTER: std::time::Duration = std::time::Duration::from_secs(60);

/// Removes the temporary files for `name` in `dir` that writers of this crate left when they were
/// killed: those no writer holds locked (a live writer holds its lock, in any process or
/// container on the same machine: a lock, unlike a process id, means the same in every PID
/// namespace) and older than [`STALE_AFTER`].
fn remove_stale_temporaries(dir: &Path, name: &std::ffi::OsStr) {
    let Some(name) = name.to_str() else { return };
    let prefix = format!(".{name}.");
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name();
        let ours = file
            .to_str()
            .is_some_and(|f| f.starts_with(&prefix) && f.ends_with(TEMPORARY_SUFFIX));
        let old = entry
            .metadata()
            .and_then(|m| m.modified())
            .is_ok_and(|t| t.elapsed().is_ok_and(|age| age >= STALE_AFTER));
        if !(ours && old) {
            continue;
        }
        // (a lock taken here on a file no writer holds is dropped with the handle)
        if fs::File::open(entry.path()).is_ok_and(|f| f.try_lock().is_ok()) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// Writes a file atomically: `write` fills a temporary file in the target's directory, which is
/// synced and renamed over the target only when everything succeeded. On error the target is
/// untouched and the temporary file is removed.
///
/// - A symbolic link is followed: its target is replaced and the link stays a link.
/// - An existing file keeps its permissions (a read-only or 0600 file stays so).
/// - A target that exists but is not a regular file (a directory, a device such as
///   `/dev/null`, a FIFO) is refused with [`io::ErrorKind::InvalidInput`] before anything is
///   written.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    let path = follow_links(path)?;
    let existing = match fs::metadata(&path) {
        Ok(meta) if !meta.is_file() => {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} exists and is not a regular file", path.display()),
            ));
        }
        Ok(meta) => Some(meta.permissions()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => None,
        Err(e) => return Err(e),
    };
    let dir = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path has no file name"))?;
    static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}-{n}{TEMPORARY_SUFFIX}", std::process::id()));
    let tmp = dir.join(tmp_name);
    remove_stale_temporaries(dir, name);
    let result = (|| {
        let file = create_tracked(&tmp)?;
        file.lock()?; // held until the file closes, after the rename
        let mut writer = io::BufWriter::new(file);
        write(&mut writer)?;
        let file = writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        if let Some(permissions) = existing {
            file.set_permissions(permissions)?;
        }
        fs::rename(&tmp, &path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    untrack(&tmp);
    result
}

/// `path` with symbolic links followed to the file they name (which need not exist yet).
fn follow_links(path: &Path) -> io::Result<PathBuf> {
    let mut path = path.to_path_buf();
    for _ in 0..40 {
        match fs::symlink_metadata(&path) {
            Ok(meta) if meta.file_type().is_symlink() => {
                let target = fs::read_link(&path)?;
                path = match path.parent() {
                    Some(dir) if target.is_relative() => dir.join(target),
                    _ => target,
                };
            }
            _ => return Ok(path),
        }
    }
    Err(io::Error::new(
        io::ErrorKind::InvalidInput,
        format!("{}: too many levels of symbolic links", path.display()),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        write_atomically(&path, |w| w.write_all(b"old")).unwrap();
        let err = write_atomically(&path, |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("disk full"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read(&path).unwrap(), b"old");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn links_are_followed_and_modes_kept() {
        use std::os::unix::fs::{PermissionsExt, symlink};
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("target.obj");
        fs::write(&target, b"old").unwrap();
        fs::set_permissions(&target, fs::Permissions::from_mode(0o600)).unwrap();
        let link = dir.path().join("link.obj");
        symlink("target.obj", &link).unwrap();
        write_atomically(&link, |w| w.write_all(b"new")).unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read(&target).unwrap(), b"new");
        let mode = fs::metadata(&target).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        // a dangling link gets its target created
        let dangling = dir.path().join("dangling.obj");
        symlink("made.obj", &dangling).unwrap();
        write_atomically(&dangling, |w| w.write_all(b"made")).unwrap();
        assert_eq!(fs::read(dir.path().join("made.obj")).unwrap(), b"made");
        // a loop of links is an error, not a hang
        symlink("loop_b", dir.path().join("loop_a")).unwrap();
        symlink("loop_a", dir.path().join("loop_b")).unwrap();
        assert!(write_atomically(&dir.path().join("loop_a"), |w| w.write_all(b"x")).is_err());
    }

    #[test]
    fn only_stale_unlocked_temporaries_of_this_naming_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let at = |name: &str| dir.path().join(name);
        let long_ago = std::time::SystemTime::now() - 2 * STALE_AFTER;
        let make = |path: &Path, old: bool| {
            let file = fs::File::create(path).unwrap();
            if old {
                file.set_modified(long_ago).unwrap();
            }
            file
        };
        // a killed writer's: old, unlocked → removed
        let dead = at(".out.obj.4294967-0.pcabody-tmp");
        make(&dead, true);
        // a live writer's (another process or container: it holds the lock) → kept, however old
        let live = at(".out.obj.7-0.pcabody-tmp");
        let held = make(&live, true);
        held.lock().unwrap();
        // one just made (its writer is about to lock it) → kept
        let fresh = at(".out.obj.8-0.pcabody-tmp");
        make(&fresh, false);
        // not of this naming: a user's file, another output's temporary → kept
        let user = at(".out.obj.20240101.tmp");
        make(&user, true);
        let other = at(".other.obj.4294967-0.pcabody-tmp");
        make(&other, true);
        write_atomically(&at("out.obj"), |w| w.write_all(b"x")).unwrap();
        assert!(!dead.exists(), "the dead writer's file is gone");
        for kept in [&live, &fresh, &user, &other] {
            assert!(kept.exists(), "{} was removed", kept.display());
        }
        assert_eq!(fs::read(at("out.obj")).unwrap(), b"x");
        // (other tests write beside this one: only this folder's writes are this test's)
        assert!(
            !lock_in_flight().iter().any(|p| p.starts_with(dir.path())),
            "nothing of this write left in flight"
        );
        drop(held);
    }

    #[test]
    fn outputs_that_are_not_regular_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("a_folder");
        fs::create_dir(&sub).unwrap();
        let err = write_atomically(&sub, |w| w.write_all(b"x")).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        assert!(sub.is_dir());
        #[cfg(unix)]
        {
            let err = write_atomically(Path::new("/dev/null"), |w| w.write_all(b"x")).unwrap_err();
            assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        }
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
