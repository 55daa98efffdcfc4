//! Files in and out, safely: outputs written whole or not at all, an output never onto an
//! input of the same command, and JSON inputs of bounded size.
//!
//! - [`AtomicFile`] writes to a temporary file in the target's folder and renames it over the
//!   target on [`AtomicFile::commit`]: a run that fails or is interrupted leaves the old file
//!   whole (an interrupted run may leave a `.p2sim-*.tmp` file beside it).
//! - [`check_outputs`] refuses an output path that resolves (through symlinks, `..`, hard
//!   links) to one of the command's inputs, or to another output.
//! - [`read_json_text`] refuses files above [`MAX_JSON_FILE_BYTES`].

use std::fs::File;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

/// Largest parameter, topology or column-map file read, bytes (the largest shipped parameter
/// file is a few hundred kB).
pub const MAX_JSON_FILE_BYTES: u64 = 64 * 1024 * 1024;

/// Reads a JSON (or other small text) file of at most [`MAX_JSON_FILE_BYTES`].
pub fn read_json_text(path: &Path) -> io::Result<String> {
    let file = File::open(path)?;
    let len = file.metadata()?.len();
    if len > MAX_JSON_FILE_BYTES {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{len} bytes exceed the limit of {MAX_JSON_FILE_BYTES} bytes for a parameter, \
                 topology or map file"
            ),
        ));
    }
    let mut text = String::with_capacity(len as usize);
    // `take` also bounds a file that grows while it is read (or a device that never ends).
    file.take(MAX_JSON_FILE_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| io::Error::new(e.kind(), format!("{e} (the file must be UTF-8 text)")))?;
    if text.len() as u64 > MAX_JSON_FILE_BYTES {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("more than {MAX_JSON_FILE_BYTES} bytes"),
        ));
    }
    Ok(text)
}

/// The path a write to `path` lands on: symlinks followed (also a dangling one's target), the
/// folder made absolute and canonical. `None` when the folder does not exist.
pub fn resolve_output(path: &Path) -> Option<PathBuf> {
    let mut p = path.to_path_buf();
    // Follow a chain of symlinks at the final component (bounded: a loop is not followed).
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = std::fs::read_link(&p).ok()?;
                p = match p.parent() {
                    Some(dir) if target.is_relative() => dir.join(target),
                    _ => target,
                };
            }
            _ => break,
        }
    }
    if let Ok(c) = std::fs::canonicalize(&p) {
        return Some(c);
    }
    let name = p.file_name()?.to_owned();
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Some(std::fs::canonicalize(dir).ok()?.join(name))
}

/// Whether `a` and `b` name the same file (same canonical path, or the same device and inode:
/// a hard link).
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (Some(ra), Some(rb)) = (resolve_output(a), resolve_output(b)) else {
        return false;
    };
    if ra == rb {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (std::fs::metadata(&ra), std::fs::metadata(&rb)) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
    }
    false
}

/// Why [`check_outputs`] refuses an output. Each variant names the output by its option (as
/// the command line calls it, e.g. `--out`) and its path; the message is one line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OutputError {
    /// The output path is a folder.
    #[error("{option} {}: is a folder, not a file", .path.display())]
    IsFolder {
        /// Option that names the output.
        option: String,
        /// The output path.
        path: PathBuf,
    },
    /// The folder the output would be written into does not exist.
    #[error("{option} {}: the folder {} does not exist", .path.display(), .folder.display())]
    NoFolder {
        /// Option that names the output.
        option: String,
        /// The output path.
        path: PathBuf,
        /// Its (missing) folder.
        folder: PathBuf,
    },
    /// The output is one of the command's inputs.
    #[error(
        "{option} {} is the input {input_option} {}: writing it would destroy the input; choose another output file",
        .path.display(),
        .input.display()
    )]
    IsInput {
        /// Option that names the output.
        option: String,
        /// The output path.
        path: PathBuf,
        /// Option that names the input.
        input_option: String,
        /// The input path.
        input: PathBuf,
    },
    /// Two outputs are the same file.
    #[error("{option} {} and {other_option} {} are the same file", .path.display(), .other.display())]
    SameOutput {
        /// Option that names the output.
        option: String,
        /// The output path.
        path: PathBuf,
        /// Option that names the earlier output.
        other_option: String,
        /// The earlier output's path.
        other: PathBuf,
    },
}

