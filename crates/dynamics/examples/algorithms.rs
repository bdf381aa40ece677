//! Prints the per-call timing of the rigid-body algorithms on a URDF as JSON (a
//! benchmark, not a test): `cargo run --release -p dynamics --example algorithms -- FILE.urdf`.

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: algorithms FILE.urdf [BATCHES]");
        std::process::exit(2);
    };
    let batches = std::env::args()
        .nth(2)
        .and_then(|b| b.parse().ok())
        .unwrap_or(20_000);
    match dynamics::urdf::load_file(&path) {
        Ok(loaded) => {
            let t = dynamics::cost::measure(&loaded.robot, batches);
            println!(
                "{}",
                serde_json::to_string_pretty(&t).expect("serialisable")
            );
        }
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(1);
        }
    }
}
