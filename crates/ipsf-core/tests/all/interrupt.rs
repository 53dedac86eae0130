//! An interrupt handler's view of atomic writes: it can delete the
//! temporary file of a write in progress, after which the write fails and the
//! destination keeps its old contents. `remove_pending_temporaries` acts on
//! every write of the process, and the other tests of this binary write files
//! in parallel, so the test runs in a child process of its own (this binary,
//! re-run with only this test).

use std::io::Write;

use ipsf_core::io::{remove_pending_temporaries, write_atomic};

fn hidden_tmp_files(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') && n.ends_with(".tmp"))
        .collect()
}

/// Set in the child process that runs the test alone.
const CHILD: &str = "IPSF_INTERRUPT_TEST_CHILD";

#[test]
fn interrupt_removes_the_temporary_file_and_keeps_the_destination() {
    if std::env::var_os(CHILD).is_none() {
        let name = "interrupt::interrupt_removes_the_temporary_file_and_keeps_the_destination";
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args([name, "--exact", "--test-threads=1", "--nocapture"])
            .env(CHILD, "1")
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && text.contains("1 passed"),
            "the child process: {text}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let dest = dir.path().join("out.bin");
    std::fs::write(&dest, b"old").unwrap();
    assert_eq!(remove_pending_temporaries(), 0, "nothing is pending yet");
    let res = write_atomic(&dest, |w| {
        w.write_all(&[7u8; 4096])?;
        w.flush()?;
        assert_eq!(
            hidden_tmp_files(dir.path()).len(),
            1,
            "the write has its temporary file"
        );
        // What the binary's SIGINT handler does, here in the middle of a write.
        assert_eq!(remove_pending_temporaries(), 1);
        assert!(hidden_tmp_files(dir.path()).is_empty());
        w.write_all(&[8u8; 4096])
    });
    assert!(
        res.is_err(),
        "the write must fail once its temporary file is gone"
    );
    assert_eq!(std::fs::read(&dest).unwrap(), b"old");
    assert!(hidden_tmp_files(dir.path()).is_empty());
    // Finished writes are no longer pending.
    write_atomic(&dest, |w| w.write_all(b"new")).unwrap();
    assert_eq!(remove_pending_temporaries(), 0);
    assert_eq!(std::fs::read(&dest).unwrap(), b"new");
}
