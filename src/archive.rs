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
    pub fn open(path: &Path) -> Result<Self, String> {
        let file = crate::regular_file::open(path)
            .map_err(|e| format!("{}: cannot open: {e}", path.display()))?;
        let zip = zip::ZipArchive::new(file)
            .map_err(|e| format!("{}: not a zip archive: {e}", path.display()))?;
        let archive = Archive {
            path: path.to_owned(),
            zip,
        };
        if archive.zip.len() > MAX_ENTRIES {
            return Err(archive.bad(format!(
                "{} entries, more than the {MAX_ENTRIES} an FMU may hold",
                archive.zip.len()
            )));
        }
        Ok(archive)
    }

    fn bad(&self, why: String) -> String {
        format!("{}: {why}", self.path.display())
    }

    /// Unpacks every entry into a new temporary folder, enforcing all the rules, and reads
    /// modelDescription.xml from it.
    pub fn unpack(&mut self) -> Result<Unpacked, String> {
        let dir = tempfile::Builder::new()
            .prefix("fmi-rs")
            .tempdir()
            .map_err(|e| self.bad(format!("cannot create a temporary folder: {e}")))?;
        let mut total = 0u64;
        for i in 0..self.zip.len() {
            let mut entry = self
                .zip
                .by_index(i)
                .map_err(|e| format!("{}: entry {i}: {e}", self.path.display()))?;
            // (zip decodes names, UTF-8 or CP437, when it reads the central directory.)
            let name = entry.name().to_owned();
            let rel = safe_name(&name, entry.is_symlink())
                .map_err(|why| format!("{}: entry {name:?}: {why}", self.path.display()))?;
            let target = dir.path().join(&rel);
            let io = |e: std::io::Error| {
                format!(
                    "{}: entry {name:?}: cannot unpack: {e}",
                    self.path.display()
                )
            };
            if entry.is_dir() {
                std::fs::create_dir_all(&target).map_err(io)?;
                continue;
            }
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent).map_err(io)?;
            }
            let limit = declared_limit(&name, entry.size(), MAX_TOTAL_BYTES - total)
                .map_err(|why| format!("{}: entry {name:?}: {why}", self.path.display()))?;
            let mut out = File::create(&target).map_err(io)?;
            total += copy_limited(&mut entry, &mut out, limit)
                .map_err(|why| format!("{}: entry {name:?}: {why}", self.path.display()))?;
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
            return Err(self.bad("the archive has no modelDescription.xml".into()));
        }
        let xml = std::fs::read_to_string(&xml_path)
            .map_err(|e| self.bad(format!("modelDescription.xml: {e}")))?;
        Ok(Unpacked { dir, xml })
    }

    /// Reads one entry (at most `limit` bytes), without unpacking the rest; `None` when the
    /// archive has no entry of that name.
    pub fn read(&mut self, name: &str, limit: u64) -> Result<Option<Vec<u8>>, String> {
        let path = self.path.display().to_string();
        let Some(mut entry) = self.entry(name)? else {
            return Ok(None);
        };
        let limit = declared_limit(name, entry.size(), limit)
            .map_err(|why| format!("{path}: entry {name:?}: {why}"))?;
        let mut bytes = Vec::new();
        copy_limited(&mut entry, &mut bytes, limit)
            .map_err(|why| format!("{path}: entry {name:?}: {why}"))?;
        Ok(Some(bytes))
    }

    /// The first `n` bytes of an entry (all of it if it is shorter), without inflating the
    /// rest: a look at the head of modelDescription.xml. `None` when there is no such entry.
    pub fn read_prefix(&mut self, name: &str, n: u64) -> Result<Option<Vec<u8>>, String> {
        let path = self.path.display().to_string();
        let Some(entry) = self.entry(name)? else {
            return Ok(None);
        };
        let mut bytes = Vec::new();
        entry
            .take(n)
            .read_to_end(&mut bytes)
            .map_err(|e| format!("{path}: entry {name:?}: cannot read: {e}"))?;
        Ok(Some(bytes))
    }

    /// The size an entry's header declares [bytes], which [`read`](Self::read) does not
    /// trust (it counts); `None` when the archive has no such entry.
    pub fn declared_size(&mut self, name: &str) -> Option<u64> {
        self.zip.by_name(name).ok().map(|e| e.size())
    }

    /// The entry called `name`, if its name passes the rules; `None` when there is none.
    fn entry(&mut self, name: &str) -> Result<Option<zip::read::ZipFile<'_, File>>, String> {
        let path = self.path.display().to_string();
        let entry = match self.zip.by_name(name) {
            Ok(e) => e,
            Err(zip::result::ZipError::FileNotFound) => return Ok(None),
            Err(e) => return Err(format!("{path}: entry {name:?}: {e}")),
        };
        safe_name(name, entry.is_symlink())
            .map_err(|why| format!("{path}: entry {name:?}: {why}"))?;
        Ok(Some(entry))
    }
}

