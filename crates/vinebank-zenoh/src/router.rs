//! The bank's router: a Zenoh session in router mode that listens where the
//! bank's peers connect and routes between them (since Zenoh 1.9 peers do
//! not relay for each other, so a multi-host bank meets at a router).

use crate::ZenohError;
use crate::config::{Role, zenoh_config};
use vinebank_config::ZenohSection;
use zenoh::Wait;

/// A running router; it routes until dropped.
pub struct Router {
    session: zenoh::Session,
}

impl std::fmt::Debug for Router {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Router").field("zid", &self.session.zid().to_string()).finish()
    }
}

impl Router {
    /// Starts routing for the bank whose `[zenoh]` section is given.
    pub fn start(section: &ZenohSection) -> Result<Self, ZenohError> {
        let config = zenoh_config(section, Role::Router)?;
        let session = zenoh::open(config).wait().map_err(ZenohError::Open)?;
        Ok(Self { session })
    }

    /// Its Zenoh id.
    #[must_use]
    pub fn zid(&self) -> String {
        self.session.zid().to_string()
    }
}

impl Drop for Router {
    fn drop(&mut self) {
        let _ = self.session.close().wait();
    }
}
