//! `lfvoid info` end to end: picks the adapter, prints its limits, passes its self check.

use std::process::Command;

#[test]
fn info_prints_adapter_limits_and_a_passing_self_check() {
    let output = Command::new(env!("CARGO_BIN_EXE_lfvoid")).arg("info").output().expect("run lfvoid");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "stdout: {stdout}\nstderr: {}", String::from_utf8_lossy(&output.stderr));
    for expected in [
        "adapter",
        "backend",
        "max_storage_buffer_binding_size",
        "self check",
        "matmul",
        "conv2d",
        "attention",
        "softmax",
    ] {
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

#[test]
fn the_kernel_form_is_shown_and_can_be_forced() {
    let run = |kernels: Option<&str>| {
        let mut command = Command::new(env!("CARGO_BIN_EXE_lfvoid"));
        command.arg("info").env("LFVOID_ADAPTER", "software");
        match kernels {
            Some(value) => command.env("LFVOID_KERNELS", value),
            None => command.env_remove("LFVOID_KERNELS"),
        };
        command.output().expect("run lfvoid")
    };
    let default = run(None);
    let stdout = String::from_utf8_lossy(&default.stdout);
    assert!(default.status.success() && stdout.contains("kernels      portable"), "{stdout}");
    // The tiled form passes the same self check (matmul, conv2d) on the same adapter.
    let tiled = run(Some("tiled"));
    let stdout = String::from_utf8_lossy(&tiled.stdout);
    assert!(tiled.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&tiled.stderr));
    assert!(stdout.contains("kernels      tiled") && !stdout.contains("FAILED"), "{stdout}");
    // Its reductions run in subgroups where the adapter has them (lavapipe does).
    let reductions = if stdout.contains("subgroup: yes") { "subgroup" } else { "workgroup" };
    assert!(stdout.contains(&format!("tiled with {reductions} reductions")), "{stdout}");
    let unknown = run(Some("fastest"));
    assert!(!unknown.status.success());
    let stderr = String::from_utf8_lossy(&unknown.stderr);
    assert!(stderr.contains("LFVOID_KERNELS") && stderr.contains("`portable`, `tiled` or `coopmat`"), "{stderr}");
    // The software adapter has no cooperative matrices: the refusal says so and what to use.
    assert!(stdout.contains("cooperative-matrix: no"), "{stdout}");
    let coopmat = run(Some("coopmat"));
    assert!(!coopmat.status.success());
    let stderr = String::from_utf8_lossy(&coopmat.stderr);
    assert!(
        stderr.contains("LFVOID_KERNELS=coopmat: this adapter does not expose EXPERIMENTAL_COOPERATIVE_MATRIX; use portable or tiled"),
        "{stderr}"
    );
}
