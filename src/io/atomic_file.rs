//! Files that are either complete or absent: written under a temporary name
//! beside the target, synced, and renamed over it once complete. A run killed
//! half way leaves only the temporary file (named `.NAME.partial-PID`), never a
//! truncated file under the final name; [`remove_stale`] clears the
//! temporaries of writers that are gone.
//!
//! Durability: the data is synced (`fsync`) before the rename, and the
//! directory after it, so that after a crash or power loss the final name
//! holds either the old file or the whole new one (the rename alone may reach
//! the disk before the data, leaving a zero-length file under the final name).
//!
//! Every output file of garcia-twin goes through this module: [`write()`] and
//! [`AtomicFile`] for files written here, [`Staged`] for files another library
//! writes (Rerun's file sink), and [`commit_all`] for a report whose files
//! must land together or not at all.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;

/// A file being written; [`AtomicFile::commit`] renames it into place, and
/// dropping it without a commit removes the temporary file.
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Start writing `target` (its parent directory is created).
    pub fn create(target: &Path) -> anyhow::Result<Self> {
        create_parent(target)?;
        let temp = temp_name(target);
        let f = File::create(&temp).with_context(|| format!("cannot create {}", temp.display()))?;
        Ok(Self {
            target: target.to_path_buf(),
            temp,
            writer: Some(BufWriter::new(f)),
        })
    }

    /// The temporary path being written.
    pub fn temp_path(&self) -> &Path {
        &self.temp
    }

    /// The writer (buffered).
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.writer.as_mut().expect("not yet committed")
    }

    /// Flush and sync the data, but leave it under the temporary name: the
    /// returned [`Staged`] renames it into place (see [`commit_all`]).
    pub fn stage(mut self) -> anyhow::Result<Staged> {
        let w = self.writer.take().expect("staged once");
        let staged = Staged {
            target: std::mem::take(&mut self.target),
            temp: std::mem::take(&mut self.temp),
            armed: true,
        };
        let f = w
            .into_inner()
            .map_err(|e| e.into_error())
            .with_context(|| format!("cannot write {}", staged.temp.display()))?;
        f.sync_all()
            .with_context(|| format!("cannot write {}", staged.temp.display()))?;
        Ok(staged)
    }

    /// Flush, sync and rename into place.
    pub fn commit(self) -> anyhow::Result<()> {
        self.stage()?.commit()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.writer().flush()
    }
}

/// A file under its temporary name, waiting to be renamed into place: either
/// written by someone else (Rerun's file sink writes [`Staged::temp_path`]) or
/// an [`AtomicFile`] already synced by [`AtomicFile::stage`]. Dropping it
/// without [`Staged::commit`] removes the temporary file.
pub struct Staged {
    target: PathBuf,
    temp: PathBuf,
    armed: bool,
}

impl Staged {
    /// The temporary path for `target` (whose parent directory is created);
    /// nothing is created at it.
    pub fn new(target: &Path) -> anyhow::Result<Self> {
        create_parent(target)?;
        Ok(Self {
            target: target.to_path_buf(),
            temp: temp_name(target),
            armed: true,
        })
    }

    /// Where the data goes until the commit.
    pub fn temp_path(&self) -> &Path {
        &self.temp
    }

    /// The final name.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Sync the temporary file, rename it into place, sync the directory.
    pub fn commit(mut self) -> anyhow::Result<()> {
        let temp_err = || format!("cannot write {}", self.temp.display());
        // Syncing an already synced file (an AtomicFile's) costs one system call.
        File::open(&self.temp)
            .and_then(|f| f.sync_all())
            .with_context(temp_err)?;
        rename(&self.temp, &self.target)?;
        self.armed = false;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if self.armed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Rename `from` (a complete, synced file) to `to` and sync the directory, so
/// that the new name survives a crash.
pub fn rename(from: &Path, to: &Path) -> anyhow::Result<()> {
    std::fs::rename(from, to)
        .with_context(|| format!("cannot rename {} to {}", from.display(), to.display()))?;
    sync_dir(to)
}

/// Sync the directory holding `path` (its entries: a rename, a removal).
fn sync_dir(path: &Path) -> anyhow::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .with_context(|| format!("cannot sync the directory {}", dir.display()))
}

fn create_parent(target: &Path) -> anyhow::Result<()> {
    if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create the directory {}", parent.display()))?;
    }
    Ok(())
}

