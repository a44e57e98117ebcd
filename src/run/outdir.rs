//! An output folder written as one consistent set, by one run at a time, owned by afsmc.
//!
//! [`Staged::begin`] checks `--out` before any work and makes a fresh hidden sibling
//! `.NAME.staging`; the writer fills that, and [`Staged::commit`] swaps it in for `NAME` —
//! on Linux with one atomic `renameat2(RENAME_EXCHANGE)`, elsewhere with two renames
//! (`NAME` → `.NAME.old`, staging → `NAME`). So after a kill at any point `NAME` is the old
//! run complete, the new run complete, or (between the two renames of the fallback only)
//! absent with the old one in `.NAME.old`; files of two runs are never mixed and no stale
//! figure survives.
//!
//! - **Ownership.** Every folder afsmc commits holds a stamp, [`STAMP`], listing the
//!   entries afsmc wrote. A folder with entries is replaced only when it has the stamp and
//!   nothing besides what the stamp lists (at any depth): a folder of someone else's
//!   files, or an afsmc output that someone added a file to, is refused before any work,
//!   naming the entry.
//! - **One run per folder.** `begin` takes an exclusive `flock` on `.NAME.lock` beside the
//!   folder, held until the commit is done (and, through the [`OutLock`] the commit returns,
//!   for as long as the caller needs it, e.g. to remove its checkpoints). A second run into
//!   the same folder fails at once, naming the holder's PID, or waits for it with
//!   [`set_wait`] (`--wait`). The lock file itself stays: removing it would let a third run
//!   lock a new file while a second still waits on the old one.
//! - **Leftovers.** Only the lock's holder removes a staging folder, and `begin` (holding
//!   it) removes a killed run's leftovers: `.NAME.staging`, `.NAME.old` and
//!   `.NAME.partial.removing`. A run that fails removes its own staging folder.
//! - **Paths.** A symlinked `--out` is resolved, and its target is what is replaced; a
//!   dangling link, a read-only old folder or an unwritable parent is an error before any
//!   work.

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// The stamp afsmc writes into every output folder it commits: the entries it wrote.
pub const STAMP: &str = ".afsmc-output";
/// The schema tag of [`STAMP`].
pub const STAMP_SCHEMA: &str = "afsmc.output/1";

/// [`STAMP`]'s contents.
#[derive(Debug, Serialize, Deserialize)]
struct Stamp {
    schema: String,
    afsmc_version: String,
    /// The folder's entries afsmc wrote, relative paths (a folder with a trailing `/`).
    entries: Vec<String>,
}

/// Mark `dir` as an afsmc output folder: write [`STAMP`] listing its entries (every output
/// folder gets one at its commit; a test or a migration can stamp a folder it made).
pub fn stamp(dir: &Path) -> Result<()> {
    let stamp = Stamp {
        schema: STAMP_SCHEMA.into(),
        afsmc_version: env!("CARGO_PKG_VERSION").into(),
        entries: entries(dir)?.into_iter().filter(|n| n != STAMP).collect(),
    };
    let p = dir.join(STAMP);
    crate::atomic::write_atomic_str(&p, &(serde_json::to_string_pretty(&stamp)? + "\n"))
        .with_context(|| format!("writing {}", p.display()))
}

static WAIT: AtomicBool = AtomicBool::new(false);

/// Make [`Staged::begin`] wait for another run's lock instead of failing (`--wait`).
pub fn set_wait(wait: bool) {
    WAIT.store(wait, Ordering::SeqCst);
}

/// The sibling `prefix + NAME + suffix` of `out`.
pub fn sibling(out: &Path, prefix: &str, suffix: &str) -> Result<PathBuf> {
    let name = out
        .file_name()
        .with_context(|| format!("--out: '{}' has no folder name", out.display()))?;
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok(parent.join(format!("{prefix}{}{suffix}", name.to_string_lossy())))
}

/// `out` with a symlink resolved to its target: the folder a run replaces. A dangling
/// link is an error.
pub fn resolve_out(out: &Path) -> Result<PathBuf> {
    match std::fs::symlink_metadata(out) {
        Ok(m) if m.file_type().is_symlink() => {
            let target = std::fs::read_link(out).unwrap_or_default();
            std::fs::canonicalize(out).map_err(|_| {
                anyhow::anyhow!(
                    "--out: {} is a link to {}, which does not exist; create it or name another folder",
                    out.display(),
                    target.display()
                )
            })
        }
        _ => Ok(out.to_path_buf()),
    }
}

