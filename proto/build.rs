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
    prost_build::Config::new().compile_fds(fds)?;
    Ok(())
}
