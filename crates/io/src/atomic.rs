//! Atomic output: write to a temporary file beside the target, then rename.
//!
//! - A symlink is followed: its target is replaced, the link stays.
//! - A destination that exists and is not a regular file (a device such as `/dev/null`
//!   or `/dev/stdout`, a FIFO) is written through: the data still goes to a temporary
//!   file first (in the system's temporary folder), and is copied into the destination
//!   only when it is complete.
//! - Temporary files are named after their destination (`NAME.trunkline-partial-XXXXXX`)
//!   so a user can tell what left them, and every pending one is listed so that
//!   [`remove_pending`] can delete them when the process is interrupted.

use crate::{Error, Result};
use std::collections::BTreeSet;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files not yet published or dropped.
static PENDING: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

fn pending() -> std::sync::MutexGuard<'static, BTreeSet<PathBuf>> {
    PENDING.lock().unwrap_or_else(|e| e.into_inner())
}

/// Deletes every temporary output file not yet published; for a signal handler, so an
/// interrupted run leaves nothing behind. Safe to call at any time.
pub fn remove_pending() {
    for p in std::mem::take(&mut *pending()) {
        let _ = std::fs::remove_file(p);
    }
}

/// Lists a temporary file (not an output) for [`remove_pending`] to delete.
pub(crate) fn track_pending(path: &Path) {
    pending().insert(path.to_path_buf());
}

/// Takes a file listed by [`track_pending`] off the list (it is deleted by its owner).
pub(crate) fn untrack_pending(path: &Path) {
    pending().remove(path);
}

/// Where the finished data goes.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Destination {
    /// A regular file (or a new one): rename the temporary file onto it.
    Rename(PathBuf),
    /// A device, FIFO or socket: copy the finished data into it.
    WriteThrough(PathBuf),
}

/// Follows symlinks (a dangling one to the file it names) and classifies the result.
fn destination(path: &Path) -> Result<Destination> {
    let mut target = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&target) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&target).map_err(|e| Error::io(path, e))?;
                target = match target.parent() {
                    Some(dir) if link.is_relative() => dir.join(link),
                    _ => link,
                };
            }
            Ok(m) if m.is_file() => return Ok(Destination::Rename(target)),
            Ok(m) if m.is_dir() => {
                return Err(Error::io(
                    path,
                    std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a directory"),
                ))
            }
            Ok(_) => return Ok(Destination::WriteThrough(target)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Ok(Destination::Rename(target))
            }
            Err(e) => return Err(Error::io(path, e)),
        }
    }
    Err(Error::io(
        path,
        std::io::Error::other("too many levels of symbolic links"),
    ))
}

/// A temporary output file on its way to its destination: written, then [`publish`]ed;
/// removed if dropped unpublished.
#[derive(Debug)]
pub struct PendingFile {
    /// `None` only once published.
    tmp: Option<tempfile::NamedTempFile>,
    dest: Destination,
}

impl PendingFile {
    fn tmp(&self) -> &tempfile::NamedTempFile {
        self.tmp.as_ref().expect("a pending file is unpublished")
    }

    /// The open temporary file.
    pub fn as_file(&self) -> &std::fs::File {
        self.tmp().as_file()
    }

    /// A second handle on the temporary file.
    pub fn reopen(&self) -> std::io::Result<std::fs::File> {
        self.tmp().reopen()
    }

    /// Where the temporary file is.
    pub fn path(&self) -> &Path {
        self.tmp().path()
    }
}

impl Drop for PendingFile {
    fn drop(&mut self) {
        if let Some(t) = &self.tmp {
            pending().remove(t.path());
        }
    }
}

/// Writes `path` through `body`, atomically: the data goes to a temporary file, which
/// takes the place of `path` only when `body` and the flush succeed. On any error the
/// temporary file is removed and `path` is left as it was.
pub fn write_atomic<F>(path: &Path, body: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    stage(path, body)?.publish()
}