/// Every entry under folder `dir` as a path relative to it (`figures/a.svg`; a folder
/// with a trailing `/`), sorted. Symlinks are entries, not followed.
fn entries(dir: &Path) -> Result<Vec<String>> {
    fn walk(root: &Path, rel: &str, v: &mut Vec<String>) -> Result<()> {
        let here = root.join(rel);
        for e in std::fs::read_dir(&here)
            .with_context(|| format!("--out: cannot read {}", here.display()))?
        {
            let e = e?;
            let name = format!("{rel}{}", e.file_name().to_string_lossy());
            if e.file_type()?.is_dir() {
                v.push(format!("{name}/"));
                walk(root, &format!("{name}/"), v)?;
            } else {
                v.push(name);
            }
        }
        Ok(())
    }
    let mut v = Vec::new();
    walk(dir, "", &mut v)?;
    v.sort();
    Ok(v)
}

/// Check that `out` (resolved, [`resolve_out`]) can receive a run: not a file, and either
/// absent, empty, or a folder afsmc stamped holding nothing but what it wrote; and that the
/// old folder can be removed once replaced (writable). The parent's writability is
/// checked by [`Staged::begin`].
pub fn check_out(out: &Path) -> Result<()> {
    if out.is_file() {
        bail!("--out: {} is a file, not a folder", out.display());
    }
    if !out.is_dir() {
        if std::fs::symlink_metadata(out).is_ok() {
            bail!("--out: {} is not a folder", out.display());
        }
        return Ok(());
    }
    let names = entries(out)?;
    if names.is_empty() {
        return Ok(());
    }
    let stamp = std::fs::read_to_string(out.join(STAMP))
        .ok()
        .and_then(|t| serde_json::from_str::<Stamp>(&t).ok())
        .filter(|s| s.schema == STAMP_SCHEMA);
    let Some(stamp) = stamp else {
        bail!(
            "--out: {} holds files that are not an afsmc output (it would be replaced \
             as a whole, and it has no {STAMP} stamp of a folder afsmc wrote); name a new or \
             empty folder",
            out.display()
        );
    };
    if let Some(foreign) = names
        .iter()
        .find(|n| n.as_str() != STAMP && !stamp.entries.contains(n))
    {
        bail!(
            "--out: {} holds '{foreign}', which afsmc did not write there (the folder is \
             replaced as a whole); move it out, or name another folder",
            out.display()
        );
    }
    for dir in std::iter::once(out.to_path_buf()).chain(
        names
            .iter()
            .filter(|n| n.ends_with('/'))
            .map(|n| out.join(n)),
    ) {
        if !writable(&dir) {
            bail!(
                "--out: {} is read-only, so the old run could not be removed once replaced; \
                 make it writable (chmod -R u+w) or name another folder",
                dir.display()
            );
        }
    }
    Ok(())
}

/// Whether this process may create and remove entries in `dir`.
fn writable(dir: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let Ok(c) = std::ffi::CString::new(dir.as_os_str().as_bytes()) else {
            return false;
        };
        // SAFETY: a valid NUL-terminated path, read only.
        unsafe { libc::access(c.as_ptr(), libc::W_OK | libc::X_OK) == 0 }
    }
    #[cfg(not(unix))]
    {
        !std::fs::metadata(dir).is_ok_and(|m| m.permissions().readonly())
    }
}

/// An exclusive lock on an output folder (see the module docs); released when dropped.
#[derive(Debug)]
pub struct OutLock {
    _file: std::fs::File,
}

/// Take the lock of `out` (resolved): `.NAME.lock` beside it, created if needed. Fails at
/// once while another process holds it, naming that process, unless [`set_wait`] asked to
/// wait. The lock file records the holder's PID.
pub fn lock(out: &Path) -> Result<OutLock> {
    let path = sibling(out, ".", ".lock")?;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("--out: cannot create the lock {}", path.display()))?;
    #[cfg(unix)]
    {
        use std::io::{Read, Seek, Write};
        use std::os::unix::io::AsRawFd;
        let fd = file.as_raw_fd();
        // SAFETY: a valid open descriptor.
        if unsafe { libc::flock(fd, libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let mut holder = String::new();
            let _ = (&file).read_to_string(&mut holder);
            let holder = holder.trim();
            let who = if holder.is_empty() {
                "another afsmc".to_string()
            } else {
                format!("another afsmc (PID {holder})")
            };
            if !WAIT.load(Ordering::SeqCst) {
                bail!(
                    "--out: {} is in use: {who} is writing it (lock {}); wait for it to \
                     finish, pass --wait, or name another folder",
                    out.display(),
                    path.display()
                );
            }
            eprintln!(
                "afsmc: waiting for {who}, which is writing {}",
                out.display()
            );
            // SAFETY: as above; blocks until the holder releases it.
            if unsafe { libc::flock(fd, libc::LOCK_EX) } != 0 {
                bail!(
                    "--out: cannot lock {}: {}",
                    path.display(),
                    std::io::Error::last_os_error()
                );
            }
        }
        let mut f = &file;
        let _ = f.set_len(0);
        let _ = f.rewind();
        let _ = write!(f, "{}", std::process::id());
        let _ = f.flush();
    }
    Ok(OutLock { _file: file })
}