/// Rename every staged file into place, in order. Callers check for a stop
/// (Ctrl-C, SIGTERM) before: from here on the files land, and only a failing
/// rename leaves the set incomplete (the rest are removed when dropped).
pub fn commit_all(files: Vec<Staged>) -> anyhow::Result<()> {
    for f in files {
        f.commit()?;
    }
    Ok(())
}

/// `.NAME.partial-PID` beside `target`.
pub fn temp_name(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    target.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// The target and writer's PID of a temporary name made by [`temp_name`]
/// (`.NAME.partial-PID` → `NAME`, PID).
pub fn parse_temp_name(file_name: &str) -> Option<(&str, u32)> {
    let rest = file_name.strip_prefix('.')?;
    let (name, pid) = rest.rsplit_once(".partial-")?;
    if name.is_empty() || pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((name, pid.parse().ok()?))
}

/// Is the process `pid` alive on this machine? `kill(pid, 0)` checks without
/// sending anything: ESRCH means no such process; EPERM means one that
/// belongs to someone else (alive).
pub fn process_alive(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    if pid <= 0 {
        return false;
    }
    // SAFETY: signal 0 performs only the existence and permission checks.
    if unsafe { libc::kill(pid, 0) } == 0 {
        return true;
    }
    std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

/// Remove the temporaries in `dir` of the files that `owns` (given the final
/// file name) whose writer is gone: killed with SIGKILL, or by a power loss,
/// before it could clean up. A temporary whose PID is alive on this machine
/// (another writer at work, or this process) is left alone. Returns the
/// paths removed. A missing `dir` has none.
///
/// PIDs are per machine: on a file system shared by several nodes, call this
/// only for names no process on another node writes (a sweep's shard owns its
/// files).
pub fn remove_stale(dir: &Path, owns: impl Fn(&str) -> bool) -> anyhow::Result<Vec<PathBuf>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", dir.display())),
    };
    let mut removed = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("cannot read {}", dir.display()))?;
        let name = e.file_name();
        let Some((target, pid)) = name.to_str().and_then(parse_temp_name) else {
            continue;
        };
        if !owns(target) || pid == std::process::id() || process_alive(pid) {
            continue;
        }
        let p = e.path();
        match std::fs::remove_file(&p) {
            Ok(()) => removed.push(p),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e).with_context(|| format!("cannot remove {}", p.display())),
        }
    }
    removed.sort();
    Ok(removed)
}

/// Write `bytes` to `target` atomically.
pub fn write(target: &Path, bytes: impl AsRef<[u8]>) -> anyhow::Result<()> {
    stage(target, bytes)?.commit()
}

/// Write `bytes` under `target`'s temporary name and sync them; the returned
/// [`Staged`] renames them into place.
pub fn stage(target: &Path, bytes: impl AsRef<[u8]>) -> anyhow::Result<Staged> {
    let mut f = AtomicFile::create(target)?;
    f.write_all(bytes.as_ref())
        .with_context(|| format!("cannot write {}", target.display()))?;
    f.stage()
}