/// A finished output not yet in place: [`Staged::publish`] puts it there; dropped, it
/// is removed and its destination left as it was. Commands with several outputs stage
/// them all and publish them together ([`publish_all`]), so that a failure leaves every
/// destination unchanged.
#[derive(Debug)]
pub struct Staged {
    tmp: PendingFile,
    path: PathBuf,
}

impl Staged {
    /// A finished temporary file for `path`.
    pub fn new(tmp: PendingFile, path: &Path) -> Self {
        Staged {
            tmp,
            path: path.to_path_buf(),
        }
    }

    /// Puts the file in place of its destination.
    pub fn publish(self) -> Result<()> {
        publish(self.tmp, &self.path)
    }
}

/// Writes `body` into a temporary file for `path` and keeps it unpublished.
pub fn stage<F>(path: &Path, body: F) -> Result<Staged>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    let tmp = temp_beside(path)?;
    {
        let mut w = BufWriter::new(tmp.as_file());
        body(&mut w)?;
        w.flush().map_err(|e| Error::io(path, e))?;
    }
    Ok(Staged::new(tmp, path))
}

/// Publishes every staged output, in order. Each is complete before the first rename,
/// so only a failing rename (a full or read-only file system) can leave some published.
pub fn publish_all(staged: Vec<Staged>) -> Result<()> {
    staged.into_iter().try_for_each(Staged::publish)
}

/// What identifies a file: its device and inode when it exists, else its canonical path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum FileKey {
    #[cfg(unix)]
    Inode(u64, u64),
    Path(PathBuf),
}

fn key_of_existing(m: &std::fs::Metadata, path: &Path) -> FileKey {
    #[cfg(unix)]
    {
        let _ = path;
        use std::os::unix::fs::MetadataExt;
        FileKey::Inode(m.dev(), m.ino())
    }
    #[cfg(not(unix))]
    {
        let _ = m;
        FileKey::Path(std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf()))
    }
}

/// The key of an output's destination (a file that may not exist yet).
fn output_key(target: &Path) -> FileKey {
    if let Ok(m) = std::fs::metadata(target) {
        return key_of_existing(&m, target);
    }
    let dir = std::fs::canonicalize(folder_of(target)).unwrap_or_else(|_| folder_of(target).into());
    FileKey::Path(match target.file_name() {
        Some(n) => dir.join(n),
        None => dir,
    })
}

/// The scan files (`.las`, `.laz`, `.mcap`) and truth sidecars of a folder input, and
/// those of its subfolders `depth` levels down: what a command reads from a folder.
fn folder_inputs(dir: &Path, depth: u32, out: &mut Vec<(FileKey, PathBuf)>) {
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        let Ok(m) = std::fs::metadata(&p) else {
            continue;
        };
        if m.is_dir() {
            if depth > 0 {
                folder_inputs(&p, depth - 1, out);
            }
            continue;
        }
        let name = p.to_string_lossy().to_ascii_lowercase();
        if [".las", ".laz", ".mcap", ".truth.json"]
            .iter()
            .any(|x| name.ends_with(x))
        {
            out.push((key_of_existing(&m, &p), p));
        }
    }
}

/// Checks the outputs of one command before any work: every destination can be written
/// ([`check_writable`]), none is one of the `inputs` (a folder input counts with the scan
/// files in it, as `folder_inputs` lists them) and no two are the same file. `outputs`
/// pairs each path with the flag that gave it, for the message. Devices and FIFOs
/// (written through) may repeat.
pub fn check_outputs(outputs: &[(&str, &Path)], inputs: &[&Path]) -> Result<()> {
    let mut input_keys = Vec::new();
    for i in inputs {
        let Ok(m) = std::fs::metadata(i) else {
            continue;
        };
        input_keys.push((key_of_existing(&m, i), i.to_path_buf()));
        if m.is_dir() {
            folder_inputs(i, 1, &mut input_keys);
        }
    }
    let mut seen: Vec<(FileKey, &str, &Path)> = Vec::new();
    for &(flag, path) in outputs {
        check_writable(path)?;
        let Destination::Rename(target) = destination(path)? else {
            continue;
        };
        let key = output_key(&target);
        if let Some((_, input)) = input_keys.iter().find(|(k, _)| *k == key) {
            return Err(Error::Usage(format!(
                "{flag} {}: is also the input {}; writing it would destroy the input",
                path.display(),
                input.display()
            )));
        }
        if let Some((_, other, p)) = seen.iter().find(|(k, _, _)| *k == key) {
            return Err(Error::Usage(format!(
                "{flag} {} and {other} {} are the same file; give each output a file of its own",
                path.display(),
                p.display()
            )));
        }
        seen.push((key, flag, path));
    }
    Ok(())
}

