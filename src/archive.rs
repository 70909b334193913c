//! The one reader of FMU archives: `check`, `simulate` and the FMU fit check all unpack and
//! read through it, so they judge an archive the same way.
//!
//! An FMU comes from anywhere, so nothing in it is trusted: entry names must stay inside the
//! folder (no absolute path, no `..`, no drive letter, no backslash), symlinks are refused, and
//! the number of entries, each entry's size and the total are limited while the bytes stream
//! (a zip header's declared size may lie, so the bytes are counted, not the header believed).

use std::fs::File;
use std::io::{Read, Write};
use std::path::{Component, Path, PathBuf};

/// Most entries an FMU may hold (shoal's own have four or five).
pub const MAX_ENTRIES: usize = 10_000;
/// Largest single entry [bytes]: the modelDescription.xml of a 100,000-agent flock.fmu is
/// about 0.7 GiB.
pub const MAX_ENTRY_BYTES: u64 = 1 << 30;
/// Largest total of all entries [bytes].
pub const MAX_TOTAL_BYTES: u64 = 2 << 30;
/// Largest modelDescription.xml [bytes], checked before it is parsed.
pub const MAX_XML_BYTES: u64 = MAX_ENTRY_BYTES;
/// Largest `resources/config.json` [bytes] the fit check reads.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

pub const MODEL_DESCRIPTION: &str = "modelDescription.xml";

