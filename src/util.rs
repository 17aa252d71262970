//! Small helpers shared across modules: atomic file writes, progress bars,
//! and the one parallel loop over images.

use crate::error::{Error, Result};
use rayon::prelude::*;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically and durably, so that a crash or a
/// power cut at any moment leaves either the old file or the new one,
/// never a mixture or a truncated file:
///
/// 1. the bytes go to a temporary file in the same folder,
///    `.NAME.tmpPID` (same file system, so the rename is atomic);
/// 2. the temporary file is fsynced (its data is on disk before its name);
/// 3. it is renamed over `path` (readers see the old or the new file;
///    one that had the old file open keeps reading it);
/// 4. the folder is fsynced (on Unix), so the rename itself survives a
///    power cut;
/// 5. temporary files of earlier saves to the same `path` that a killed
///    process left behind (`.NAME.tmp*`) are removed.
///
/// On an error before the rename, the temporary file is removed and `path`
/// is untouched. A process killed mid-write leaves its temporary file
/// (and the old `path`); the next successful save removes it (step 5).
/// Two processes saving to one `path` at the same moment: the last rename
/// wins, and a save whose temporary file the other swept away fails with an
/// error instead of writing anything partial. `tests/crash_safety.rs`
/// kills `vpr map` mid-save and checks these promises.
#[doc(hidden)]
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| Error::invalid(format!("{}: not a file path", path.display())))?;
    let prefix = format!(".{}.tmp", name.to_string_lossy());
    let tmp = dir.join(format!("{prefix}{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        sync_dir(dir)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    remove_stale_temporaries(dir, &prefix);
    Ok(())
}

/// Fsyncs a folder, making a rename inside it durable (Unix; elsewhere
/// folders cannot be opened and renames are journalled by the system).
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    std::fs::File::open(dir)?.sync_all()?;
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// Removes `prefix*` files of `dir` (temporary files of interrupted saves).
/// Best effort: a file that cannot be listed or removed is left.
fn remove_stale_temporaries(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let stale = e.file_name().to_str().is_some_and(|n| {
            n.strip_prefix(prefix)
                .is_some_and(|pid| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
        });
        if stale {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// `s` with the four characters that markup gives a meaning escaped
/// (`&`, `<`, `>`, `"`), for text and double-quoted attribute values of the
/// HTML and SVG that vpr writes (reports, charts, stage pages). A single
/// quote is left as it is: vpr quotes every attribute with `"`.
#[doc(hidden)]
pub fn escape_markup(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

/// A progress bar on stderr for a loop of `len` steps, drawn only when stderr
/// is a terminal (quiet in CI, pipes and tests), and only in builds with the
/// `cli` feature: a library embedded on a flight computer draws nothing.
pub(crate) fn progress(len: u64, message: &str) -> Progress {
    Progress::new(len, message)
}

/// The bar of [`progress`]; a no-op without the `cli` feature.
pub(crate) struct Progress {
    #[cfg(feature = "cli")]
    bar: indicatif::ProgressBar,
}

impl Progress {
    #[cfg(feature = "cli")]
    fn new(len: u64, message: &str) -> Progress {
        use std::io::IsTerminal;
        if !std::io::stderr().is_terminal() {
            return Progress {
                bar: indicatif::ProgressBar::hidden(),
            };
        }
        let bar = indicatif::ProgressBar::new(len);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg:>12} [{bar:30}] {pos}/{len} {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_message(message.to_string());
        Progress { bar }
    }

    #[cfg(not(feature = "cli"))]
    fn new(_len: u64, _message: &str) -> Progress {
        Progress {}
    }

    /// Advances by `n` steps.
    pub(crate) fn inc(&self, n: u64) {
        #[cfg(feature = "cli")]
        self.bar.inc(n);
        #[cfg(not(feature = "cli"))]
        let _ = n;
    }

    /// Removes the bar.
    pub(crate) fn finish_and_clear(&self) {
        #[cfg(feature = "cli")]
        self.bar.finish_and_clear();
    }
}

/// `f(0)`, …, `f(n − 1)` in parallel, one index per rayon task, with a
/// progress bar labelled `what`; the results in index order, so that what is
/// built from them is the same on any thread count. On failure, the error of
/// the lowest failing index (every index is still run).
///
/// The pipeline's image loops (loading, extraction, encoding) all run
/// through it.
pub(crate) fn par_indexed<T: Send>(
    n: usize,
    what: &str,
    f: impl Fn(usize) -> Result<T> + Sync,
) -> Result<Vec<T>> {
    let bar = progress(n as u64, what);
    let results: Vec<Result<T>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let r = f(i);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    results.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn par_indexed_keeps_the_order_and_reports_the_first_failure() {
        let squares = par_indexed(100, "t", |i| Ok(i * i)).unwrap();
        assert_eq!(squares, (0..100).map(|i| i * i).collect::<Vec<_>>());
        let e = par_indexed(100, "t", |i| {
            if i % 7 == 3 {
                Err(Error::invalid(format!("bad {i}")))
            } else {
                Ok(i)
            }
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "bad 3");
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn replaces_the_file_and_sweeps_temporaries_of_killed_saves() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.vprmap");
        write_atomic(&p, b"old").unwrap();
        // What a save killed mid-write leaves, and files that only look alike.
        std::fs::write(dir.path().join(".m.vprmap.tmp4242"), b"ol").unwrap();
        std::fs::write(dir.path().join(".m.vprmap.tmpx"), b"keep").unwrap();
        std::fs::write(dir.path().join(".other.tmp7"), b"keep").unwrap();
        write_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert_eq!(
            names(dir.path()),
            [".m.vprmap.tmpx", ".other.tmp7", "m.vprmap"]
        );
    }

    #[test]
    fn a_failed_save_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.vprmap");
        write_atomic(&p, b"old").unwrap();
        // Renaming a file over a non-empty folder fails after the write.
        let blocked = dir.path().join("d");
        std::fs::create_dir(&blocked).unwrap();
        std::fs::write(blocked.join("x"), b"").unwrap();
        assert!(write_atomic(&blocked, b"new").is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["d", "m.vprmap"]);
        assert!(write_atomic(Path::new("/"), b"x").is_err());
    }
}
