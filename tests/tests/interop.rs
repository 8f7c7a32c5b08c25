//! Outside readers: the Python example (PyPI `mcap`, `mcap-protobuf-support`) decodes a file
//! made by granrot-sim, and the `/scene` and `/particles` descriptors match
//! `foxglove-schemas-protobuf`.

use granrot_e2e::{SMALL_DRUM, root, run, scratch, stderr};
use std::process::Command;

#[test]
fn python_readers_decode_a_real_run() {
    let d = scratch("interop");
    let f = d.join("run.mcap");
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend_from_slice(&[
        "--turns",
        "0.3",
        "--frame-every",
        "0.1",
        "--scene-every",
        "0.1",
        "--point-cloud-every",
        "0.1",
        "--checkpoint-every",
        "0.1",
        "-o",
        f.to_str().unwrap(),
    ]);
    let o = run("granrot-sim", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = Command::new("bash")
        .arg(root().join("examples/test_interop.sh"))
        .arg(&f)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "interop failed (install examples/requirements.txt):\n{out}\n{}",
        stderr(&o)
    );
    assert!(out.contains("test_interop: OK"));
}
