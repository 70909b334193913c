//! The byte format of a serialised FMU state (`fmi2SerializeFMUstate`).
//!
//! ```text
//! "SHOALFMU"          8 bytes magic
//! version             u16 LE (currently 1)
//! guid length, guid   u16 LE + UTF-8 bytes: the instance's interface
//! payload length      u64 LE
//! payload             postcard encoding of the instance core (lifecycle, time, values, model)
//! checksum            u64 LE, FNV-1a of every byte before it
//! ```
//! A truncated, foreign, corrupted or other-interface buffer is refused with a message saying
//! which check failed.

use crate::hash::fnv1a64;
use crate::model::Model;
use crate::snapshot::Core;

const MAGIC: &[u8; 8] = b"SHOALFMU";
const VERSION: u16 = 1;

pub fn encode<M: Model>(guid: &str, core: &Core<M>) -> Result<Vec<u8>, String> {
    let payload =
        postcard::to_allocvec(core).map_err(|e| format!("cannot encode the state: {e}"))?;
    let guid_len = u16::try_from(guid.len()).map_err(|_| "GUID too long".to_owned())?;
    let mut out = Vec::with_capacity(payload.len() + guid.len() + 36);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&guid_len.to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let sum = fnv1a64(0, &out);
    out.extend_from_slice(&sum.to_le_bytes());
    Ok(out)
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(format!(
                "truncated FMU state: {} bytes, the {what} needs {n} more at offset {}",
                self.bytes.len(),
                self.at
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
}

pub fn decode<M: Model>(guid: &str, bytes: &[u8]) -> Result<Core<M>, String> {
    let mut r = Reader { bytes, at: 0 };
    if r.take(8, "magic")? != MAGIC {
        return Err("not a shoal FMU state (wrong magic bytes)".into());
    }
    let version = u16::from_le_bytes(r.take(2, "version")?.try_into().unwrap_or_default());
    if version != VERSION {
        return Err(format!(
            "FMU state format version {version}; this binary reads version {VERSION}"
        ));
    }
    let glen = u16::from_le_bytes(r.take(2, "GUID length")?.try_into().unwrap_or_default());
    let theirs = r.take(usize::from(glen), "GUID")?;
    if theirs != guid.as_bytes() {
        return Err(format!(
            "the FMU state belongs to GUID {}, this instance is {guid}",
            String::from_utf8_lossy(theirs)
        ));
    }
    let plen = u64::from_le_bytes(r.take(8, "payload length")?.try_into().unwrap_or_default());
    let plen = usize::try_from(plen).map_err(|_| "payload length overflows".to_owned())?;
    let payload = r.take(plen, "payload")?;
    let body_end = r.at;
    let sum = u64::from_le_bytes(r.take(8, "checksum")?.try_into().unwrap_or_default());
    if r.at != bytes.len() {
        return Err(format!(
            "{} trailing bytes after the FMU state",
            bytes.len() - r.at
        ));
    }
    if fnv1a64(0, &bytes[..body_end]) != sum {
        return Err("FMU state checksum mismatch: the buffer is corrupted".into());
    }
    postcard::from_bytes(payload).map_err(|e| format!("cannot decode the FMU state: {e}"))
}
