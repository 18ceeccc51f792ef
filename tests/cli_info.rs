//! `lfvoid info` end to end: picks the adapter, prints its limits, passes its self check.

use std::process::Command;

#[test]
fn info_prints_adapter_limits_and_a_passing_self_check() {
    let output = Command::new(env!("CARGO_BIN_EXE_lfvoid")).arg("info").output().expect("run lfvoid");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "stdout: {stdout}\nstderr: {}", String::from_utf8_lossy(&output.stderr));
    for expected in
        ["adapter", "backend", "max_storage_buffer_binding_size", "self check", "matmul", "conv2d", "attention"]
    {
        assert!(stdout.contains(expected), "missing {expected:?} in:\n{stdout}");
    }
    assert!(!stdout.contains("FAILED"), "{stdout}");
}

#[test]
fn software_adapter_is_chosen_on_request() {
    let output = Command::new(env!("CARGO_BIN_EXE_lfvoid"))
        .arg("info")
        .env("LFVOID_ADAPTER", "software")
        .output()
        .expect("run lfvoid");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(stdout.contains("device type  Cpu"), "{stdout}");
}

#[test]
fn a_missing_adapter_is_a_clear_error() {
    let output = Command::new(env!("CARGO_BIN_EXE_lfvoid"))
        .arg("info")
        .env("LFVOID_ADAPTER", "no-such-adapter-xyz")
        .output()
        .expect("run lfvoid");
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no GPU adapter matched") && stderr.contains("mesa-vulkan-drivers"), "{stderr}");
}
