//! Provenance of a report: which afsmc wrote it (version, git commit when known), when (UTC),
//! on which backend/adapter, and the exact command line. Every report (`run`, `reproduce`,
//! `tune`) shows it and every `summary.json` carries it under `provenance`.
//!
//! The commit is read at run time with `git rev-parse HEAD` in the source tree the binary
//! was built from (fail-soft: `None` when git or the tree is not there, e.g. a copied binary).

use serde::Serialize;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    /// `CARGO_PKG_VERSION` of the afsmc that wrote the report.
    pub afsmc_version: &'static str,
    /// `git rev-parse HEAD` of the source tree, with `-dirty` when it has uncommitted
    /// changes; `None` when unknown.
    pub git_commit: Option<String>,
    /// When the report was written, UTC, ISO 8601 (`2026-12-15T13:08:02Z`).
    pub date_utc: String,
    /// The backend (and GPU adapter) the simulation ran on.
    pub backend: String,
    /// The process's command line, each argument quoted when it needs to be.
    pub command_line: String,
}

impl Provenance {
    /// The provenance of this process, now, for a run on `backend`.
    pub fn collect(backend: &str) -> Self {
        Provenance {
            afsmc_version: env!("CARGO_PKG_VERSION"),
            git_commit: git_commit(),
            date_utc: iso_utc(std::time::SystemTime::now()),
            backend: backend.to_string(),
            command_line: std::env::args()
                .map(|a| quote(&a))
                .collect::<Vec<_>>()
                .join(" "),
        }
    }

    /// (label, value) rows for a report's table.
    pub fn rows(&self) -> Vec<(String, String)> {
        vec![
            ("afsmc version".into(), self.afsmc_version.into()),
            (
                "git commit".into(),
                self.git_commit.clone().unwrap_or_else(|| "unknown".into()),
            ),
            ("date (UTC)".into(), self.date_utc.clone()),
            ("backend".into(), self.backend.clone()),
            ("command line".into(), format!("`{}`", self.command_line)),
        ]
    }
}

fn git_commit() -> Option<String> {
    let dir = env!("CARGO_MANIFEST_DIR");
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .arg("-C")
            .arg(dir)
            .args(args)
            .stderr(std::process::Stdio::null())
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let head = run(&["rev-parse", "HEAD"]).filter(|h| !h.is_empty())?;
    let dirty =
        run(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    Some(if dirty { format!("{head}-dirty") } else { head })
}

/// A shell-safe rendering of one argument: as is when it has no special characters.
fn quote(a: &str) -> String {
    let plain = !a.is_empty()
        && a.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,@+%".contains(c));
    if plain {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', "'\\''"))
    }
}

/// `YYYY-MM-DDThh:mm:ssZ` of a time (days to civil date: H. Hinnant's algorithm).
fn iso_utc(t: std::time::SystemTime) -> String {
    let secs = t
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, UNIX_EPOCH};

    #[test]
    fn dates_and_quoting() {
        assert_eq!(iso_utc(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        // 2000-02-29 12:34:56 UTC = 951827696 s (a leap day of a century leap year).
        assert_eq!(
            iso_utc(UNIX_EPOCH + Duration::from_secs(951_827_696)),
            "2000-02-29T12:34:56Z"
        );
        // 2026-12-15 13:08:02 UTC = 1797340082 s.
        assert_eq!(
            iso_utc(UNIX_EPOCH + Duration::from_secs(1_797_340_082)),
            "2026-12-15T13:08:02Z"
        );
        assert_eq!(quote("--out"), "--out");
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), "'it'\\''s'");
        let p = Provenance::collect("cpu");
        assert_eq!(p.afsmc_version, env!("CARGO_PKG_VERSION"));
        assert!(!p.command_line.is_empty());
    }
}
