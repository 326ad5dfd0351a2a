//! `rili serve` and `rili pretrain`: bad arguments are refused by name, quickly.

use crate::helpers::rili_err;

#[test]
fn serve_refuses_an_address_it_cannot_read() {
    let err = rili_err(&["serve", "--addr", "localhost-ish"]);
    assert!(err.contains("--addr"), "{err}");
}

#[test]
fn serve_refuses_a_data_directory_it_cannot_create() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plain-file");
    std::fs::write(&file, "keep me").unwrap();
    let bad = file.join("data");
    let err = rili_err(&[
        "serve",
        "--addr",
        "127.0.0.1:0",
        "--data-dir",
        bad.to_str().unwrap(),
    ]);
    assert!(err.contains("--data-dir"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
}

#[test]
fn pretrain_refuses_an_unknown_study_and_a_tag_study() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().to_str().unwrap();
    let err = rili_err(&["pretrain", "--study", "nope", "--data-dir", data]);
    assert!(err.contains("--study nope: no such study"), "{err}");
    let err = rili_err(&["pretrain", "--study", "tag", "--data-dir", data]);
    assert!(err.contains("only blocks studies are pretrained"), "{err}");
    let err = rili_err(&[
        "pretrain",
        "--pretrain-interactions",
        "0",
        "--data-dir",
        data,
    ]);
    assert!(err.contains("--pretrain-interactions"), "{err}");
}
