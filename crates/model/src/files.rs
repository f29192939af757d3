//! Reading untrusted files within a size bound: the URDF reader's and the report's meshes'.

use std::io::Read;
use std::path::Path;

/// Why [`read_bounded`] read nothing.
#[derive(Debug)]
pub enum BoundedReadError {
    /// The file could not be opened or read.
    Io(std::io::Error),
    /// The path is not a regular file (a directory, a device).
    NotAFile,
    /// The file holds more than the bound: its size as far as it was read `[bytes]`.
    TooLarge(u64),
}

/// The bytes of the regular file `path`, if it holds at most `limit` bytes. At most one byte
/// past the limit is read, whatever the metadata said (the file may grow after the call).
///
/// # Errors
/// [`BoundedReadError`].
pub fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, BoundedReadError> {
    let meta = std::fs::metadata(path).map_err(BoundedReadError::Io)?;
    if !meta.is_file() {
        return Err(BoundedReadError::NotAFile);
    }
    if meta.len() > limit {
        return Err(BoundedReadError::TooLarge(meta.len()));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(limit + 1).read_to_end(&mut bytes))
        .map_err(BoundedReadError::Io)?;
    if bytes.len() as u64 > limit {
        return Err(BoundedReadError::TooLarge(bytes.len() as u64));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file of exactly the limit is read; one byte more is refused with its size; a
    /// directory is not a file; a missing path is an I/O error.
    #[test]
    fn the_bound_is_inclusive_and_only_regular_files_are_read() {
        let dir = std::env::temp_dir().join(format!("spacemanip-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f");
        std::fs::write(&path, [7u8; 10]).unwrap();
        assert_eq!(read_bounded(&path, 10).unwrap(), vec![7u8; 10]);
        assert!(matches!(
            read_bounded(&path, 9),
            Err(BoundedReadError::TooLarge(10))
        ));
        assert!(matches!(
            read_bounded(&dir, 10),
            Err(BoundedReadError::NotAFile)
        ));
        let missing = dir.join("missing");
        assert!(matches!(
            read_bounded(&missing, 10),
            Err(BoundedReadError::Io(_))
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
