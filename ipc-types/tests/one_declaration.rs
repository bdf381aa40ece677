//! A message is declared once: a test-only message declared twice, the second time with
//! one field added in one place, and everything that follows from the declaration (the
//! Rust layout, the contract's JSON entry, the C header, the wire codec, the Python
//! class built from the JSON) has the new field, where the struct has it.

use ipc_types::Joints;
use ipc_types::c_header::render_struct;
use ipc_types::codec::{WireCodec, WireError, WireWrite};
use ipc_types::declare::Message;
use std::mem::{offset_of, size_of};
use std::path::Path;
use std::process::Command;

ipc_types::message! {
    /// A test-only sample.
    #[type_name("test::Sample")]
    pub struct Sample {
        pub seq: u64,
        /// When it was sent.
        pub stamp_ns: u64 as stamp,
        pub dof: u32 as dof,
        pub flags: u32,
        pub q: Joints as lanes,
    }
}

ipc_types::message! {
    /// The same sample with one field added: this line is the only edit.
    #[type_name("test::Sample")]
    pub struct SampleV2 {
        pub seq: u64,
        /// When it was sent.
        pub stamp_ns: u64 as stamp,
        pub dof: u32 as dof,
        pub flags: u32,
        pub q: Joints as lanes,
        /// The added field.
        pub gain: f64,
    }
}

fn sample() -> SampleV2 {
    SampleV2 {
        seq: 7,
        stamp_ns: 1_000,
        dof: 2,
        flags: 5,
        q: [0.5, -1.25, 0.0, 0.0, 0.0, 0.0, 0.0],
        gain: 3.5,
    }
}

