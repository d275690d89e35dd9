//! The protocol's messages and service, generated at build time from proto/ (build.rs).
#![allow(missing_docs, clippy::all, clippy::pedantic)]

/// `google.rpc` (the error status).
pub mod google {
    /// `google.rpc.Status`.
    pub mod rpc {
        include!(concat!(env!("OUT_DIR"), "/google.rpc.rs"));
    }
}

/// `dm_env_rpc.v1`.
pub mod dm_env_rpc {
    /// The v1 messages and the `Environment` service.
    pub mod v1 {
        include!(concat!(env!("OUT_DIR"), "/dm_env_rpc.v1.rs"));
    }
}

pub use dm_env_rpc::v1::*;
