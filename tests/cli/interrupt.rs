//! SIGINT during a run: exit 130, one line on standard error, and no hidden
//! temporary file of an unfinished atomic write left in the output folder.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn hidden_tmp_files(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with('.') && n.ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn sigint_during_reproduce_exits_130_and_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    let child = Command::new(env!("CARGO_BIN_EXE_ipsf"))
        .args(["reproduce", "--quick", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupt once the run is writing its outputs.
    let start = Instant::now();
    while std::fs::read_dir(&out).map(|d| d.count()).unwrap_or(0) < 2 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no output appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let res = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(130), "stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("ipsf:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with("ipsf: interrupted"), "{err}");
    assert!(
        hidden_tmp_files(&out).is_empty(),
        "{:?}",
        hidden_tmp_files(&out)
    );
    assert!(!out.join("report.html").exists(), "the run was cut short");
}
