//! `--device auto|cpu|gpu` on `search` and `table`, through the binary on generated takes: the
//! device is reported, the CPU and the GPU (lavapipe) rank alike, `auto` falls back to the CPU
//! with one line, and a GPU the build or the machine lacks is one clear error.

use std::path::Path;
use std::process::{Command, Output};

use handover::method::synth;

use crate::common::s;

/// A generated corpus, its database (p = 40) and a test take in `dir`.
fn setup(dir: &Path) -> (String, String, String) {
    let corpus = dir.join("corpus.trc");
    let test = dir.join("test.trc");
    handover::io::trc::write(&synth::hand_take(600, 1, &synth::SynthOptions::default()), &corpus).unwrap();
    handover::io::trc::write(&synth::hand_take(90, 2, &synth::SynthOptions::default()), &test).unwrap();
    let db = dir.join("db.hodb");
    let out = bin()
        .args(["build-db", "--corpus", s(&corpus), "--align", "A0,A1,A2", "--p", "40", "--out", s(&db)])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    (s(&corpus).to_string(), s(&db).to_string(), s(&test).to_string())
}

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_handover"));
    // the adapter is chosen per test below, never by the caller's environment
    c.env_remove("WGPU_BACKEND").env_remove("VK_ICD_FILENAMES");
    c
}

fn search(db: &str, test: &str, device: &str) -> Command {
    let mut c = bin();
    c.args(["search", "--db", db, "--test", test, "--m", "2", "--top", "0", "--json", "--device", device]);
    c
}

/// `auto` looks at the adapters whatever the work (by default a search this small stays on the
/// CPU without opening the GPU).
#[cfg(feature = "gpu")]
fn look(mut c: Command) -> Command {
    c.args(["--auto-gpu-min-work", "0"]);
    c
}

fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `(markers, mean_mm)` of every ranked set.
#[cfg(feature = "gpu")]
fn ranking(v: &serde_json::Value) -> Vec<(serde_json::Value, f64)> {
    v["ranking"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["markers"].clone(), r["mean_mm"].as_f64().unwrap()))
        .collect()
}

#[test]
fn device_cpu_is_reported_and_a_bad_device_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (_, db, test) = setup(dir.path());
    let cpu = search(&db, &test, "cpu").output().unwrap();
    let v = json(&cpu);
    assert_eq!(v["device"], "CPU");
    assert_eq!(v["ranking"].as_array().unwrap().len(), 190);
    assert_eq!(stderr(&cpu), "", "no note for --device cpu");
    let out = search(&db, &test, "tpu").output().unwrap();
    let e = stderr(&out);
    assert!(
        !out.status.success() && e.contains("'tpu'") && e.contains("[possible values: auto, cpu, gpu]"),
        "{e}"
    );
}

#[cfg(not(feature = "gpu"))]
#[test]
fn without_the_gpu_feature_gpu_is_one_error_and_auto_the_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let (_, db, test) = setup(dir.path());
    let out = search(&db, &test, "gpu").output().unwrap();
    assert!(!out.status.success());
    assert_eq!(
        stderr(&out).trim(),
        "error: the GPU was asked for, but this build has no GPU support (cargo feature `gpu`)"
    );
    let auto = search(&db, &test, "auto").output().unwrap();
    assert_eq!(json(&auto)["device"], "CPU");
    assert_eq!(stderr(&auto), "");
}

