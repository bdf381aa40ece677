//! The checked-in `include/hil_client.h` is the one cbindgen generates from this
//! build's source: a changed signature fails here until the header is regenerated.

use std::path::Path;

#[test]
fn the_checked_in_header_is_the_generated_one() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_src(dir.join("src/lib.rs"))
        .with_config(config)
        .generate()
        .expect("cbindgen reads the crate's source")
        .write(&mut generated);
    let path = dir.join("include/hil_client.h");
    let checked_in = std::fs::read(&path).unwrap_or_default();
    if checked_in != generated && std::env::var_os("HIL_WRITE_HEADER").is_some_and(|v| v == "1") {
        std::fs::write(&path, &generated).expect("writing the header");
        return;
    }
    assert!(
        checked_in == generated,
        "{} is not this build's ABI: run `HIL_WRITE_HEADER=1 cargo test --release -p \
         hil-client --test header`",
        path.display()
    );
}