/// Remove `p` (a folder) if it exists; for a killed run's leftovers, under the lock.
fn remove_leftover(p: &Path) -> Result<()> {
    if std::fs::symlink_metadata(p).is_ok() {
        std::fs::remove_dir_all(p)
            .with_context(|| format!("--out: cannot remove the leftover {}", p.display()))?;
    }
    Ok(())
}

/// Remove a checkpoint folder `partial` once the run it served is in place: first renamed
/// to `.NAME.partial.removing` (one atomic step: a kill after it leaves no partial run to
/// resume, and the next run into `out` removes the rest), then deleted.
pub fn remove_partial(partial: &Path, _lock: &OutLock) -> Result<()> {
    if !partial.exists() {
        return Ok(());
    }
    let trash = sibling(partial, ".", ".removing")?;
    remove_leftover(&trash)?;
    std::fs::rename(partial, &trash).with_context(|| format!("removing {}", partial.display()))?;
    sync_parent(partial);
    std::fs::remove_dir_all(&trash).with_context(|| format!("removing {}", trash.display()))
}

/// A fresh staging folder beside the output folder, and the folder's lock; see the module
/// docs. Dropped without a commit (an error, a panic), it removes its staging folder.
#[derive(Debug)]
pub struct Staged {
    out: PathBuf,
    staging: PathBuf,
    /// `None` once committed.
    lock: Option<OutLock>,
}

impl Staged {
    /// Resolve `out` ([`resolve_out`]), check it ([`check_out`]), create its parent
    /// folders, take its lock ([`lock`]), remove a killed run's leftovers and make a fresh
    /// staging folder (which proves the parent writable), before any work.
    pub fn begin(out: &Path) -> Result<Staged> {
        let out = resolve_out(out)?;
        check_out(&out)?;
        let staging = sibling(&out, ".", ".staging")?;
        let parent = staging
            .parent()
            .expect("a sibling has a parent")
            .to_path_buf();
        std::fs::create_dir_all(&parent)
            .with_context(|| format!("--out: cannot create {}", parent.display()))?;
        let lock = lock(&out)?;
        // Under the lock: another run may have changed the folder while this one waited.
        check_out(&out)?;
        // A kill between the two renames of the fallback commit leaves the old run in
        // `.NAME.old` and no `NAME`: put it back rather than remove it.
        let old = sibling(&out, ".", ".old")?;
        if old.is_dir() && std::fs::symlink_metadata(&out).is_err() {
            std::fs::rename(&old, &out).with_context(|| {
                format!("--out: restoring {} from {}", out.display(), old.display())
            })?;
        }
        for leftover in [".staging", ".old", ".partial.removing"] {
            remove_leftover(&sibling(&out, ".", leftover)?)?;
        }
        std::fs::create_dir(&staging)
            .with_context(|| format!("--out: cannot write in {}", parent.display()))?;
        let staged = Staged {
            out,
            staging,
            lock: Some(lock),
        };
        let probe = staged.staging.join(".probe");
        std::fs::write(&probe, b"")
            .and_then(|_| std::fs::remove_file(&probe))
            .with_context(|| format!("--out: cannot write in {}", staged.staging.display()))?;
        Ok(staged)
    }

    /// Where the writer puts the files.
    pub fn dir(&self) -> &Path {
        &self.staging
    }

    /// The output folder the commit will replace (a symlinked `--out` resolved).
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Stamp the staging folder and swap it in for the output folder (see the module docs).
    /// Returns the lock, still held: drop it when done with the folder's siblings.
    pub fn commit(mut self) -> Result<OutLock> {
        stamp(&self.staging)?;
        let ctx = || format!("replacing {} with the new run", self.out.display());
        if !self.out.exists() {
            std::fs::rename(&self.staging, &self.out).with_context(ctx)?;
            sync_parent(&self.out);
            return Ok(self.lock.take().expect("held until the commit"));
        }
        check_out(&self.out)?;
        if exchange(&self.staging, &self.out).is_ok() {
            // The staging path now holds the old run; the new one is in place.
            sync_parent(&self.out);
            let lock = self.lock.take().expect("held until the commit");
            self.remove_old(&self.staging);
            return Ok(lock);
        }
        let old = sibling(&self.out, ".", ".old")?;
        remove_leftover(&old)?;
        std::fs::rename(&self.out, &old).with_context(ctx)?;
        std::fs::rename(&self.staging, &self.out).with_context(ctx)?;
        sync_parent(&self.out);
        let lock = self.lock.take().expect("held until the commit");
        self.remove_old(&old);
        Ok(lock)
    }

