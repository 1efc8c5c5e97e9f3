//! The `--junit FILE` flag of `eha sim`, `eha run`, `eha campaign run` and `eha campaign merge`, and the
//! file it names: claimed before anything runs (it must not exist, its directory must), written at the end
//! under a temporary name in the same directory and then published by a link that never replaces a file,
//! so a reader never sees half a file and no earlier file is overwritten. What the XML holds is built
//! elsewhere: a run's checks in [`crate::studies::run_junit`], a campaign's entries in
//! [`crate::studies::campaign::junit`].

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::CliError;

/// The `--junit` flag, flattened into each command that writes one.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct JunitArg {
    /// Also write JUnit XML to FILE (must not exist; its directory must, or be --out): one testsuite, one testcase
    /// per checked criterion (a run) or per entry (a campaign), failures with the measured value and the
    /// bound. Written whatever the result; the exit code is the same as without it.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
}

impl JunitArg {
    /// The file claimed ([`JunitFile::claim`]), or None without the flag; `out`: the command's `--out`
    /// directory, which the run creates, so FILE may go in it.
    pub fn claim(&self, out: Option<&Path>) -> Result<Option<JunitFile>, CliError> {
        self.junit
            .as_deref()
            .map(|p| JunitFile::claim(p, out))
            .transpose()
    }
}

/// A JUnit file checked before the run: it did not exist and its directory did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JunitFile {
    path: PathBuf,
}

impl JunitFile {
    /// Checks `path` before anything runs: an existing file (or directory) is refused, as an existing
    /// `--out` is, and so is a directory that does not exist (it is not created: a typo would otherwise
    /// put the file somewhere unlooked-for), unless it is `out`, the run's own `--out` directory, which
    /// the run creates. Exit 2, one line naming the flag and the file.
    pub fn claim(path: &Path, out: Option<&Path>) -> Result<JunitFile, CliError> {
        if path.as_os_str().is_empty() {
            return Err(CliError::invalid(
                "--junit: empty file name (give the XML file to write)",
            ));
        }
        if path.symlink_metadata().is_ok() {
            return Err(CliError::invalid(format!(
                "--junit {}: already exists; give a new file (nothing was run)",
                path.display()
            )));
        }
        let dir = parent_dir(path);
        if !dir.is_dir() && out != Some(dir.as_path()) {
            return Err(CliError::invalid(format!(
                "--junit {}: directory {} does not exist; create it first (nothing was run)",
                path.display(),
                dir.display()
            )));
        }
        if path.file_name().is_none() {
            return Err(CliError::invalid(format!(
                "--junit {}: not a file name (give the XML file to write)",
                path.display()
            )));
        }
        Ok(JunitFile {
            path: path.to_path_buf(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `report` to the file: serialized into `.<name>.<pid>.tmp` beside it, synced, then linked to
    /// the file's name (which fails, rather than replaces, if a file of that name appeared meanwhile) and
    /// the temporary name removed. Where the file system has no hard links, a rename publishes it.
    pub fn write(&self, report: &quick_junit::Report) -> Result<(), CliError> {
        let err = |e: &dyn std::fmt::Display| {
            CliError::infra(format!("--junit {}: {e}", self.path.display()))
        };
        let xml = report.to_string().map_err(|e| err(&e))?;
        let name = self
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = parent_dir(&self.path).join(format!(".{name}.{}.tmp", std::process::id()));
        let written = std::fs::File::create(&tmp).and_then(|mut f| {
            f.write_all(xml.as_bytes())?;
            f.sync_all()
        });
        if let Err(e) = written {
            let _ = std::fs::remove_file(&tmp);
            return Err(err(&e));
        }
        match std::fs::hard_link(&tmp, &self.path) {
            Ok(()) => {
                let _ = std::fs::remove_file(&tmp);
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(CliError::infra(format!(
                "--junit {}: a file of that name appeared while the run went; not replaced (the XML is in {})",
                self.path.display(),
                tmp.display()
            ))),
            Err(_) => std::fs::rename(&tmp, &self.path).map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                err(&e)
            }),
        }
    }
}

/// The directory `path` is in (`.` for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("eha-junit-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn an_existing_file_or_a_missing_directory_is_refused_with_one_line() {
        let d = tmp_dir("claim");
        let existing = d.join("old.xml");
        std::fs::write(&existing, b"keep").unwrap();
        for (path, says) in [
            (existing.clone(), "already exists"),
            (d.clone(), "already exists"),
            (d.join("no-such-dir/j.xml"), "does not exist"),
        ] {
            let e = JunitFile::claim(&path, None).unwrap_err();
            assert_eq!(e.exit_code(), crate::error::EXIT_INVALID);
            let text = e.to_string();
            assert!(
                text.starts_with("--junit ") && text.contains(says),
                "{text}"
            );
            assert!(text.contains(&path.display().to_string()), "{text}");
            assert!(!text.contains('\n'), "{text}");
        }
        assert_eq!(std::fs::read(&existing).unwrap(), b"keep");
        assert!(JunitFile::claim(Path::new(""), None).is_err());
        // A bare file name is in the current directory, which exists.
        assert!(JunitFile::claim(Path::new("eha-junit-no-such-file.xml"), None).is_ok());
        // The run's own --out directory, which it creates, may hold the file; another missing one may not.
        let out = d.join("run");
        assert!(JunitFile::claim(&out.join("junit.xml"), Some(&out)).is_ok());
        assert!(JunitFile::claim(&d.join("other/junit.xml"), Some(&out)).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn the_file_is_written_whole_and_never_replaces_one() {
        let d = tmp_dir("write");
        let path = d.join("j.xml");
        let f = JunitFile::claim(&path, None).unwrap();
        let mut report = quick_junit::Report::new("r");
        report.add_test_suite(quick_junit::TestSuite::new("s"));
        f.write(&report).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.starts_with("<?xml") && text.contains("<testsuite name=\"s\""),
            "{text}"
        );
        // Only the file is left: the temporary name is gone.
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["j.xml"]);
        // A file that appeared after the claim is not replaced.
        let e = f.write(&quick_junit::Report::new("other")).unwrap_err();
        assert!(e.to_string().contains("not replaced"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
