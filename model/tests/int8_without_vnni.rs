//! `int8_estimator: auto` as on an x86 CPU without VNNI, whatever this one has
//! (`INN3D_CPU_NO_VNNI`): 8-bit weights are refused because their dot products saturate there,
//! weights quantized to survive it are not. One test in its own binary, so that setting the
//! variable races no other test.

use std::path::Path;

use inn3d_model::contract::{MODEL_JSON, ModelJson, QuantScheme};
use inn3d_model::infer::Backend;
use inn3d_model::infer::cpu::{CpuInt8, FORCE_NO_VNNI_ENV, Int8Dot};
use inn3d_model::infer::int8::{Int8Mode, Int8Reason};
use inn3d_model::predict::Predictor;

#[test]
fn without_vnni_auto_refuses_saturating_weights_and_keeps_the_safe_ones() {
    // SAFETY: this binary's only test sets it before any other thread reads the environment.
    unsafe { std::env::set_var(FORCE_NO_VNNI_ENV, "1") };
    let cpu = CpuInt8::detect();
    if !cfg!(target_arch = "x86_64") {
        println!("tested: nothing to force on {} (not x86: no 16-bit saturation)", cpu.summary());
        assert_eq!(cpu.dot, Int8Dot::NotX86);
        return;
    }
    assert_eq!(cpu.dot, Int8Dot::Saturating, "{FORCE_NO_VNNI_ENV} hides VNNI");
    // The table: a bundled model that ships an int8 estimator (the chair ships none).
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/table");
    let dir = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(&shipped).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, dir.path().join(path.file_name().unwrap())).unwrap();
    }
    let json_path = dir.path().join(MODEL_JSON);
    let json = ModelJson::read(&json_path).unwrap();
    let scheme = json.graphs.keypoints.as_ref().unwrap().int8.as_ref().unwrap().scheme;
    assert!(scheme.survives_saturation(), "the shipped table's int8 weights survive saturation ({scheme:?})");
    let safe = Predictor::load_with(dir.path(), Backend::Ort, 1, Int8Mode::Auto).unwrap();
    let reason = safe.estimator_choice().reason;
    println!("tested: {scheme:?} weights on {}: auto chose {} ({reason})", cpu.summary(), safe.estimator_graph());
    assert!(matches!(
        reason,
        Int8Reason::Faster { .. } | Int8Reason::NotFaster { .. } | Int8Reason::LessAccurate { .. }
    ));

    let mut plain = json.clone();
    plain.graphs.keypoints.as_mut().unwrap().int8.as_mut().unwrap().scheme = QuantScheme::U8S8;
    plain.write(&json_path).unwrap();
    let refused = Predictor::load_with(dir.path(), Backend::Ort, 1, Int8Mode::Auto).unwrap();
    println!("tested: U8S8 weights on {}: auto chose {}", cpu.summary(), refused.estimator_graph());
    assert!(!refused.estimator_int8());
    assert_eq!(refused.estimator_choice().reason, Int8Reason::Saturates);
    assert!(
        Predictor::load_with(dir.path(), Backend::Ort, 1, Int8Mode::On).unwrap().estimator_int8(),
        "true still forces it"
    );
}