/// Checks that `path` can be written: its folder exists and it is not a folder. For
/// commands with several outputs, before any is written.
pub fn check_writable(path: &Path) -> Result<()> {
    match destination(path)? {
        Destination::Rename(target) => {
            let dir = folder_of(&target);
            match std::fs::metadata(dir) {
                Ok(m) if m.is_dir() => Ok(()),
                Ok(_) => Err(Error::io(
                    path,
                    std::io::Error::new(
                        std::io::ErrorKind::NotADirectory,
                        format!("{} is not a folder", dir.display()),
                    ),
                )),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(Error::io(
                    path,
                    std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        format!(
                            "cannot write the output: folder {} does not exist",
                            dir.display()
                        ),
                    ),
                )),
                Err(e) => Err(Error::io(path, e)),
            }
        }
        Destination::WriteThrough(_) => Ok(()),
    }
}

fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// A temporary file for `path`: in the destination's folder (so the final rename stays
/// on one file system), or in the system's temporary folder when `path` is a device or
/// FIFO. Finish it with [`publish`]; it is removed if dropped unpublished.
pub fn temp_beside(path: &Path) -> Result<PendingFile> {
    let dest = destination(path)?;
    let (dir, name) = match &dest {
        Destination::Rename(t) => (folder_of(t).to_path_buf(), t.file_name()),
        Destination::WriteThrough(t) => (std::env::temp_dir(), t.file_name()),
    };
    let name = name.map_or("output".into(), |n| n.to_string_lossy().into_owned());
    let tmp = tempfile::Builder::new()
        .prefix(&format!("{name}.trunkline-partial-"))
        .suffix("")
        .tempfile_in(&dir)
        .map_err(|e| Error::io(path, without_temp_path(e)))?;
    pending().insert(tmp.path().to_path_buf());
    Ok(PendingFile {
        tmp: Some(tmp),
        dest,
    })
}

/// Gives a finished temporary file the usual permissions (0644; tempfile creates 0600)
/// and puts it in place of `path` (renamed onto a file, copied into a device or FIFO).
pub fn publish(mut tmp: PendingFile, path: &Path) -> Result<()> {
    match tmp.dest.clone() {
        Destination::Rename(target) => {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644))
                    .map_err(|e| Error::io(path, e))?;
            }
            let file = tmp.tmp.take().expect("a pending file is unpublished");
            pending().remove(file.path());
            file.persist(&target)
                .map_err(|e| Error::io(path, without_temp_path(e.error)))?;
        }
        Destination::WriteThrough(target) => {
            let mut src = tmp.reopen().map_err(|e| Error::io(path, e))?;
            let mut out = std::fs::OpenOptions::new()
                .write(true)
                .open(&target)
                .map_err(|e| Error::io(path, e))?;
            std::io::copy(&mut src, &mut out).map_err(|e| Error::io(path, e))?;
            out.flush().map_err(|e| Error::io(path, e))?;
        }
    }
    Ok(())
}

/// The cause of an error of `tempfile`, without the temporary path it appends (errors
/// name the destination instead).
fn without_temp_path(e: std::io::Error) -> std::io::Error {
    if e.raw_os_error().is_some() || e.get_ref().is_none() {
        return e;
    }
    let kind = e.kind();
    let text = e.to_string();
    let text = text.rsplit_once(" at path ").map_or(&text[..], |(t, _)| t);
    // "Permission denied (os error 13)": the OS error itself.
    let code = text
        .rsplit_once("(os error ")
        .and_then(|(_, c)| c.strip_suffix(')'))
        .and_then(|c| c.parse::<i32>().ok());
    match code {
        Some(code) => std::io::Error::from_raw_os_error(code),
        None => std::io::Error::new(kind, text.to_string()),
    }
}

