//! The lock a training process holds on its run directory, so that two processes (two
//! `reproduce` grids over the same `--runs`, or a `train --out` into a running grid's directory)
//! never train the same run at once and overwrite each other's checkpoint and CSV rows.
//!
//! It is an advisory OS lock (`flock` on Unix) on the directory's `lock` file, which holds the
//! owner's pid while it is held. The OS drops the lock when its process ends however it ends,
//! so a killed run leaves no stale lock to clear by hand. The file itself stays: deleting it on
//! release would let a process that had opened the old file lock it while a third locks a new
//! one.

use crate::error::{Error, Result};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

const FILE: &str = "lock";

/// Held while a run trains; released (and its pid wiped) on drop.
#[derive(Debug)]
pub struct RunLock {
    file: File,
}

fn lock_path(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

fn open(path: &Path) -> Result<File> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| io(path, e))
}

/// The pid written in a held lock file (None if the owner has not written it yet).
fn recorded_pid(file: &mut File) -> Option<u32> {
    let mut text = String::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.read_to_string(&mut text).ok()?;
    text.trim().parse().ok()
}

impl RunLock {
    /// Take the lock on `dir` (which must exist), or fail with [`Error::Busy`] at once if
    /// another process (or another handle in this one) holds it.
    pub fn acquire(dir: &Path) -> Result<RunLock> {
        let path = lock_path(dir);
        let mut file = open(&path)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                return Err(Error::Busy {
                    dir: dir.display().to_string(),
                    pid: recorded_pid(&mut file),
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(&path, e)),
        }
        file.set_len(0).map_err(|e| io(&path, e))?;
        write!(file, "{}", std::process::id()).map_err(|e| io(&path, e))?;
        file.flush().map_err(|e| io(&path, e))?;
        Ok(RunLock { file })
    }

    /// Who trains in `dir` now: `Some(pid)` (0 if the owner has not written its pid yet) while
    /// a lock is held, None when no process does. The look holds a shared lock for an instant,
    /// so a `train` starting in that instant is turned away as busy (and `reproduce` skips it).
    pub fn holder(dir: &Path) -> Option<u32> {
        let path = lock_path(dir);
        let mut file = OpenOptions::new().read(true).open(path).ok()?;
        match file.try_lock_shared() {
            Ok(()) => None,
            Err(TryLockError::WouldBlock) => Some(recorded_pid(&mut file).unwrap_or(0)),
            Err(TryLockError::Error(_)) => None,
        }
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // The pid is only true while the lock is held; the OS releases the lock on close.
        self.file.set_len(0).ok();
    }
}

/// An I/O failure on a run directory's file, as a typed error naming the path.
pub(super) fn io(path: &Path, e: std::io::Error) -> Error {
    Error::config("run directory", format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hyar-lock-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_held_lock_turns_a_second_taker_away_until_released() {
        let d = temp_dir("held");
        assert_eq!(RunLock::holder(&d), None, "no lock file yet");
        let first = RunLock::acquire(&d).unwrap();
        assert_eq!(RunLock::holder(&d), Some(std::process::id()));
        match RunLock::acquire(&d) {
            Err(Error::Busy { pid, .. }) => assert_eq!(pid, Some(std::process::id())),
            other => panic!("expected Busy, got {other:?}"),
        }
        drop(first);
        assert_eq!(RunLock::holder(&d), None);
        assert_eq!(
            std::fs::read_to_string(d.join(FILE)).unwrap(),
            "",
            "pid wiped on release"
        );
        let again = RunLock::acquire(&d).unwrap();
        assert_eq!(RunLock::holder(&d), Some(std::process::id()));
        drop(again);
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_lock_file_left_by_a_dead_process_is_not_held() {
        // What a killed run leaves: the file with its pid, no lock.
        let d = temp_dir("stale");
        std::fs::write(d.join(FILE), "4194303").unwrap();
        assert_eq!(RunLock::holder(&d), None);
        let l = RunLock::acquire(&d).unwrap();
        assert_eq!(
            std::fs::read_to_string(d.join(FILE)).unwrap(),
            std::process::id().to_string()
        );
        drop(l);
        std::fs::remove_dir_all(&d).ok();
    }
}