/// Fail early if `path` cannot be written the way this module writes it:
/// its directory (created if missing) must take a new file, since the file
/// is created under a temporary name there and renamed over `path`. Nothing
/// is created, truncated or removed under `path` itself, so a process
/// killed during the check leaves at most the temporary, never an empty file
/// under the final name.
pub fn check_writable(path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        anyhow::bail!("is a directory");
    }
    if path.file_name().is_none() {
        anyhow::bail!("names no file");
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).context("cannot create its directory")?;
    }
    let temp = temp_name(path);
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&temp)
        .or_else(|e| match e.kind() {
            // Left by an earlier check of this same process (same PID): reuse it.
            std::io::ErrorKind::AlreadyExists => {
                std::fs::OpenOptions::new().write(true).open(&temp)
            }
            _ => Err(e),
        })
        .context("cannot be written")?;
    let _ = std::fs::remove_file(&temp);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("garcia-atomic-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn nothing_appears_under_the_final_name_until_commit() {
        let dir = scratch("commit");
        let target = dir.join("sub/out.txt");
        let mut f = AtomicFile::create(&target).unwrap();
        f.write_all(b"hello").unwrap();
        assert!(!target.exists());
        assert!(f.temp_path().exists());
        let temp = f.temp_path().to_path_buf();
        f.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "hello");
        assert!(!temp.exists());
        // Dropped without a commit: no file, no leftover.
        let mut g = AtomicFile::create(&dir.join("sub/never.txt")).unwrap();
        g.write_all(b"x").unwrap();
        let temp = g.temp_path().to_path_buf();
        drop(g);
        assert!(!temp.exists() && !dir.join("sub/never.txt").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn staged_files_land_only_on_commit_and_vanish_when_dropped() {
        let dir = scratch("staged");
        let a = stage(&dir.join("a.json"), "{}").unwrap();
        let b = Staged::new(&dir.join("b.rrd")).unwrap();
        std::fs::write(b.temp_path(), "rrd").unwrap();
        assert!(!dir.join("a.json").exists() && !dir.join("b.rrd").exists());
        let temps = [a.temp_path().to_path_buf(), b.temp_path().to_path_buf()];
        commit_all(vec![a, b]).unwrap();
        assert_eq!(std::fs::read_to_string(dir.join("b.rrd")).unwrap(), "rrd");
        assert!(temps.iter().all(|t| !t.exists()));
        let c = stage(&dir.join("c.md"), "x").unwrap();
        let t = c.temp_path().to_path_buf();
        assert!(t.exists());
        drop(c);
        assert!(!t.exists() && !dir.join("c.md").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn temp_names_parse_back() {
        let t = temp_name(Path::new("d/results.partial.parquet"));
        let name = t.file_name().unwrap().to_str().unwrap();
        assert_eq!(
            parse_temp_name(name),
            Some(("results.partial.parquet", std::process::id()))
        );
        for bad in [
            "results.parquet",
            ".x.partial-",
            ".x.partial-12a",
            "..partial-3",
            "x.partial-3",
        ] {
            assert_eq!(parse_temp_name(bad), None, "{bad}");
        }
    }

    #[test]
    fn stale_temporaries_go_and_live_ones_stay() {
        let dir = scratch("stale");
        std::fs::create_dir_all(&dir).unwrap();
        // A PID that is gone: a child that has exited and been reaped.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        assert!(!process_alive(dead));
        assert!(process_alive(std::process::id()));
        let stale = dir.join(format!(".r.parquet.partial-{dead}"));
        let mine = temp_name(&dir.join("r.parquet"));
        // PID 1 is alive (and not ours to signal: EPERM when not root).
        let live = dir.join(".r.parquet.partial-1");
        let other = dir.join(format!(".other.json.partial-{dead}"));
        for p in [&stale, &mine, &live, &other] {
            std::fs::write(p, "").unwrap();
        }
        let removed = remove_stale(&dir, |n| n == "r.parquet").unwrap();
        assert_eq!(removed, vec![stale.clone()]);
        assert!(!stale.exists() && mine.exists() && live.exists() && other.exists());
        assert!(
            remove_stale(&dir.join("missing"), |_| true)
                .unwrap()
                .is_empty()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_write_check_never_touches_the_final_name() {
        let dir = scratch("check");
        let target = dir.join("new/cal.toml");
        check_writable(&target).unwrap();
        assert!(!target.exists(), "the check created the final name");
        assert!(dir.join("new").is_dir(), "missing directories are created");
        assert_eq!(std::fs::read_dir(dir.join("new")).unwrap().count(), 0);
        // An existing file keeps its content and its modification time.
        std::fs::write(&target, "old").unwrap();
        let before = std::fs::metadata(&target).unwrap().modified().unwrap();
        check_writable(&target).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");
        assert_eq!(
            std::fs::metadata(&target).unwrap().modified().unwrap(),
            before
        );
        assert!(check_writable(&dir).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
