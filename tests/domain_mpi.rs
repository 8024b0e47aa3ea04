//! Runs the `domain_check` example under mpirun with 1, 2 and 3 ranks, each with a timeout so a
//! deadlock fails the test instead of hanging it.

use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The runs share two cores; one at a time keeps each well inside its timeout.
static SERIAL: Mutex<()> = Mutex::new(());

const TIMEOUT: Duration = Duration::from_secs(120);

/// target/<profile>/deps/<test exe> -> target/<profile>/examples/domain_check, (re)built by cargo.
fn example_binary() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("test exe under target/<profile>/deps")
        .to_path_buf();
    let bin = profile_dir.join("examples").join("domain_check");
    // `cargo test` builds examples, but `cargo test --test domain_mpi` does not, so a binary may be
    // missing or stale: always ask cargo (a no-op when it is fresh).
    {
        let mut cmd = Command::new(env!("CARGO"));
        cmd.args(["build", "--example", "domain_check"])
            .current_dir(env!("CARGO_MANIFEST_DIR"));
        if exe.to_string_lossy().contains("/release/") {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("spawn cargo build");
        assert!(
            status.success(),
            "cargo build --example domain_check failed"
        );
    }
    assert!(
        bin.exists(),
        "example binary not found at {}",
        bin.display()
    );
    bin
}

fn run_np(np: usize) {
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let bin = example_binary();
    let mut child = Command::new("mpirun")
        .args(["--oversubscribe", "-np", &np.to_string()])
        .arg(&bin)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn mpirun (is Open MPI installed?)");
    // Drain the pipes on threads so a chatty child never blocks on a full pipe.
    let mut out = child.stdout.take().expect("stdout");
    let mut err = child.stderr.take().expect("stderr");
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("try_wait") {
            break Some(s);
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let stdout = t_out.join().unwrap_or_default();
    let stderr = t_err.join().unwrap_or_default();
    let Some(status) = status else {
        panic!("np={np}: timed out after {TIMEOUT:?}\nstdout:\n{stdout}\nstderr:\n{stderr}");
    };
    assert!(
        status.success(),
        "np={np}: mpirun exited with {status}\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
    let ok = format!("domain_check OK np={np}");
    assert!(
        stdout.lines().any(|l| l.trim() == ok),
        "np={np}: no '{ok}' line\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
}

#[test]
fn domain_check_np1() {
    run_np(1);
}

#[test]
fn domain_check_np2() {
    run_np(2);
}

#[test]
fn domain_check_np3() {
    run_np(3);
}