/// No Vulkan driver at all (a manifest that does not exist): `gpu` is one error naming the
/// driver package, `auto` the CPU's ranking with one note line.
#[cfg(feature = "gpu")]
#[test]
fn without_an_adapter_gpu_is_one_error_and_auto_falls_back_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let (_, db, test) = setup(dir.path());
    let none = |mut c: Command| {
        c.env("WGPU_BACKEND", "vulkan").env("VK_ICD_FILENAMES", dir.path().join("no_icd.json"));
        c.output().unwrap()
    };
    let out = none(search(&db, &test, "gpu"));
    assert!(!out.status.success());
    let e = stderr(&out);
    assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
    assert!(e.starts_with("error: no GPU adapter found") && e.contains("mesa-vulkan-drivers"), "{e}");
    let auto = none(look(search(&db, &test, "auto")));
    let note = stderr(&auto);
    assert_eq!(note.lines().count(), 1, "one line: {note}");
    assert!(note.starts_with("note: searching on the CPU: no GPU adapter found"), "{note}");
    assert!(note.contains("mesa-vulkan-drivers"), "{note}");
    let v = json(&auto);
    assert_eq!(v["device"], "CPU");
    let cpu = json(&search(&db, &test, "cpu").output().unwrap());
    assert_eq!(v["ranking"], cpu["ranking"]);
}

/// On lavapipe: `gpu` ranks as the CPU does (search and table), `auto` keeps the CPU (a
/// software adapter is slower) and says so in one line.
#[cfg(feature = "gpu")]
#[test]
fn on_lavapipe_gpu_ranks_as_the_cpu_and_auto_keeps_the_cpu() {
    use crate::common::LAVAPIPE_ICD;
    if !Path::new(LAVAPIPE_ICD).exists() {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("CI=true and {LAVAPIPE_ICD} is missing (mesa-vulkan-drivers)");
        }
        eprintln!("skipping: {LAVAPIPE_ICD} is missing (install mesa-vulkan-drivers)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (corpus, db, test) = setup(dir.path());
    // as in an ssh session, a container or a CI runner: no Wayland session, so Mesa's
    // device-select layer must not print libwayland's "error: XDG_RUNTIME_DIR is invalid"
    let lvp = |mut c: Command| {
        c.env("WGPU_BACKEND", "vulkan").env("VK_ICD_FILENAMES", LAVAPIPE_ICD);
        c.env_remove("XDG_RUNTIME_DIR").env_remove("NODEVICE_SELECT");
        c.output().unwrap()
    };
    let cpu = json(&search(&db, &test, "cpu").output().unwrap());
    let out = lvp(search(&db, &test, "gpu"));
    let gpu = json(&out);
    assert_eq!(stderr(&out), "");
    let device = gpu["device"].as_str().unwrap();
    assert!(device.starts_with("GPU: ") && device.contains("software"), "{device}");
    let (c, g) = (ranking(&cpu), ranking(&gpu));
    assert_eq!(c.len(), 190);
    assert_eq!(c.iter().map(|x| &x.0).collect::<Vec<_>>(), g.iter().map(|x| &x.0).collect::<Vec<_>>());
    assert!(c.iter().zip(&g).all(|(c, g)| (c.1 - g.1).abs() <= 1e-4));
    assert_eq!(gpu["by_spread"], cpu["by_spread"]);
    // a search this small stays on the CPU without a look at the adapter
    let small = lvp(search(&db, &test, "auto"));
    assert_eq!((stderr(&small).as_str(), json(&small)["device"].as_str()), ("", Some("CPU")));
    let auto = lvp(look(search(&db, &test, "auto")));
    let note = stderr(&auto);
    assert_eq!(note.lines().count(), 1, "one line: {note}");
    assert!(note.starts_with("note: searching on the CPU: the only GPU adapter, "), "{note}");
    assert!(note.trim_end().ends_with("is a software one (slower than the CPU)"), "{note}");
    assert_eq!(json(&auto)["device"], "CPU");
    let table = |device: &str| {
        let mut c = bin();
        c.args(["table", "--corpus", &corpus, "--test", &test, "--align", "A0,A1,A2", "--p", "20,40"])
            .args(["--m", "2,3", "--json", "--device", device]);
        lvp(c)
    };
    let (tc, tg) = (json(&table("cpu")), json(&table("gpu")));
    assert_eq!(tc["device"], "CPU");
    assert_eq!(tg["device"].as_str(), Some(device));
    assert_eq!(tg["table1"], tc["table1"], "bit-identical on lavapipe");
    assert_eq!(tg["table2"], tc["table2"]);
}