/// Refuses an output that is one of the inputs, or another output: each pair is (what the
/// command line calls it, e.g. `--out`, and the path). The message names both.
pub fn check_outputs(
    inputs: &[(&str, &Path)],
    outputs: &[(&str, &Path)],
) -> Result<(), OutputError> {
    for (k, (oname, opath)) in outputs.iter().enumerate() {
        if let Ok(m) = std::fs::metadata(opath) {
            if m.is_dir() {
                return Err(OutputError::IsFolder {
                    option: (*oname).to_string(),
                    path: opath.to_path_buf(),
                });
            }
        } else if resolve_output(opath).is_none() {
            // Found before the work, not after it.
            let dir = opath.parent().unwrap_or(Path::new("."));
            return Err(OutputError::NoFolder {
                option: (*oname).to_string(),
                path: opath.to_path_buf(),
                folder: dir.to_path_buf(),
            });
        }
        for (iname, ipath) in inputs {
            if same_file(opath, ipath) {
                return Err(OutputError::IsInput {
                    option: (*oname).to_string(),
                    path: opath.to_path_buf(),
                    input_option: (*iname).to_string(),
                    input: ipath.to_path_buf(),
                });
            }
        }
        for (pname, ppath) in &outputs[..k] {
            if same_file(opath, ppath) {
                return Err(OutputError::SameOutput {
                    option: (*oname).to_string(),
                    path: opath.to_path_buf(),
                    other_option: (*pname).to_string(),
                    other: ppath.to_path_buf(),
                });
            }
        }
    }
    Ok(())
}

/// A file written in full or not at all: the bytes go to a temporary file in the target's
/// folder, renamed over the target by [`AtomicFile::commit`]. Dropped without a commit, the
/// temporary file is removed and the target is untouched. A symlink at the target path is
/// followed: its target is replaced, the link stays. A target that exists and is not a
/// regular file (`/dev/null`, `/dev/stdout`, a FIFO, a terminal) is written in place: it
/// cannot be replaced, only fed.
#[derive(Debug)]
pub struct AtomicFile {
    sink: Sink,
}

#[derive(Debug)]
enum Sink {
    Temporary {
        tmp: tempfile::NamedTempFile,
        target: PathBuf,
    },
    InPlace {
        file: File,
        target: PathBuf,
    },
}

impl AtomicFile {
    /// Starts writing `path` (its folder must exist).
    pub fn create(path: &Path) -> io::Result<AtomicFile> {
        if let Ok(m) = std::fs::metadata(path) {
            if m.is_dir() {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    "is a folder, not a file",
                ));
            }
            if !m.is_file() {
                let file = std::fs::OpenOptions::new().write(true).open(path)?;
                return Ok(AtomicFile {
                    sink: Sink::InPlace {
                        file,
                        target: path.to_path_buf(),
                    },
                });
            }
        }
        let target = resolve_output(path).ok_or_else(|| {
            io::Error::new(
                io::ErrorKind::NotFound,
                "the folder to write into does not exist",
            )
        })?;
        let dir = target.parent().unwrap_or(Path::new("."));
        let tmp = tempfile::Builder::new()
            .prefix(".p2sim-")
            .suffix(".tmp")
            .tempfile_in(dir)?;
        Ok(AtomicFile {
            sink: Sink::Temporary { tmp, target },
        })
    }

    /// The file the commit replaces (or, for a special file, the one written).
    pub fn target(&self) -> &Path {
        match &self.sink {
            Sink::Temporary { target, .. } | Sink::InPlace { target, .. } => target,
        }
    }

    /// Flushes the bytes to disk and renames the temporary file over the target. The new file
    /// keeps the permissions an ordinary new file gets (not the temporary file's 0600).
    pub fn commit(self) -> io::Result<()> {
        match self.sink {
            Sink::InPlace { mut file, .. } => file.flush(),
            Sink::Temporary { mut tmp, target } => {
                tmp.flush()?;
                tmp.as_file().sync_all()?;
                #[cfg(unix)]
                {
                    use std::os::unix::fs::PermissionsExt;
                    let mode = std::fs::metadata(&target)
                        .map(|m| m.permissions().mode())
                        .unwrap_or(0o644);
                    let _ = std::fs::set_permissions(
                        tmp.path(),
                        std::fs::Permissions::from_mode(mode & 0o7777),
                    );
                }
                tmp.persist(&target).map_err(|e| e.error)?;
                Ok(())
            }
        }
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match &mut self.sink {
            Sink::Temporary { tmp, .. } => tmp.write(buf),
            Sink::InPlace { file, .. } => file.write(buf),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match &mut self.sink {
            Sink::Temporary { tmp, .. } => tmp.flush(),
            Sink::InPlace { file, .. } => file.flush(),
        }
    }
}