    /// Remove the replaced run at `old`; the new run is in place, so a failure is a
    /// warning (the next run into the folder removes it), not an error.
    fn remove_old(&self, old: &Path) {
        if let Err(e) = std::fs::remove_dir_all(old) {
            eprintln!(
                "afsmc: warning: the new run is in {}, but the old one could not be removed from {} ({e}); the next run into {} removes it",
                self.out.display(),
                old.display(),
                self.out.display()
            );
        }
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        // Not committed: this run's staging folder goes (best effort; under the lock, which
        // is released after this).
        if self.lock.is_some() {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Atomically exchange two paths (Linux `renameat2(RENAME_EXCHANGE)`).
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let ca = CString::new(a.as_os_str().as_bytes())?;
    let cb = CString::new(b.as_os_str().as_bytes())?;
    // SAFETY: two valid NUL-terminated paths; the syscall reads them only.
    let r = unsafe {
        libc::syscall(
            libc::SYS_renameat2,
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<()> {
    Err(std::io::Error::from(std::io::ErrorKind::Unsupported))
}

/// Make a rename durable; best effort.
fn sync_parent(p: &Path) {
    #[cfg(unix)]
    if let Some(d) = p.parent() {
        let d = if d.as_os_str().is_empty() {
            Path::new(".")
        } else {
            d
        };
        if let Ok(f) = std::fs::File::open(d) {
            let _ = f.sync_all();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("afsmc-outdir-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn commit_replaces_the_whole_folder_and_leaves_no_sibling() {
        let d = scratch("swap");
        let out = d.join("run");
        // First run into a new folder.
        let s = Staged::begin(&out).unwrap();
        std::fs::write(s.dir().join("summary.json"), "1").unwrap();
        std::fs::write(s.dir().join("old-figure.png"), "x").unwrap();
        s.commit().unwrap();
        assert_eq!(
            names(&out),
            [".afsmc-output", "old-figure.png", "summary.json"]
        );
        // Second run: the old figure must not survive.
        let s = Staged::begin(&out).unwrap();
        std::fs::write(s.dir().join("summary.json"), "2").unwrap();
        // Before the commit the old run is intact.
        assert_eq!(
            std::fs::read_to_string(out.join("summary.json")).unwrap(),
            "1"
        );
        s.commit().unwrap();
        assert_eq!(names(&out), [".afsmc-output", "summary.json"]);
        assert_eq!(
            std::fs::read_to_string(out.join("summary.json")).unwrap(),
            "2"
        );
        // Beside it only its lock (kept: see the module docs).
        assert_eq!(names(&d), [".run.lock", "run"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn refuses_a_file_a_foreign_folder_and_an_unwritable_place_before_work() {
        let d = scratch("refuse");
        let f = d.join("file");
        std::fs::write(&f, "x").unwrap();
        let e = Staged::begin(&f).unwrap_err().to_string();
        assert!(e.contains("is a file"), "{e}");
        // Under a file: cannot be created (root ignores permission bits, this it cannot).
        let e = format!("{:#}", Staged::begin(&f.join("sub")).unwrap_err());
        assert!(e.starts_with("--out: cannot"), "{e}");
        let home = d.join("home");
        std::fs::create_dir_all(&home).unwrap();
        std::fs::write(home.join("thesis.tex"), "x").unwrap();
        let e = Staged::begin(&home).unwrap_err().to_string();
        assert!(e.contains("not an afsmc output"), "{e}");
        assert!(home.join("thesis.tex").is_file());
        // A file named like an afsmc output does not make a folder afsmc's.
        std::fs::write(home.join("report.md"), "# notes").unwrap();
        std::fs::write(home.join("summary.json"), "{}").unwrap();
        let e = Staged::begin(&home).unwrap_err().to_string();
        assert!(e.contains("not an afsmc output"), "{e}");
        assert_eq!(names(&home), ["report.md", "summary.json", "thesis.tex"]);
        // An empty folder is fine.
        let empty = d.join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        Staged::begin(&empty).unwrap().commit().unwrap();
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_afsmc_folder_with_a_file_added_is_refused_naming_it() {
        let d = scratch("added");
        let out = d.join("run");
        let s = Staged::begin(&out).unwrap();
        std::fs::write(s.dir().join("report.md"), "1").unwrap();
        s.commit().unwrap();
        assert_eq!(names(&out), [".afsmc-output", "report.md"]);
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        // At any depth.
        let s = Staged::begin(&out).unwrap_err().to_string();
        assert!(s.contains("'notes.txt'"), "{s}");
        let e = Staged::begin(&out).unwrap_err().to_string();
        assert!(
            e.contains("'notes.txt'") && e.contains("did not write"),
            "{e}"
        );
        assert_eq!(names(&d), [".run.lock", "run"], "nothing staged");
        std::fs::remove_file(out.join("notes.txt")).unwrap();
        Staged::begin(&out).unwrap().commit().unwrap();
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn one_run_per_folder_and_a_failed_run_removes_its_staging() {
        let d = scratch("lock");
        let out = d.join("run");
        let first = Staged::begin(&out).unwrap();
        // A second begin (a second open file, so a second flock) is refused at once,
        // naming this process, and leaves the first one's staging alone.
        let e = Staged::begin(&out).unwrap_err().to_string();
        assert!(
            e.contains("in use") && e.contains(&format!("PID {}", std::process::id())),
            "{e}"
        );
        assert!(first.dir().is_dir());
        std::fs::write(first.dir().join("summary.json"), "1").unwrap();
        // Dropped without a commit (an error): its staging folder goes, the lock is free.
        let staging = first.dir().to_path_buf();
        drop(first);
        assert!(!staging.exists());
        let s = Staged::begin(&out).unwrap();
        // The lock outlives the commit for as long as the caller keeps it.
        std::fs::write(s.dir().join("summary.json"), "2").unwrap();
        let held = s.commit().unwrap();
        assert!(Staged::begin(&out).is_err());
        drop(held);
        Staged::begin(&out).unwrap().commit().unwrap();
        assert_eq!(names(&d), [".run.lock", "run"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn leftovers_are_removed_and_an_interrupted_fallback_commit_restored() {
        let d = scratch("leftovers");
        let out = d.join("run");
        let s = Staged::begin(&out).unwrap();
        std::fs::write(s.dir().join("summary.json"), "old").unwrap();
        s.commit().unwrap();
        // A kill between the fallback commit's renames: the old run in .run.old, no run.
        std::fs::rename(&out, d.join(".run.old")).unwrap();
        std::fs::create_dir_all(d.join(".run.staging")).unwrap();
        std::fs::create_dir_all(d.join(".run.partial.removing/chunk-0-8")).unwrap();
        let s = Staged::begin(&out).unwrap();
        assert_eq!(
            std::fs::read_to_string(out.join("summary.json")).unwrap(),
            "old"
        );
        assert_eq!(names(&d), [".run.lock", ".run.staging", "run"]);
        drop(s);
        assert_eq!(names(&d), [".run.lock", "run"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_symlinked_out_replaces_its_target_and_a_dangling_one_is_refused() {
        let d = scratch("link");
        let target = d.join("target");
        let s = Staged::begin(&target).unwrap();
        std::fs::write(s.dir().join("summary.json"), "1").unwrap();
        s.commit().unwrap();
        let link = d.join("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let s = Staged::begin(&link).unwrap();
        std::fs::write(s.dir().join("summary.json"), "2").unwrap();
        s.commit().unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(
            std::fs::read_to_string(target.join("summary.json")).unwrap(),
            "2"
        );
        let dangling = d.join("dangling");
        std::os::unix::fs::symlink(d.join("nowhere"), &dangling).unwrap();
        let e = Staged::begin(&dangling).unwrap_err().to_string();
        assert!(e.contains("does not exist"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_read_only_old_folder_is_refused_before_any_work() {
        use std::os::unix::fs::PermissionsExt;
        let d = scratch("readonly");
        let out = d.join("run");
        let s = Staged::begin(&out).unwrap();
        std::fs::create_dir_all(s.dir().join("figures")).unwrap();
        s.commit().unwrap();
        std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o555)).unwrap();
        let r = Staged::begin(&out);
        std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o755)).unwrap();
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } == 0 {
            println!("SKIPPED the read-only refusal: root may write a mode-555 folder");
        } else {
            let e = r.unwrap_err().to_string();
            assert!(e.contains("read-only"), "{e}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }
}
