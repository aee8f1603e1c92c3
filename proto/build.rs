//! Compiles the `.proto` schemas with protox (a pure-Rust protobuf compiler, so no `protoc` and no
//! network are needed at build time) and generates prost types into OUT_DIR.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let files = [
        "proto/sitetwin/v1/common.proto",
        "proto/sitetwin/v1/edge.proto",
        "proto/sitetwin/v1/hub.proto",
        "proto/sitetwin/v1/analytics.proto",
    ];
    for f in files {
        println!("cargo:rerun-if-changed={f}");
    }
    let fds = protox::compile(files, ["proto"])?;
    // The schemas as a FileDescriptorSet, for the JSON mirror (`json.rs`).
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(
        out.join("sitetwin_v1.fds"),
        prost::Message::encode_to_vec(&fds),
    )?;
    prost_build::Config::new().compile_fds(fds)?;
    Ok(())
}
