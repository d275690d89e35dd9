//! Build script: with the `server` feature, the dm_env_rpc v1 protocol (proto/) compiled to Rust
//! (prost messages and the tonic service) by protox, a pure-Rust protobuf compiler, so no system
//! `protoc` is needed. Without the feature it does nothing.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    #[cfg(feature = "server")]
    server::generate();
}

#[cfg(feature = "server")]
mod server {
    pub fn generate() {
        let protos = ["proto/dm_env_rpc/v1/dm_env_rpc.proto", "proto/google/rpc/status.proto"];
        for p in protos {
            println!("cargo:rerun-if-changed={p}");
        }
        let fds = protox::compile(protos, ["proto"]).unwrap_or_else(|e| panic!("proto/: {e}"));
        tonic_prost_build::configure()
            .build_client(false)
            .build_server(true)
            // prost's decoding, and prost's bytes for the responses, written in bulk where a
            // step's tensors hold fixed-width elements (src/server/codec.rs)
            .codec_path("crate::server::codec::DmCodec")
            .compile_fds(fds)
            .unwrap_or_else(|e| panic!("generating the dm_env_rpc code: {e}"));
    }
}
