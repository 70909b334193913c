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

/// A state that cannot be serialised, or a buffer `fmi2DeSerializeFMUstate` refuses: which check
/// failed, with the sizes, offsets and values it compared.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    /// postcard could not encode the core.
    #[error("cannot encode the state: {0}")]
    Encode(postcard::Error),
    /// A GUID longer than the format's u16 length.
    #[error("GUID too long")]
    GuidTooLong {
        /// Its length (bytes).
        len: usize,
    },
    /// The buffer ends before a field.
    #[error("truncated FMU state: {len} bytes, the {what} needs {need} more at offset {at}")]
    Truncated {
        /// The buffer's length (bytes).
        len: usize,
        /// The field.
        what: &'static str,
        /// Its length (bytes).
        need: usize,
        /// Where it starts.
        at: usize,
    },
    /// Not this format's magic bytes.
    #[error("not a shoal FMU state (wrong magic bytes)")]
    Magic,
    /// Another version of the format.
    #[error("FMU state format version {version}; this binary reads version {VERSION}")]
    Version {
        /// The buffer's version.
        version: u16,
    },
    /// A state of another interface.
    #[error("the FMU state belongs to GUID {theirs}, this instance is {ours}")]
    Guid {
        /// The buffer's GUID.
        theirs: String,
        /// This instance's.
        ours: String,
    },
    /// A payload length beyond this platform's memory.
    #[error("payload length overflows")]
    PayloadLength {
        /// The declared length (bytes).
        len: u64,
    },
    /// Bytes after the checksum.
    #[error("{bytes} trailing bytes after the FMU state")]
    Trailing {
        /// How many.
        bytes: usize,
    },
    /// The checksum does not match.
    #[error("FMU state checksum mismatch: the buffer is corrupted")]
    Checksum,
    /// postcard could not decode the payload.
    #[error("cannot decode the FMU state: {0}")]
    Decode(postcard::Error),
    /// A state in a lifecycle state `GetFMUstate` refuses.
    #[error(
        "the FMU state is in state {state}, where {get} is refused: it was not taken from an instance (corrupted or crafted)"
    )]
    Lifecycle {
        /// The state's lifecycle state, as the standard names it.
        state: &'static str,
        /// The getter's C name.
        get: String,
    },
    /// Value counts of another interface.
    #[error(
        "the FMU state holds {theirs:?} (Real, Integer, Boolean, String) values, this FMU has {ours:?}"
    )]
    Counts {
        /// The state's counts.
        theirs: [usize; 4],
        /// This FMU's.
        ours: [usize; 4],
    },
    /// A time that is not finite.
    #[error("the FMU state's time {time} s or stop time {stop_time:?} s is not finite")]
    Time {
        /// The time (s).
        time: f64,
        /// The stop time (s).
        stop_time: Option<f64>,
    },
    /// A parameter or input that its setter would refuse.
    #[error("the FMU state's \"{variable}\": {source}")]
    Value {
        /// The variable.
        variable: String,
        /// Why.
        source: crate::table::ValueError,
    },
    /// The model's own check of the state.
    #[error("{message}")]
    Model {
        /// The model's message.
        message: String,
    },
}

pub fn encode<M: Model>(guid: &str, core: &Core<M>) -> Result<Vec<u8>, StateError> {
    let payload = postcard::to_allocvec(core).map_err(StateError::Encode)?;
    let guid_len =
        u16::try_from(guid.len()).map_err(|_| StateError::GuidTooLong { len: guid.len() })?;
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
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], StateError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(StateError::Truncated {
                len: self.bytes.len(),
                what,
                need: n,
                at: self.at,
            });
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
}

pub fn decode<M: Model>(guid: &str, bytes: &[u8]) -> Result<Core<M>, StateError> {
    let mut r = Reader { bytes, at: 0 };
    if r.take(8, "magic")? != MAGIC {
        return Err(StateError::Magic);
    }
    let version = u16::from_le_bytes(r.take(2, "version")?.try_into().unwrap_or_default());
    if version != VERSION {
        return Err(StateError::Version { version });
    }
    let glen = u16::from_le_bytes(r.take(2, "GUID length")?.try_into().unwrap_or_default());
    let theirs = r.take(usize::from(glen), "GUID")?;
    if theirs != guid.as_bytes() {
        return Err(StateError::Guid {
            theirs: String::from_utf8_lossy(theirs).into_owned(),
            ours: guid.to_owned(),
        });
    }
    let plen = u64::from_le_bytes(r.take(8, "payload length")?.try_into().unwrap_or_default());
    let plen = usize::try_from(plen).map_err(|_| StateError::PayloadLength { len: plen })?;
    let payload = r.take(plen, "payload")?;
    let body_end = r.at;
    let sum = u64::from_le_bytes(r.take(8, "checksum")?.try_into().unwrap_or_default());
    if r.at != bytes.len() {
        return Err(StateError::Trailing {
            bytes: bytes.len() - r.at,
        });
    }
    if fnv1a64(0, &bytes[..body_end]) != sum {
        return Err(StateError::Checksum);
    }
    postcard::from_bytes(payload).map_err(StateError::Decode)
}
