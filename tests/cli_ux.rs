//! Command-line user experience: progress output, the `plot` sub-command, the README's key table.
mod common;

/// A short still-water run: progress goes to stderr as plain lines (stderr is a pipe here, not a
/// terminal) and ends with the summary line; `-q` prints nothing on stderr.
#[test]
fn progress_plain_when_not_a_terminal_and_quiet_silences_it() {
    let dir = common::scratch("progress");
    let base = [
        "run",
        "cases/hydrostatic_2d.toml",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "numerics.end_time=0.01",
        "--set",
        "output.snapshot_interval=0",
    ];
    let out = common::run(0, &base, 120);
    assert!(out.status.success(), "{}", common::text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("finished: t = 0.0100/0.010 s, 50 steps"),
        "no summary line in:\n{err}"
    );
    assert!(!err.contains('\x1b'), "terminal escapes in a pipe:\n{err}");

    let mut quiet = base.to_vec();
    quiet.push("-q");
    let out = common::run(0, &quiet, 120);
    assert!(out.status.success(), "{}", common::text(&out));
    assert!(
        out.stderr.is_empty(),
        "-q must silence stderr, got:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
