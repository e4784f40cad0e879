//! Where the integration tests find their data: the repository copy of the shared folder.

use std::path::PathBuf;

/// `tests/data` at the repository root (a copy of the conformance vectors, the reference vehicle
/// and the recordings; `tests/test_data_copy.py` checks it against `../shared` when present).
pub fn dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data");
    assert!(
        dir.join("vehicles").is_dir(),
        "test data not found at {}",
        dir.display()
    );
    dir
}
