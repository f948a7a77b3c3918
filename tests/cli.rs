//! The command line on bad input: a clear message naming the file and the problem, exit code 1,
//! never a panic.

use std::path::Path;
use std::process::{Command, Output};

fn hybridcam(args: &[&str]) -> Output {
    match Command::new(env!("CARGO_BIN_EXE_hybridcam")).args(args).output() {
        Ok(o) => o,
        Err(e) => panic!("running hybridcam: {e}"),
    }
}

/// Asserts a failure with exit code 1 whose message contains every `want`, and no panic.
fn fails_with(out: &Output, want: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for w in want {
        assert!(err.contains(w), "expected {w:?} in: {err}");
    }
}

#[test]
fn detect_rejects_missing_truncated_and_wrong_files() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.avi");
    fails_with(&hybridcam(&["detect", "--video", missing.to_str().unwrap()]), &["nope.avi", "no such file"]);

    // A real AVI cut in the middle: the reader notices it ends early.
    let out_dir = dir.path().join("render");
    let r = hybridcam(&["sim", "render", "--seconds", "0.4", "--out", out_dir.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let full = std::fs::read(out_dir.join("omni.avi")).unwrap();
    let cut = dir.path().join("cut.avi");
    std::fs::write(&cut, &full[..full.len() / 2]).unwrap();
    fails_with(&hybridcam(&["detect", "--video", cut.to_str().unwrap()]), &["cut.avi", "truncated"]);

    // Not a video at all.
    let text = dir.path().join("notes.avi");
    std::fs::write(&text, "this is not a video").unwrap();
    fails_with(&hybridcam(&["detect", "--video", text.to_str().unwrap()]), &["notes.avi"]);

    // A corrupt model file.
    let model = dir.path().join("knn.json");
    std::fs::write(&model, "{\"format\": \"hybridcam-knn\", \"version\": 2").unwrap();
    let video = out_dir.join("omni.avi");
    fails_with(&hybridcam(&["detect", "--video", video.to_str().unwrap(), "--model", model.to_str().unwrap()]), &["knn.json", "corrupt"]);
}

#[test]
fn scenario_and_lut_errors_name_the_key_and_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    fails_with(
        &hybridcam(&["sim", "render", "--seconds", "0.1", "--out", out.to_str().unwrap(), "--set", "traffic.car.rate_per_mni=3"]),
        &["rate_per_mni"],
    );
    let lut = dir.path().join("bad_lut.json");
    std::fs::write(&lut, "{\"format\": \"hybridcam-lut\", \"version\": 9}").unwrap();
    let default_lut = Path::new(env!("CARGO_MANIFEST_DIR")).join("lut/default.json");
    assert!(default_lut.exists(), "the shipped LUT is part of the repository");
    fails_with(&hybridcam(&["lut", "check", "--lut", lut.to_str().unwrap(), "--json"]), &["bad_lut.json", "version 9"]);
    // A negative zoom factor for the PTZ training crops is refused before anything runs.
    let crops = dir.path().join("crops");
    fails_with(&hybridcam(&["dataset-ptz", "--seconds", "1", "--zoom-factor=-1", "--out", crops.to_str().unwrap()]), &["--zoom-factor", "≥ 0"]);
    assert!(!crops.exists(), "nothing is written for a refused command");
    fails_with(&hybridcam(&["dataset-ptz", "--seconds", "1", "--min-iou", "0", "--out", crops.to_str().unwrap()]), &["--min-iou", "(0, 1]"]);
    assert!(!crops.exists(), "nothing is written for a refused command");
    fails_with(&hybridcam(&["dataset-ptz", "--seconds", "1", "--shadow-threshold", "1.5", "--out", crops.to_str().unwrap()]), &["--shadow-threshold", "shadow_threshold", "(0, 1]"]);
    fails_with(&hybridcam(&["dataset-ptz", "--seconds", "1", "--close-px=-4", "--out", crops.to_str().unwrap()]), &["--close-px", "close_px", "[0, 256]"]);
    assert!(!crops.exists(), "nothing is written for a refused command");
    fails_with(&hybridcam(&["dataset-ptz", "--seconds", "1", "--from-loop", "--stride", "0", "--out", crops.to_str().unwrap()]), &["--stride", "≥ 1"]);
    assert!(!crops.exists(), "nothing is written for a refused command");
}
