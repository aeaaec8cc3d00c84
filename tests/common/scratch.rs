//! Scratch folders for the tests' decks and outputs: fresh and empty, removed when the test
//! passes, kept (and named on stderr) when it fails, so that a failure's files can be read.
#![allow(dead_code)] // each test binary uses a different subset

use std::ffi::OsStr;
use std::ops::Deref;
use std::path::Path;
use tempfile::TempDir;

pub struct Scratch(Option<TempDir>);

/// A new folder `demdeck-NAME-XXXXXX` in the system's temp folder.
pub fn scratch(name: &str) -> Scratch {
    let dir = tempfile::Builder::new()
        .prefix(&format!("demdeck-{name}-"))
        .tempdir()
        .expect("a scratch folder in the temp folder");
    Scratch(Some(dir))
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking()
            && let Some(dir) = self.0.take()
        {
            eprintln!("test files kept in {}", dir.keep().display());
        }
    }
}

impl Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.as_ref().expect("present until dropped").path()
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        self
    }
}

impl AsRef<OsStr> for Scratch {
    fn as_ref(&self) -> &OsStr {
        self.as_os_str()
    }
}
