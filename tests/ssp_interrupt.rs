//! `shoal ssp` stops at a Ctrl-C (the first SIGINT asks for a stop, as `interrupt::request_stop`
//! does here): before its next archive entry and before the rename, leaving no partial archive,
//! with the error of an interrupted command (exit status 1). It used to finish the archive and
//! exit 0. In a test binary of its own: the stop request is for the whole process.

mod common;

use common::export_fmus_as;
use shoal::export::FmiVersion;
use shoal::interrupt;

#[test]
fn a_stop_request_leaves_no_archive_and_an_interrupted_error() {
    let dir = tempfile::tempdir().unwrap();
    let fmus = export_fmus_as(&dir.path().join("fmu"), 2, FmiVersion::Fmi2);
    let system = dir.path().join("system.toml");
    std::fs::write(
        &system,
        format!(
            "name = \"two-fields\"\n[experiment]\nstop = 1.0\nstep = 0.1\n\n[[component]]\n\
             name = \"f\"\nfmu = \"{}\"\ncopies = 2\n",
            fmus.get("field").display()
        ),
    )
    .unwrap();
    let out = dir.path().join("out").join("system.ssp");
    // Without a stop request the archive is written.
    shoal::ssp::write_ssp(&system, &out, None, None, None).unwrap();
    std::fs::remove_file(&out).unwrap();
    interrupt::request_stop();
    let e = shoal::ssp::write_ssp(&system, &out, None, None, None).unwrap_err();
    assert_eq!(e.exit_code(), 1, "{e}");
    assert_eq!(
        e.to_string(),
        format!(
            "interrupted (Ctrl-C) while writing {}; no partial file is left",
            out.display()
        )
    );
    let left: Vec<_> = std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