#[test]
fn the_rust_layout_and_the_json_entry_have_the_added_field() {
    assert_eq!(size_of::<SampleV2>(), size_of::<Sample>() + 8);
    assert_eq!(offset_of!(SampleV2, gain), size_of::<Sample>());
    let json = serde_json::to_value(SampleV2::layout()).unwrap();
    assert_eq!(json["name"], "SampleV2");
    assert_eq!(json["type_name"], "test::Sample");
    assert_eq!(json["size"], size_of::<SampleV2>());
    let fields = json["fields"].as_array().unwrap();
    let names: Vec<&str> = fields.iter().map(|f| f["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["seq", "stamp_ns", "dof", "flags", "q", "gain"]);
    let gain = &fields[5];
    assert_eq!(
        (
            &gain["type"],
            &gain["count"],
            &gain["offset"],
            &gain["size"]
        ),
        (
            &"f64".into(),
            &1.into(),
            &offset_of!(SampleV2, gain).into(),
            &8.into()
        )
    );
    assert_eq!(fields[4]["count"], ipc_types::MAX_DOF);
    // The docs travel to the C header, not into the JSON.
    assert!(gain.get("doc").is_none());
    assert_eq!(SampleV2::DOC.len(), 1);
}

#[test]
fn the_c_header_has_the_added_field_and_pins_its_offset() {
    let old = render_struct(&Sample::layout());
    let new = render_struct(&SampleV2::layout());
    assert!(!old.contains("gain"));
    assert!(new.contains("typedef struct hil_sample_v2 {"), "{new}");
    assert!(new.contains("    double gain;\n"), "{new}");
    assert!(new.contains("    double q[7];\n"), "{new}");
    assert!(new.contains("    /* The added field. */\n"), "{new}");
    let offset = offset_of!(SampleV2, gain);
    assert!(
        new.contains(&format!(
            "HIL_CHECK_OFFSET(hil_sample_v2_t, gain, {offset});"
        )),
        "{new}"
    );
    assert!(new.contains(&format!(
        "HIL_CHECK_LAYOUT(hil_sample_v2_t, {}, ",
        size_of::<SampleV2>()
    )));
}

/// What a transport's writer is asked for, in order.
#[derive(Default)]
struct Recorder(Vec<String>);

impl WireWrite for Recorder {
    fn u32(&mut self, v: u32) {
        self.0.push(format!("u32 {v}"));
    }
    fn u64(&mut self, v: u64) {
        self.0.push(format!("u64 {v}"));
    }
    fn f64(&mut self, v: f64) {
        self.0.push(format!("f64 {v}"));
    }
    fn stamp(&mut self, ns: u64) {
        self.0.push(format!("stamp {ns}"));
    }
    fn lanes(&mut self, joints: &Joints, dof: u32) {
        self.0.push(format!("lanes {:?}", &joints[..dof as usize]));
    }
}

#[test]
fn the_codec_carries_the_added_field_in_declaration_order() {
    let m = sample();
    let mut bytes = Vec::new();
    m.encode(&mut bytes);
    assert_eq!(bytes.len(), size_of::<SampleV2>());
    assert_eq!(&bytes[bytes.len() - 8..], &3.5f64.to_le_bytes());
    if cfg!(target_endian = "little") {
        // SAFETY: `SampleV2` is `#[repr(C)]` of numbers with no padding (its fields
        // tile it), so all of its bytes are initialised.
        let raw = unsafe {
            std::slice::from_raw_parts((&m as *const SampleV2).cast::<u8>(), size_of::<SampleV2>())
        };
        assert_eq!(bytes, raw, "the plain form is the struct's own bytes");
    }
    assert_eq!(SampleV2::decode(&bytes), Ok(m));
    assert_eq!(
        SampleV2::decode(&bytes[..bytes.len() - 1]),
        Err(WireError::Truncated)
    );
    bytes.push(0);
    assert_eq!(SampleV2::decode(&bytes), Err(WireError::TrailingBytes(1)));

    let mut asked = Recorder::default();
    m.write_to(&mut asked);
    assert_eq!(
        asked.0,
        [
            "u64 7",
            "stamp 1000",
            "u32 2",
            "u32 5",
            "lanes [0.5, -1.25]",
            "f64 3.5"
        ]
    );
}

/// The repository's `.venv` python, or `None` (skipped, saying why) outside CI.
fn python() -> Option<std::path::PathBuf> {
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python3");
    if python.exists() {
        return Some(python);
    }
    assert!(
        std::env::var_os("CI").is_none_or(|v| v != "1"),
        "{} is missing (CI=1): create it with ./python/setup-venv.sh",
        python.display()
    );
    eprintln!("skipped: {} is missing", python.display());
    None
}

#[test]
fn the_python_class_built_from_the_json_has_the_added_field() {
    let Some(python) = python() else { return };
    let mut contract = serde_json::to_value(ipc_types::layout::contract()).unwrap();
    let types = contract["types"].as_array_mut().unwrap();
    types.push(serde_json::to_value(Sample::layout()).unwrap());
    types.push(serde_json::to_value(SampleV2::layout()).unwrap());
    let dir = std::env::temp_dir().join(format!("hil-one-declaration-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("contract.json");
    std::fs::write(&path, contract.to_string()).unwrap();
    let script = "import ctypes\n\
                  from hil_client import messages\n\
                  old, new = messages.Sample, messages.SampleV2\n\
                  print(ctypes.sizeof(old), ctypes.sizeof(new), new.gain.offset, new.type_name())\n\
                  print([name for name, _ in new._fields_])\n\
                  m = new(seq=7, gain=3.5)\n\
                  print(bytes(m)[new.gain.offset:].hex())\n";
    let out = Command::new(python)
        .args(["-c", script])
        .env(
            "PYTHONPATH",
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../python"),
        )
        .env("HIL_CONTRACT", &path)
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        lines[0],
        format!(
            "{} {} {} test::Sample",
            size_of::<Sample>(),
            size_of::<SampleV2>(),
            offset_of!(SampleV2, gain)
        )
    );
    assert_eq!(lines[1], "['seq', 'stamp_ns', 'dof', 'flags', 'q', 'gain']");
    // The same bytes as the Rust codec writes for the field.
    let hex: String = 3.5f64
        .to_le_bytes()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(lines[2], hex);
}