/// Maps an `std::io::Error` raised while writing `path`.
pub fn write_err(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::io(path, e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_body_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        let r = write_atomic(&p, |w| {
            w.write_all(b"half").map_err(write_err(&p))?;
            Err(Error::Input("boom".into()))
        });
        assert!(r.is_err());
        assert!(!p.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_atomic(&p, |w| w.write_all(b"ok").map_err(write_err(&p))).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"ok");
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_is_followed_and_kept() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("real.json");
        std::fs::write(&target, b"old").unwrap();
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink("real.json", &link).unwrap();
        write_atomic(&link, |w| w.write_all(b"new").map_err(write_err(&link))).unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        // A dangling link creates the file it names.
        let dangling = dir.path().join("dangling.json");
        std::os::unix::fs::symlink("made.json", &dangling).unwrap();
        write_atomic(&dangling, |w| {
            w.write_all(b"x").map_err(write_err(&dangling))
        })
        .unwrap();
        assert_eq!(std::fs::read(dir.path().join("made.json")).unwrap(), b"x");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 4);
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_written_through_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if !made.is_ok_and(|s| s.success()) {
            eprintln!("SKIPPED: mkfifo is not available");
            return;
        }
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(fifo).unwrap())
        };
        write_atomic(&fifo, |w| w.write_all(b"through").map_err(write_err(&fifo))).unwrap();
        assert_eq!(reader.join().unwrap(), b"through");
        let t = std::fs::symlink_metadata(&fifo).unwrap().file_type();
        assert!(t.is_fifo(), "the FIFO must stay a FIFO");
    }

    #[test]
    fn temp_files_are_named_after_their_output_and_removed_on_interrupt() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("trunks.json");
        let tmp = temp_beside(&p).unwrap();
        let name = tmp
            .path()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert!(name.starts_with("trunks.json.trunkline-partial-"), "{name}");
        // What a signal handler does: the pending file goes, the output never appears.
        remove_pending();
        assert!(!tmp.path().exists());
        assert!(publish(tmp, &p).is_err());
        assert!(!p.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn outputs_must_differ_from_inputs_and_each_other() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let scan = d.join("a.las");
        std::fs::write(&scan, b"scan").unwrap();
        std::fs::write(d.join("r.html"), b"old report").unwrap();
        let out = d.join("o.json");
        assert!(check_outputs(&[("-o", &out)], &[&scan]).is_ok());
        let e = check_outputs(&[("-o", &scan)], &[&scan]).unwrap_err();
        assert!(matches!(e, Error::Usage(_)), "{e}");
        // Spelt differently, not yet existing: still one file.
        let other = d.join(".").join("o.json");
        let e = check_outputs(&[("-o", &out), ("--json", &other)], &[]).unwrap_err();
        assert!(e.to_string().contains("same file"), "{e}");
        // A folder input: its scans are inputs, an old report in it is not.
        assert!(check_outputs(&[("-o", &d.join("r.html"))], &[d]).is_ok());
        assert!(check_outputs(&[("-o", &scan)], &[d]).is_err());
        // Devices may repeat.
        let null = Path::new("/dev/null");
        if null.exists() {
            assert!(check_outputs(&[("-o", null), ("--json", null)], &[]).is_ok());
        }
    }

    #[test]
    fn a_folder_or_a_missing_folder_is_not_writable() {
        let dir = tempfile::tempdir().unwrap();
        assert!(check_writable(&dir.path().join("a.json")).is_ok());
        assert!(check_writable(dir.path()).is_err());
        assert!(check_writable(&dir.path().join("nodir/a.json")).is_err());
        assert!(write_atomic(dir.path(), |_| Ok(())).is_err());
    }
}