/// Writes `bytes` to `path` atomically ([`AtomicFile`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("p2sim-files-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn output_errors_render_the_command_line_message() {
        let p = |s: &str| PathBuf::from(s);
        let cases = [
            (
                OutputError::IsFolder { option: "--out".into(), path: p("d") },
                "--out d: is a folder, not a file",
            ),
            (
                OutputError::NoFolder { option: "--out".into(), path: p("n/x.csv"), folder: p("n") },
                "--out n/x.csv: the folder n does not exist",
            ),
            (
                OutputError::IsInput {
                    option: "--out".into(),
                    path: p("a.csv"),
                    input_option: "--data".into(),
                    input: p("a.csv"),
                },
                "--out a.csv is the input --data a.csv: writing it would destroy the input; choose another output file",
            ),
            (
                OutputError::SameOutput {
                    option: "--report".into(),
                    path: p("r.json"),
                    other_option: "--out".into(),
                    other: p("r.json"),
                },
                "--report r.json and --out r.json are the same file",
            ),
        ];
        for (e, text) in cases {
            assert_eq!(e.to_string(), text);
        }
    }

    #[test]
    fn outputs_onto_inputs_are_refused() {
        let d = dir("guard");
        let input = d.join("in.csv");
        std::fs::write(&input, "time\n0\n").unwrap();
        let e = check_outputs(&[("--data", &input)], &[("--out", &input)])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--out") && e.contains("--data") && e.contains("in.csv"),
            "{e}"
        );
        // Through a symlink, `..` and a hard link.
        #[cfg(unix)]
        {
            let link = d.join("link.csv");
            std::os::unix::fs::symlink(&input, &link).unwrap();
            assert!(check_outputs(&[("--data", &input)], &[("--out", &link)]).is_err());
            let hard = d.join("hard.csv");
            std::fs::hard_link(&input, &hard).unwrap();
            assert!(check_outputs(&[("--data", &input)], &[("--out", &hard)]).is_err());
            // A dangling symlink whose target would be the input's path is caught too.
            let dangling = d.join("dangling.csv");
            std::os::unix::fs::symlink(d.join("later.csv"), &dangling).unwrap();
            assert!(
                check_outputs(&[("--data", &d.join("later.csv"))], &[("--out", &dangling)])
                    .is_err()
            );
        }
        let dotted = d.join("x").join("..").join("in.csv");
        std::fs::create_dir_all(d.join("x")).unwrap();
        assert!(check_outputs(&[("--data", &input)], &[("--out", &dotted)]).is_err());
        // Another file is fine; two outputs onto one file are not.
        let other = d.join("out.csv");
        check_outputs(&[("--data", &input)], &[("--out", &other)]).unwrap();
        assert!(check_outputs(&[], &[("--out", &other), ("--report", &other)]).is_err());
        assert!(check_outputs(&[], &[("--out", &d)]).is_err());
        let e = check_outputs(&[], &[("--out", &d.join("nodir").join("x.csv"))])
            .unwrap_err()
            .to_string();
        assert!(e.contains("does not exist"), "{e}");
    }

    #[test]
    fn atomic_writes_leave_the_old_file_whole() {
        let d = dir("atomic");
        let p = d.join("f.json");
        std::fs::write(&p, "old").unwrap();
        {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(b"half").unwrap();
            // dropped without commit
        }
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        write_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        let left: Vec<_> = std::fs::read_dir(&d).unwrap().collect();
        assert_eq!(left.len(), 1, "temporary files left: {left:?}");
        // Through a symlink: the target changes, the link stays a link.
        #[cfg(unix)]
        {
            let link = d.join("l.json");
            std::os::unix::fs::symlink(&p, &link).unwrap();
            write_atomic(&link, b"via link").unwrap();
            assert!(std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink());
            assert_eq!(std::fs::read_to_string(&p).unwrap(), "via link");
        }
        assert!(AtomicFile::create(&d.join("no/such/dir/f")).is_err());
        // A special file is fed in place, never replaced.
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            write_atomic(Path::new("/dev/null"), b"x").unwrap();
            assert!(std::fs::metadata("/dev/null")
                .unwrap()
                .file_type()
                .is_char_device());
        }
    }

    #[test]
    fn json_files_are_bounded() {
        let d = dir("size");
        let p = d.join("p.json");
        std::fs::write(&p, "{}").unwrap();
        assert_eq!(read_json_text(&p).unwrap(), "{}");
        let f = File::create(&p).unwrap();
        f.set_len(MAX_JSON_FILE_BYTES + 1).unwrap();
        let e = read_json_text(&p).unwrap_err();
        assert!(e.to_string().contains("exceed the limit"), "{e}");
    }
}
