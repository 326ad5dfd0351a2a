//! The layout of a server's data directory: the database, its lock, the admin token and the
//! robots' files, named in one place.

use std::path::{Path, PathBuf};

use crate::agents::Method;

/// A server's data directory (`--data-dir`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DataDir {
    root: PathBuf,
}

impl DataDir {
    /// The data directory at `root` (nothing is created).
    pub fn new(root: impl Into<PathBuf>) -> DataDir {
        DataDir { root: root.into() }
    }

    /// The directory itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `rili.db`: the SQLite file (with its `-wal` and `-shm` beside it).
    pub fn database(&self) -> PathBuf {
        self.root.join("rili.db")
    }

    /// `rili.lock`: held by the one server that uses the directory.
    pub fn lock_file(&self) -> PathBuf {
        self.root.join("rili.lock")
    }

    /// `admin-token`: a generated admin token, mode 0600.
    pub fn admin_token(&self) -> PathBuf {
        self.root.join("admin-token")
    }

    /// `agents/`: the robots' checkpoints and pretraining memories.
    pub fn agents(&self) -> PathBuf {
        self.root.join("agents")
    }

    /// `agents/{study}-{method}.ckpt`: one robot's checkpoint.
    pub fn checkpoint(&self, study: &str, method: Method) -> PathBuf {
        self.agents()
            .join(format!("{study}-{}.ckpt", method.name()))
    }

    /// `agents/{study}-{method}.pretraining.mem`: one robot's replay memory while it pretrains.
    pub fn pretraining_memory(&self, study: &str, method: Method) -> PathBuf {
        self.agents()
            .join(format!("{study}-{}.pretraining.mem", method.name()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_of_a_data_directory_lies_inside_it() {
        let d = DataDir::new("/srv/rili");
        assert_eq!(d.database(), Path::new("/srv/rili/rili.db"));
        assert_eq!(d.lock_file(), Path::new("/srv/rili/rili.lock"));
        assert_eq!(d.admin_token(), Path::new("/srv/rili/admin-token"));
        assert_eq!(
            d.checkpoint("tag", Method::Rili),
            Path::new("/srv/rili/agents/tag-rili.ckpt")
        );
        assert_eq!(
            d.pretraining_memory("blocks-pilot", Method::Lili),
            Path::new("/srv/rili/agents/blocks-pilot-lili.pretraining.mem")
        );
    }
}
