//! `swarmbridge model` through the real binary.

// Integration tests: a failed unwrap is a failed test; JSON numbers are compared exactly on purpose.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

use std::process::Command;

fn swarmbridge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swarmbridge"))
}

#[test]
fn json_has_every_documented_field() {
    let out = swarmbridge().args(["model", "--json"]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let states: Vec<&str> = v["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert_eq!(
        states,
        [
            "v_x", "x", "v_y", "y", "v_z", "z", "p", "phi", "q", "theta", "r", "psi"
        ]
    );
    let k = v["K"].as_array().unwrap();
    assert_eq!((k.len(), k[0].as_array().unwrap().len()), (4, 12));
    let p = v["P"].as_array().unwrap();
    assert_eq!((p.len(), p[0].as_array().unwrap().len()), (12, 12));
    let eig = v["closed_loop_eigenvalues"].as_array().unwrap();
    assert_eq!(eig.len(), 12);
    assert!(eig.iter().all(|l| l[0].as_f64().unwrap() < 0.0));
    assert_eq!(v["c"].as_f64(), Some(0.25));
    assert_eq!(v["s"].as_f64(), Some(0.0625));
    let hw = v["projection_half_widths_m"].as_array().unwrap();
    assert!((hw[0].as_f64().unwrap() - 0.5).abs() < 0.05);
    assert!((v["step_m"].as_f64().unwrap() - 0.2).abs() < 0.05);
    assert!(v["assumption1_margin_m"].as_f64().unwrap() > 0.0);
}

#[test]
fn a_model_file_is_read_and_a_violation_of_assumption_1_is_refused() {
    let dir = std::env::temp_dir().join(format!("sb-model-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("big.toml");
    // A large level c makes E_c's projection too wide for the 4 m radio range.
    std::fs::write(&file, "[controller]\nc = 4.0\n").unwrap();
    let out = swarmbridge()
        .args(["model", "--json", "--model"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("Assumption 1") && stderr.contains("4.000 m"),
        "{stderr}"
    );
    assert!(out.stdout.is_empty());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_unreadable_model_is_refused_with_exit_code_2() {
    let out = swarmbridge()
        .args(["model", "--model", "/nonexistent/model.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/model.toml"));
}
