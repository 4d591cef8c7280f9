//! How the project writes files so that none is ever half-written or silently damaged.
//!
//! - [`write_atomic`]: every file is written beside its destination, flushed to disk, then
//!   renamed over it, and the directory entry flushed too: a kill or a power loss leaves
//!   either the old file or the new one, never a mix.
//! - [`seal`] / [`unseal`]: a checkpoint's bytes behind a header (magic, envelope version,
//!   payload length, checksum). Opening one checks all of it before a byte of the payload is
//!   parsed, so any damaged, cut or extended file is refused instead of resumed from.
//!
//! The checksum is FNV-1a over 64-bit little-endian words (the last word zero-padded), then
//! over the length. Each step (xor with a word, times an odd constant mod 2^64) is a
//! bijection of the running state, so a change confined to one word (any single-byte
//! damage) always changes the result; other damage goes unnoticed with probability about
//! 2^-64. Word-wise it runs at memory speed on the 100-200 MB checkpoints of long runs.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The first bytes of a sealed checkpoint. The first byte is not a valid start of the older
/// unsealed checkpoints (a postcard string of length 17, "hyar-checkpoint-N").
pub const MAGIC: [u8; 8] = *b"\x89HYARCK\n";
/// The envelope's layout version (the payload carries its own format name).
pub const VERSION: u32 = 1;
/// Bytes before the payload: magic, version, payload length, checksum.
pub const HEADER_LEN: usize = 8 + 4 + 8 + 8;

/// Why a sealed file could not be opened.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SealError {
    /// Shorter than the header.
    #[error("{0} bytes, shorter than the {HEADER_LEN}-byte header: the file was cut")]
    Short(usize),
    /// The magic bytes are not there.
    #[error("it does not start with a hyar checkpoint header")]
    NotSealed,
    /// An envelope version this build does not know.
    #[error("envelope version {0}, this build reads {VERSION}")]
    Version(u32),
    /// The payload is not as long as the header says.
    #[error("the header announces {announced} payload bytes, the file holds {found}: it was cut or extended")]
    Length {
        /// Bytes the header announces.
        announced: u64,
        /// Bytes after the header.
        found: u64,
    },
    /// The payload's checksum differs from the header's.
    #[error("checksum mismatch (stored {stored:016x}, computed {computed:016x}): the file is damaged")]
    Checksum {
        /// The header's checksum.
        stored: u64,
        /// The payload's.
        computed: u64,
    },
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// The checksum of `bytes` (see the module comment).
pub fn checksum(bytes: &[u8]) -> u64 {
    let mut h = FNV_OFFSET;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        let v = u64::from_le_bytes(w.try_into().expect("chunks of 8"));
        h = (h ^ v).wrapping_mul(FNV_PRIME);
    }
    let rest = words.remainder();
    if !rest.is_empty() {
        let mut last = [0u8; 8];
        last[..rest.len()].copy_from_slice(rest);
        h = (h ^ u64::from_le_bytes(last)).wrapping_mul(FNV_PRIME);
    }
    // The length last, so payloads differing only in trailing zero bytes differ too.
    (h ^ bytes.len() as u64).wrapping_mul(FNV_PRIME)
}

/// The header that seals `payload`: written before it (see [`write_atomic_parts`]), so a
/// 100-200 MB checkpoint is never copied to be sealed.
pub fn header(payload: &[u8]) -> [u8; HEADER_LEN] {
    let mut h = [0u8; HEADER_LEN];
    h[..8].copy_from_slice(&MAGIC);
    h[8..12].copy_from_slice(&VERSION.to_le_bytes());
    h[12..20].copy_from_slice(&(payload.len() as u64).to_le_bytes());
    h[20..28].copy_from_slice(&checksum(payload).to_le_bytes());
    h
}

/// `payload` behind its header, as one buffer.
pub fn seal(payload: &[u8]) -> Vec<u8> {
    [&header(payload)[..], payload].concat()
}

/// Whether `bytes` begin with the sealed header's magic.
pub fn is_sealed(bytes: &[u8]) -> bool {
    bytes.starts_with(&MAGIC)
}

/// The payload of a sealed file, after checking its header, length and checksum.
pub fn unseal(bytes: &[u8]) -> Result<&[u8], SealError> {
    if bytes.len() < HEADER_LEN {
        return Err(if is_sealed(bytes) || bytes.len() < MAGIC.len() {
            SealError::Short(bytes.len())
        } else {
            SealError::NotSealed
        });
    }
    if !is_sealed(bytes) {
        return Err(SealError::NotSealed);
    }
    let field = |at: usize, n: usize| &bytes[at..at + n];
    let version = u32::from_le_bytes(field(8, 4).try_into().expect("4 bytes"));
    if version != VERSION {
        return Err(SealError::Version(version));
    }
    let announced = u64::from_le_bytes(field(12, 8).try_into().expect("8 bytes"));
    let stored = u64::from_le_bytes(field(20, 8).try_into().expect("8 bytes"));
    let payload = &bytes[HEADER_LEN..];
    if announced != payload.len() as u64 {
        return Err(SealError::Length {
            announced,
            found: payload.len() as u64,
        });
    }
    let computed = checksum(payload);
    if computed != stored {
        return Err(SealError::Checksum { stored, computed });
    }
    Ok(payload)
}