/// How many bytes an entry may stream: what its header declares, if that is within the limits
/// (an honest header is believed when it says "too big"; a dishonest one is caught by counting).
fn declared_limit(name: &str, declared: u64, room: u64) -> Result<u64, String> {
    let cap = if name == MODEL_DESCRIPTION {
        MAX_XML_BYTES
    } else {
        MAX_ENTRY_BYTES
    }
    .min(room);
    if declared > cap {
        return Err(format!(
            "declares {declared} bytes ({} MiB), more than the {cap} bytes ({} MiB) allowed \
             (per entry {MAX_ENTRY_BYTES}, modelDescription.xml {MAX_XML_BYTES}, all entries {MAX_TOTAL_BYTES})",
            declared >> 20,
            cap >> 20
        ));
    }
    Ok(declared)
}

/// The entry's path relative to the unpack folder, or why it is refused.
fn safe_name(name: &str, symlink: bool) -> Result<PathBuf, String> {
    if symlink {
        return Err("is a symbolic link; an FMU holds plain files only".into());
    }
    if name.contains('\\') {
        return Err("contains a backslash; FMU paths use forward slashes".into());
    }
    if name.contains('\0') {
        return Err("contains a NUL character".into());
    }
    let mut rel = PathBuf::new();
    for c in Path::new(name).components() {
        match c {
            Component::Normal(part) => {
                if part.to_string_lossy().contains(':') {
                    return Err("contains a drive letter or colon".into());
                }
                rel.push(part);
            }
            Component::CurDir => {}
            Component::RootDir | Component::Prefix(_) => {
                return Err("is an absolute path; FMU paths are relative".into());
            }
            Component::ParentDir => {
                return Err("contains `..`; FMU paths stay inside the archive".into());
            }
        }
    }
    if rel.as_os_str().is_empty() {
        return Err("has an empty path".into());
    }
    Ok(rel)
}

/// Copies at most `limit` bytes; more is an error. The bytes are counted as they stream, so a
/// header that declares fewer than the entry holds does not get past the limit.
fn copy_limited(from: &mut impl Read, to: &mut impl Write, limit: u64) -> Result<u64, String> {
    let mut buf = vec![0u8; 64 * 1024];
    let mut copied = 0u64;
    loop {
        let n = from
            .read(&mut buf)
            .map_err(|e| format!("cannot read: {e}"))?;
        if n == 0 {
            return Ok(copied);
        }
        copied += n as u64;
        if copied > limit {
            return Err(format!(
                "holds more than the {limit} bytes its header declares"
            ));
        }
        to.write_all(&buf[..n])
            .map_err(|e| format!("cannot write: {e}"))?;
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
        assert!(e.contains("1000 bytes its header declares"), "{e}");
        assert!(sink.len() <= 1000 + 64 * 1024);
        let mut sink = Vec::new();
        assert_eq!(
            copy_limited(&mut &[1u8; 1000][..], &mut sink, 1000).unwrap(),
            1000
        );
    }
}
