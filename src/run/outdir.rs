//! An output folder written as one consistent set.
//!
//! [`Staged::begin`] checks `--out` before any work (not a file, not a folder of someone
//! else's files, writable) and makes a fresh hidden sibling `.NAME.staging`; the writer
//! fills that, and [`Staged::commit`] swaps it in for `NAME` — on Linux with one atomic
//! `renameat2(RENAME_EXCHANGE)`, elsewhere with two renames (`NAME` → `.NAME.old`,
//! staging → `NAME`). So after a kill at any point `NAME` is the old run complete, the new
//! run complete, or (between the two renames of the fallback only) absent with the old one
//! in `.NAME.old`; files of two runs are never mixed and no stale figure survives.
//! Leftover staging folders of a killed run are removed by the next `begin`.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// Files that mark a folder as an afsmc output (a run, a merge, a shard, a tune or a
/// reproduce folder); only such a folder, or an empty one, is replaced.
pub const MARKERS: &[&str] = &[
    "summary.json",
    "shard.json",
    "study.resolved.toml",
    "report.md",
];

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

/// Check that `out` can receive a run: not a file, and either absent, empty, or an afsmc
/// output folder (see [`MARKERS`]). Writability is checked by [`Staged::begin`].
pub fn check_out(out: &Path) -> Result<()> {
    if out.is_file() {
        bail!("--out: {} is a file, not a folder", out.display());
    }
    if out.is_dir() {
        let mut entries = std::fs::read_dir(out)
            .with_context(|| format!("--out: cannot read {}", out.display()))?;
        let empty = entries.next().is_none();
        if !empty && !MARKERS.iter().any(|m| out.join(m).is_file()) {
            bail!(
                "--out: {} holds files that are not an afsmc output (it would be replaced \
                 as a whole); name a new or empty folder",
                out.display()
            );
        }
    } else if out.exists() {
        bail!("--out: {} is not a folder", out.display());
    }
    Ok(())
}

/// A fresh staging folder beside the output folder; see the module docs.
#[derive(Debug)]
pub struct Staged {
    out: PathBuf,
    staging: PathBuf,
}

impl Staged {
    /// Check `out` ([`check_out`]), create its parent folders and a fresh staging folder
    /// (which proves the parent writable), before any work.
    pub fn begin(out: &Path) -> Result<Staged> {
        check_out(out)?;
        let staging = sibling(out, ".", ".staging")?;
        let parent = staging
            .parent()
            .expect("a sibling has a parent")
            .to_path_buf();
        std::fs::create_dir_all(&parent)
            .with_context(|| format!("--out: cannot create {}", parent.display()))?;
        if staging.exists() {
            std::fs::remove_dir_all(&staging).with_context(|| {
                format!("--out: cannot remove the leftover {}", staging.display())
            })?;
        }
        std::fs::create_dir(&staging)
            .with_context(|| format!("--out: cannot write in {}", parent.display()))?;
        let probe = staging.join(".probe");
        std::fs::write(&probe, b"")
            .and_then(|_| std::fs::remove_file(&probe))
            .with_context(|| format!("--out: cannot write in {}", staging.display()))?;
        Ok(Staged {
            out: out.to_path_buf(),
            staging,
        })
    }

    /// Where the writer puts the files.
    pub fn dir(&self) -> &Path {
        &self.staging
    }

    /// The output folder the commit will replace.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Swap the staging folder in for the output folder (see the module docs).
    pub fn commit(self) -> Result<()> {
        let ctx = || format!("replacing {} with the new run", self.out.display());
        if !self.out.exists() {
            std::fs::rename(&self.staging, &self.out).with_context(ctx)?;
            sync_parent(&self.out);
            return Ok(());
        }
        check_out(&self.out)?;
        if exchange(&self.staging, &self.out).is_ok() {
            // The staging path now holds the old run.
            sync_parent(&self.out);
            std::fs::remove_dir_all(&self.staging).with_context(ctx)?;
            return Ok(());
        }
        let old = sibling(&self.out, ".", ".old")?;
        if old.exists() {
            std::fs::remove_dir_all(&old).with_context(ctx)?;
        }
        std::fs::rename(&self.out, &old).with_context(ctx)?;
        std::fs::rename(&self.staging, &self.out).with_context(ctx)?;
        sync_parent(&self.out);
        std::fs::remove_dir_all(&old).with_context(ctx)?;
        Ok(())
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
        assert_eq!(names(&out), ["old-figure.png", "summary.json"]);
        // Second run: the old figure must not survive.
        let s = Staged::begin(&out).unwrap();
        std::fs::write(s.dir().join("summary.json"), "2").unwrap();
        // Before the commit the old run is intact.
        assert_eq!(
            std::fs::read_to_string(out.join("summary.json")).unwrap(),
            "1"
        );
        s.commit().unwrap();
        assert_eq!(names(&out), ["summary.json"]);
        assert_eq!(
            std::fs::read_to_string(out.join("summary.json")).unwrap(),
            "2"
        );
        assert_eq!(names(&d), ["run"]);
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
        // An empty folder is fine.
        let empty = d.join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        Staged::begin(&empty).unwrap().commit().unwrap();
        std::fs::remove_dir_all(&d).unwrap();
    }
}