/// An FMU archive that cannot be opened or unpacked, or an entry refused: the archive, the
/// entry and the bound or rule it breaks.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    /// The file cannot be opened.
    #[error("{}: cannot open: {source}", path.display())]
    Open {
        /// The archive.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a zip archive.
    #[error("{}: not a zip archive: {source}", path.display())]
    NotZip {
        /// The archive.
        path: PathBuf,
        /// The zip reader's reason.
        source: zip::result::ZipError,
    },
    /// More entries than [`MAX_ENTRIES`].
    #[error("{}: {entries} entries, more than the {MAX_ENTRIES} an FMU may hold", path.display())]
    TooManyEntries {
        /// The archive.
        path: PathBuf,
        /// Its number of entries.
        entries: usize,
    },
    /// No temporary folder to unpack into.
    #[error("{}: cannot create a temporary folder: {source}", path.display())]
    TempDir {
        /// The archive.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An entry the zip reader cannot read by its index.
    #[error("{}: entry {index}: {source}", path.display())]
    Index {
        /// The archive.
        path: PathBuf,
        /// The entry's index.
        index: usize,
        /// The zip reader's reason.
        source: zip::result::ZipError,
    },
    /// An entry refused or unreadable.
    #[error("{}: entry {name:?}: {problem}", path.display())]
    Entry {
        /// The archive.
        path: PathBuf,
        /// The entry's name.
        name: String,
        /// What is wrong with it.
        problem: EntryProblem,
    },
    /// No `modelDescription.xml` at the root.
    #[error("{}: the archive has no modelDescription.xml", path.display())]
    NoModelDescription {
        /// The archive.
        path: PathBuf,
    },
    /// `modelDescription.xml` unpacked but unreadable (not UTF-8, say).
    #[error("{}: modelDescription.xml: {source}", path.display())]
    ModelDescription {
        /// The archive.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// What is wrong with one entry of an archive ([`ArchiveError::Entry`]).
#[derive(Debug, thiserror::Error)]
pub enum EntryProblem {
    /// A symbolic link.
    #[error("is a symbolic link; an FMU holds plain files only")]
    Symlink,
    /// A backslash in the name.
    #[error("contains a backslash; FMU paths use forward slashes")]
    Backslash,
    /// A NUL in the name.
    #[error("contains a NUL character")]
    Nul,
    /// A colon in a path component.
    #[error("contains a drive letter or colon")]
    Colon,
    /// An absolute path.
    #[error("is an absolute path; FMU paths are relative")]
    Absolute,
    /// A `..` component.
    #[error("contains `..`; FMU paths stay inside the archive")]
    ParentDir,
    /// An empty name.
    #[error("has an empty path")]
    Empty,
    /// A declared size above the bound.
    #[error(
        "declares {declared} bytes ({} MiB), more than the {cap} bytes ({} MiB) allowed \
         (per entry {MAX_ENTRY_BYTES}, modelDescription.xml {MAX_XML_BYTES}, all entries {MAX_TOTAL_BYTES})",
        declared >> 20,
        cap >> 20
    )]
    TooLarge {
        /// The size its header declares (bytes).
        declared: u64,
        /// The bound (bytes).
        cap: u64,
    },
    /// More bytes than its header declares.
    #[error("holds more than the {limit} bytes its header declares")]
    LongerThanDeclared {
        /// The declared size (bytes).
        limit: u64,
    },
    /// A read failed.
    #[error("cannot read: {0}")]
    Read(std::io::Error),
    /// A write failed.
    #[error("cannot write: {0}")]
    Write(std::io::Error),
    /// Unpacking (creating a folder or file, setting permissions) failed.
    #[error("cannot unpack: {0}")]
    Unpack(std::io::Error),
    /// The zip reader refuses the entry.
    #[error("{0}")]
    Zip(zip::result::ZipError),
}

/// An FMU unpacked into its own temporary folder (removed on drop).
pub struct Unpacked {
    pub dir: tempfile::TempDir,
    /// modelDescription.xml, at most [`MAX_XML_BYTES`].
    pub xml: String,
}

/// An opened FMU whose entry names all passed the rules.
pub struct Archive {
    path: PathBuf,
    zip: zip::ZipArchive<File>,
}

impl Archive {
    pub fn open(path: &Path) -> Result<Self, ArchiveError> {
        let file = crate::regular_file::open(path).map_err(|source| ArchiveError::Open {
            path: path.to_owned(),
            source,
        })?;
        let zip = zip::ZipArchive::new(file).map_err(|source| ArchiveError::NotZip {
            path: path.to_owned(),
            source,
        })?;
        let archive = Archive {
            path: path.to_owned(),
            zip,
        };
        if archive.zip.len() > MAX_ENTRIES {
            return Err(ArchiveError::TooManyEntries {
                path: archive.path,
                entries: archive.zip.len(),
            });
        }
        Ok(archive)
    }

    fn entry_error(&self, name: &str) -> impl FnOnce(EntryProblem) -> ArchiveError + use<> {
        let (path, name) = (self.path.clone(), name.to_owned());
        move |problem| ArchiveError::Entry {
            path,
            name,
            problem,
        }
    }

    /// Unpacks every entry into a new temporary folder, enforcing all the rules, and reads
    /// modelDescription.xml from it.
    pub fn unpack(&mut self) -> Result<Unpacked, ArchiveError> {
        let dir = tempfile::Builder::new()
            .prefix("fmi-rs")
            .tempdir()
            .map_err(|source| ArchiveError::TempDir {
                path: self.path.clone(),
                source,
            })?;
        let mut total = 0u64;
        for i in 0..self.zip.len() {
            let mut entry = self.zip.by_index(i).map_err(|source| ArchiveError::Index {
                path: self.path.clone(),
                index: i,
                source,
            })?;
            // (zip decodes names, UTF-8 or CP437, when it reads the central directory.)
            let name = entry.name().to_owned();
            let bad = |problem| ArchiveError::Entry {
                path: self.path.clone(),
                name: name.clone(),
                problem,
            };
            let rel = safe_name(&name, entry.is_symlink()).map_err(bad)?;
            let target = dir.path().join(&rel);
            let io = |e: std::io::Error| bad(EntryProblem::Unpack(e));
            if entry.is_dir() {
                std::fs::create_dir_all(&target).map_err(io)?;
                continue;
            }
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent).map_err(io)?;
            }
            let limit =
                declared_limit(&name, entry.size(), MAX_TOTAL_BYTES - total).map_err(bad)?;
            let mut out = File::create(&target).map_err(io)?;
            total += copy_limited(&mut entry, &mut out, limit).map_err(bad)?;
            #[cfg(unix)]
            if let Some(mode) = entry.unix_mode() {
                use std::os::unix::fs::PermissionsExt;
                // Only the permission bits: no setuid, setgid or sticky bit from an archive.
                let perm = std::fs::Permissions::from_mode(mode & 0o755 | 0o600);
                std::fs::set_permissions(&target, perm).map_err(io)?;
            }
        }
        let xml_path = dir.path().join(MODEL_DESCRIPTION);
        if !xml_path.is_file() {
            return Err(ArchiveError::NoModelDescription {
                path: self.path.clone(),
            });
        }
        let xml = std::fs::read_to_string(&xml_path).map_err(|source| {
            ArchiveError::ModelDescription {
                path: self.path.clone(),
                source,
            }
        })?;
        Ok(Unpacked { dir, xml })
    }

    /// Reads one entry (at most `limit` bytes), without unpacking the rest; `None` when the
    /// archive has no entry of that name.
    pub fn read(&mut self, name: &str, limit: u64) -> Result<Option<Vec<u8>>, ArchiveError> {
        let bad = self.entry_error(name);
        let Some(mut entry) = self.entry(name)? else {
            return Ok(None);
        };
        let mut bytes = Vec::new();
        declared_limit(name, entry.size(), limit)
            .and_then(|limit| copy_limited(&mut entry, &mut bytes, limit))
            .map_err(bad)?;
        Ok(Some(bytes))
    }

    /// The first `n` bytes of an entry (all of it if it is shorter), without inflating the
    /// rest: a look at the head of modelDescription.xml. `None` when there is no such entry.
    pub fn read_prefix(&mut self, name: &str, n: u64) -> Result<Option<Vec<u8>>, ArchiveError> {
        let bad = self.entry_error(name);
        let Some(entry) = self.entry(name)? else {
            return Ok(None);
        };
        let mut bytes = Vec::new();
        entry
            .take(n)
            .read_to_end(&mut bytes)
            .map_err(|e| bad(EntryProblem::Read(e)))?;
        Ok(Some(bytes))
    }

    /// The size an entry's header declares [bytes], which [`read`](Self::read) does not
    /// trust (it counts); `None` when the archive has no such entry.
    pub fn declared_size(&mut self, name: &str) -> Option<u64> {
        self.zip.by_name(name).ok().map(|e| e.size())
    }

    /// The entry called `name`, if its name passes the rules; `None` when there is none.
    fn entry(&mut self, name: &str) -> Result<Option<zip::read::ZipFile<'_, File>>, ArchiveError> {
        let bad = self.entry_error(name);
        let entry = match self.zip.by_name(name) {
            Ok(e) => e,
            Err(zip::result::ZipError::FileNotFound) => return Ok(None),
            Err(e) => return Err(bad(EntryProblem::Zip(e))),
        };
        if let Err(problem) = safe_name(name, entry.is_symlink()) {
            return Err(bad(problem));
        }
        Ok(Some(entry))
    }
}