/// Where [`write_atomic`] stages `path`: a hidden file beside it that keeps its extension (the
/// figure backends choose the image format by it).
pub fn staging_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let pid = std::process::id();
    path.with_file_name(match path.extension() {
        Some(ext) => format!(".{stem}.tmp-{pid}.{}", ext.to_string_lossy()),
        None => format!(".{stem}.tmp-{pid}"),
    })
}

/// Writes `bytes` to `path` atomically and durably: staged beside it, flushed, renamed over
/// it, and the directory flushed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_parts(path, &[bytes])
}

/// [`write_atomic`] of the concatenation of `parts`, without building it.
pub fn write_atomic_parts(path: &Path, parts: &[&[u8]]) -> std::io::Result<()> {
    let tmp = staging_path(path);
    let result = (|| {
        let mut f = File::create(&tmp)?;
        for p in parts {
            f.write_all(p)?;
        }
        f.sync_all()?;
        drop(f);
        rename_durably(&tmp, path)
    })();
    if result.is_err() {
        fs::remove_file(&tmp).ok();
    }
    result
}

/// Renames the staged `tmp` (already written and closed by someone else, e.g. a figure
/// backend) over `path` after flushing it, then flushes the directory entry.
pub fn commit(tmp: &Path, path: &Path) -> std::io::Result<()> {
    File::open(tmp)?.sync_all()?;
    rename_durably(tmp, path)
}

/// Renames `tmp` over `path` and flushes the directory, so the rename survives a power loss.
fn rename_durably(tmp: &Path, path: &Path) -> std::io::Result<()> {
    fs::rename(tmp, path)?;
    sync_dir(path)
}

/// Flushes the directory holding `path`, so a rename in it survives a power loss.
fn sync_dir(path: &Path) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    // Directories open read-only on Unix; elsewhere there is nothing to flush this way.
    #[cfg(unix)]
    File::open(dir)?.sync_all()?;
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn payload(n: usize) -> Vec<u8> {
        (0..n).map(|i| (i * 31 % 251) as u8).collect()
    }

    #[test]
    fn a_sealed_payload_opens_to_itself() {
        for n in [0, 1, 7, 8, 9, 1000] {
            let p = payload(n);
            assert_eq!(unseal(&seal(&p)).unwrap(), &p[..]);
        }
    }

    /// Every single-byte change anywhere (header or payload), with three different damages
    /// per byte, is refused; so is every cut and an extension.
    #[test]
    fn every_single_byte_damage_cut_and_extension_is_refused() {
        let sealed = seal(&payload(600));
        for i in 0..sealed.len() {
            for x in [0x01u8, 0x80, 0xff] {
                let mut bad = sealed.clone();
                bad[i] ^= x;
                assert!(unseal(&bad).is_err(), "byte {i} ^ {x:#x} was not detected");
            }
        }
        for len in 0..sealed.len() {
            assert!(unseal(&sealed[..len]).is_err(), "cut to {len} bytes was not detected");
        }
        let mut longer = sealed.clone();
        longer.extend_from_slice(&[0; 100]);
        assert!(matches!(unseal(&longer), Err(SealError::Length { .. })));
    }

    #[test]
    fn a_file_written_in_parts_is_the_sealed_file() {
        let dir = std::env::temp_dir().join(format!("hyar-files-parts-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let (path, p) = (dir.join("checkpoint.bin"), payload(1001));
        write_atomic_parts(&path, &[&header(&p), &p]).unwrap();
        assert_eq!(fs::read(&path).unwrap(), seal(&p));
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn trailing_zero_bytes_change_the_checksum() {
        assert_ne!(checksum(&[1, 2, 3]), checksum(&[1, 2, 3, 0]));
        assert_ne!(checksum(&[]), checksum(&[0]));
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_staging_file() {
        let dir = std::env::temp_dir().join(format!("hyar-files-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("table.md");
        write_atomic(&path, b"old").unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        let names: Vec<String> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, vec!["table.md".to_string()]);
        assert_eq!(staging_path(&dir.join("scaling.png")).extension().unwrap(), "png");
        fs::remove_dir_all(&dir).unwrap();
    }
}