/// How many bytes an entry may stream: what its header declares, if that is within the limits
/// (an honest header is believed when it says "too big"; a dishonest one is caught by counting).
fn declared_limit(name: &str, declared: u64, room: u64) -> Result<u64, EntryProblem> {
    let cap = if name == MODEL_DESCRIPTION {
        MAX_XML_BYTES
    } else {
        MAX_ENTRY_BYTES
    }
    .min(room);
    if declared > cap {
        return Err(EntryProblem::TooLarge { declared, cap });
    }
    Ok(declared)
}

/// The entry's path relative to the unpack folder, or why it is refused.
fn safe_name(name: &str, symlink: bool) -> Result<PathBuf, EntryProblem> {
    if symlink {
        return Err(EntryProblem::Symlink);
    }
    if name.contains('\\') {
        return Err(EntryProblem::Backslash);
    }
    if name.contains('\0') {
        return Err(EntryProblem::Nul);
    }
    let mut rel = PathBuf::new();
    for c in Path::new(name).components() {
        match c {
            Component::Normal(part) => {
                if part.to_string_lossy().contains(':') {
                    return Err(EntryProblem::Colon);
                }
                rel.push(part);
            }
            Component::CurDir => {}
            Component::RootDir | Component::Prefix(_) => {
                return Err(EntryProblem::Absolute);
            }
            Component::ParentDir => {
                return Err(EntryProblem::ParentDir);
            }
        }
    }
    if rel.as_os_str().is_empty() {
        return Err(EntryProblem::Empty);
    }
    Ok(rel)
}

/// Copies at most `limit` bytes; more is an error. The bytes are counted as they stream, so a
/// header that declares fewer than the entry holds does not get past the limit.
fn copy_limited(
    from: &mut impl Read,
    to: &mut impl Write,
    limit: u64,
) -> Result<u64, EntryProblem> {
    let mut buf = vec![0u8; 64 * 1024];
    let mut copied = 0u64;
    loop {
        let n = from.read(&mut buf).map_err(EntryProblem::Read)?;
        if n == 0 {
            return Ok(copied);
        }
        copied += n as u64;
        if copied > limit {
            return Err(EntryProblem::LongerThanDeclared { limit });
        }
        to.write_all(&buf[..n]).map_err(EntryProblem::Write)?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_that_leave_the_folder_are_refused() {
        for bad in ["/etc/passwd", "../x", "a/../../x", "a\\b", "C:/x", ""] {
            assert!(safe_name(bad, false).is_err(), "{bad:?}");
        }
        assert!(safe_name("resources/link", true).is_err());
        assert_eq!(
            safe_name("./resources/config.json", false).unwrap(),
            PathBuf::from("resources/config.json")
        );
    }

    #[test]
    fn copy_stops_past_the_limit() {
        let mut sink = Vec::new();
        let e = copy_limited(&mut std::io::repeat(0).take(1 << 20), &mut sink, 1000).unwrap_err();
        assert!(matches!(
            e,
            EntryProblem::LongerThanDeclared { limit: 1000 }
        ));
        assert!(
            e.to_string().contains("1000 bytes its header declares"),
            "{e}"
        );
        assert!(sink.len() <= 1000 + 64 * 1024);
        let mut sink = Vec::new();
        assert_eq!(
            copy_limited(&mut &[1u8; 1000][..], &mut sink, 1000).unwrap(),
            1000
        );
    }
}
