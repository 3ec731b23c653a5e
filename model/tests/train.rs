//! Stage-2 training: a run killed mid-way (SIGKILL) resumes from its checkpoint and ends with
//! the same weights and the same metrics rows as an uninterrupted run; the loss goes down.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use inn3d_model::contract::{INTERPRETER_FILE, MODEL_JSON, ModelJson};
use inn3d_model::nn::{NetworkConfig, cpu_device, tensor_values};
use inn3d_model::skeleton::Skeleton;
use inn3d_model::train::{InterpreterTrainer, Overrides, Preset, interpreter_spec};

const STEPS: u64 = 60;

fn small_config(dir: &Path) -> std::path::PathBuf {
    let mut c = NetworkConfig::builtin("chair").unwrap();
    c.interpreter.hidden = vec![64, 32];
    c.training.batch_size = 16;
    let path = dir.join("net.toml");
    std::fs::write(&path, toml::to_string(&c).unwrap()).unwrap();
    path
}

fn train(out: &Path, config: &Path) -> Command {
    train_steps(out, config, STEPS)
}

fn train_steps(out: &Path, config: &Path, steps: u64) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_inn3d"));
    cmd.args(["train", "--category", "chair", "--stage", "interpreter", "--preset", "smoke"])
        .args(["--steps", &steps.to_string(), "--checkpoint-every", "4", "--train", "500"])
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out)
        .env("RUST_LOG", "warn");
    cmd
}

fn checkpoint_step(out: &Path) -> u64 {
    let Ok(text) = std::fs::read_to_string(out.join("checkpoint/state.json")) else { return 0 };
    serde_json::from_str::<serde_json::Value>(&text).ok().and_then(|v| v["step"].as_u64()).unwrap_or(0)
}

fn weights(out: &Path) -> Vec<f32> {
    let config = NetworkConfig::from_file(&out.join("../net.toml")).unwrap();
    let o = Overrides { network: Some(config), ..Overrides::default() };
    let spec = interpreter_spec("chair", Preset::Smoke, &o).unwrap();
    let trainer = InterpreterTrainer::new(spec, Skeleton::builtin("chair").unwrap(), out).unwrap();
    let model = trainer.new_model(&cpu_device());
    let record = burn::store::ModuleRecord::load(out.join("interpreter.bpk")).unwrap();
    let model = burn::module::Module::load_record(model, record);
    let mut w = tensor_values(model.output.weight.val());
    for layer in &model.hidden {
        w.extend(tensor_values(layer.weight.val()));
    }
    w
}

fn csv_steps(out: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect()
}

#[test]
fn a_killed_run_resumes_to_the_same_weights_as_an_uninterrupted_one() {
    let root = tempfile::tempdir().unwrap();
    let config = small_config(root.path());
    let (whole, killed) = (root.path().join("whole"), root.path().join("killed"));

    let status = train(&whole, &config).status().unwrap();
    assert!(status.success());

    let mut child = train(&killed, &config).spawn().unwrap();
    let t = Instant::now();
    while checkpoint_step(&killed) < 8 {
        assert!(t.elapsed() < Duration::from_secs(300), "no checkpoint appeared");
        assert!(child.try_wait().unwrap().is_none(), "the run finished before it could be killed");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let at_kill = checkpoint_step(&killed);
    assert!(at_kill < STEPS, "killed after the end");
    let out = train(&killed, &config).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(killed.join("training.json")).unwrap()).unwrap();
    assert!(report["resumed_from"].as_u64().unwrap() >= 8);
    assert_eq!(csv_steps(&killed), (1..=STEPS).collect::<Vec<_>>());
    let (a, b) = (weights(&whole), weights(&killed));
    let diff = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
    assert!(diff < 1e-5, "resumed weights differ by {diff}");

    // The run exported a model directory that states its recipe, and drew its loss curve.
    let contract = ModelJson::read(&killed.join("model").join(MODEL_JSON)).unwrap();
    assert_eq!(contract.training["steps"].as_u64(), Some(STEPS));
    assert!(killed.join("model").join(INTERPRETER_FILE).exists());
    assert!(std::fs::metadata(killed.join("loss.png")).unwrap().len() > 1000);
}

#[test]
fn the_loss_goes_down_and_a_changed_config_is_not_resumed() {
    let root = tempfile::tempdir().unwrap();
    let config = small_config(root.path());
    let out = root.path().join("run");
    let status = train(&out, &config).status().unwrap();
    assert!(status.success());
    let text = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let losses: Vec<f64> = text.lines().skip(1).map(|l| l.split(',').nth(1).unwrap().parse().unwrap()).collect();
    let head: f64 = losses[..4].iter().sum::<f64>() / 4.0;
    let tail: f64 = losses[losses.len() - 4..].iter().sum::<f64>() / 4.0;
    assert!(tail < head, "loss did not decrease: {head} -> {tail}");

    let mut other = NetworkConfig::from_file(&config).unwrap();
    other.training.learning_rate *= 2.0;
    std::fs::write(&config, toml::to_string(&other).unwrap()).unwrap();
    let out2 = train_steps(&out, &config, 30).output().unwrap();
    assert!(!out2.status.success());
    assert!(String::from_utf8_lossy(&out2.stderr).contains("another configuration"));
}

/// Stage 3 from the shipped chair model: the imported interpreter starts where the shipped one
/// is, a resumed run continues its metrics, and the export holds the estimator and a new interpreter.
#[test]
fn stage_3_fine_tunes_a_shipped_model_through_the_projection_layer_and_resumes() {
    let from = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/chair");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ft");
    let run = |steps: &str| {
        let status = Command::new(env!("CARGO_BIN_EXE_inn3d"))
            .args(["train", "--category", "chair", "--stage", "finetune", "--preset", "smoke", "--steps", steps])
            .arg("--from")
            .arg(&from)
            .arg("--out")
            .arg(&out)
            .env("RUST_LOG", "warn")
            .status()
            .unwrap();
        assert!(status.success());
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(out.join("training.json")).unwrap()).unwrap()
    };
    let first = run("10");
    assert_eq!(first["resumed_from"], serde_json::Value::Null);
    let second = run("20");
    assert_eq!(second["resumed_from"], 10);
    assert_eq!(csv_steps(&out), (1..=20).collect::<Vec<_>>());
    let before = second["initial_validation_pck"].as_f64().unwrap();
    assert!(before > 0.1, "the imported interpreter is the trained one, not a random one: {before}");
    let json = ModelJson::read(&out.join("model").join(MODEL_JSON)).unwrap();
    assert_eq!(json.training["finetune"]["steps"], 20);
    assert!(json.training["keypoints"].is_object(), "the stage-1 record is kept");
    let shipped = std::fs::read(from.join(INTERPRETER_FILE)).unwrap();
    assert_ne!(std::fs::read(out.join("model").join(INTERPRETER_FILE)).unwrap(), shipped);
    assert_eq!(
        std::fs::read(out.join("model/keypoints.onnx")).unwrap(),
        std::fs::read(from.join("keypoints.onnx")).unwrap()
    );
    // The interpreter for lifting labels is carried over, not fine-tuned.
    let labels = ModelJson::read(&from.join(MODEL_JSON)).unwrap().graphs.labels_interpreter;
    let source = from.join(labels.map_or(INTERPRETER_FILE.to_string(), |g| g.file));
    assert_eq!(
        std::fs::read(out.join("model").join(json.graphs.labels_interpreter.unwrap().file)).unwrap(),
        std::fs::read(source).unwrap()
    );
}

#[test]
fn a_full_stage_1_run_of_another_category_starts_from_the_shipped_chair_estimator() {
    use inn3d_model::train::keypoint_spec;
    let d = Overrides::default();
    let sofa = keypoint_spec("sofa", Preset::Full, &d).unwrap();
    assert_eq!(sofa.init_estimator.as_deref(), Some(Path::new("models/chair/keypoints.onnx")));
    assert_eq!(sofa.steps, 800);
    let chair = keypoint_spec("chair", Preset::Full, &d).unwrap();
    assert_eq!((chair.init_estimator, chair.steps), (None, 3_000));
    assert_eq!(keypoint_spec("sofa", Preset::Smoke, &d).unwrap().init_estimator, None, "smoke runs start fresh");
    let given = Overrides { init_estimator: Some("runs/x/model.onnx".into()), ..Overrides::default() };
    assert_eq!(keypoint_spec("chair", Preset::Full, &given).unwrap().init_estimator, Some("runs/x/model.onnx".into()));
    // Every category that names one can start from it: same trunk shapes as the shipped chair.
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let chair_onnx = std::fs::read(repo.join("models/chair/keypoints.onnx")).unwrap();
    for category in ["swivelchair", "bed", "sofa", "table", "car"] {
        let config = NetworkConfig::builtin(category).unwrap();
        assert_eq!(config.keypoints.warm_start_from.as_deref(), Some("chair"), "{category}");
        let k = Skeleton::builtin(category).unwrap().num_keypoints();
        let mut net = inn3d_model::nn::KeypointNet::new(&config.keypoints, k, &cpu_device());
        let copied =
            inn3d_model::export::import::keypoint_net_warm_start(&chair_onnx, &mut net, &cpu_device()).unwrap();
        assert!(copied.contains(&"head1".to_string()), "{category}: {copied:?}");
    }
}

#[test]
fn a_full_preset_draws_its_training_renders_as_the_category_config_says() {
    use inn3d_model::meshes::MeshSplit;
    use inn3d_model::render::{RenderChanges, RenderConfig};
    use inn3d_model::train::{finetune_spec, keypoint_spec};
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // The shipped table's recipe: half its training renders are the library's meshes.
    let config = NetworkConfig::builtin("table").unwrap();
    assert_eq!(config.renders, toml::from_str("meshes = \"runs/meshes-all\"\nmesh_probability = 0.5").unwrap());
    // The config survives its TOML form (what `--config` and model.json's recipe hold).
    assert_eq!(NetworkConfig::from_toml(&toml::to_string(&config).unwrap()).unwrap(), config);
    let with = |render: RenderChanges| Overrides { network: Some(config.clone()), render, ..Overrides::default() };

    let full = keypoint_spec("table", Preset::Full, &with(RenderChanges::default())).unwrap();
    let meshes = full.render.meshes.clone().expect("the config's meshes");
    assert_eq!(
        (meshes.library.as_path(), meshes.split, meshes.probability),
        (Path::new("runs/meshes-all"), MeshSplit::Train, 0.5)
    );
    assert_eq!(full.render.panel_probability, 0.0);
    // The same spec as a stick-figure config with the library given on the command line.
    let sticks = NetworkConfig { renders: RenderChanges::default(), ..config.clone() };
    let flags =
        RenderChanges { meshes: Some("runs/meshes-all".into()), mesh_probability: Some(0.5), ..Default::default() };
    let given = keypoint_spec(
        "table",
        Preset::Full,
        &Overrides { network: Some(sticks), render: flags, ..Overrides::default() },
    )
    .unwrap();
    assert_eq!(given.render, full.render);
    assert_eq!(given.init_estimator, full.init_estimator);
    // Smoke runs draw the default renders; the command line changes the preset's.
    assert_eq!(
        keypoint_spec("table", Preset::Smoke, &with(RenderChanges::default())).unwrap().render,
        RenderConfig::default()
    );
    let off = with(RenderChanges { mesh_probability: Some(0.0), panel_probability: Some(0.3), ..Default::default() });
    let off = keypoint_spec("table", Preset::Full, &off).unwrap().render;
    assert_eq!((off.meshes, off.panel_probability), (None, 0.3));

    // Stage 3 renders as stage 1 does, and refuses a model of another category.
    let stage3 =
        finetune_spec("table", &repo.join("models/table"), false, Preset::Full, &with(RenderChanges::default()))
            .unwrap();
    assert_eq!(stage3.render, full.render);
    assert_eq!(stage3.learning_rate, config.training.learning_rate, "stage 2's rate");
    let given = Overrides { learning_rate: Some(2e-4), ..with(RenderChanges::default()) };
    assert_eq!(
        finetune_spec("table", &repo.join("models/table"), false, Preset::Full, &given).unwrap().learning_rate,
        2e-4
    );
    let mut slower = config.clone();
    slower.training.finetune_learning_rate = Some(1e-4);
    let slower = Overrides { network: Some(slower), ..Overrides::default() };
    assert_eq!(
        finetune_spec("table", &repo.join("models/table"), false, Preset::Full, &slower).unwrap().learning_rate,
        1e-4
    );
    assert_eq!(
        finetune_spec("table", &repo.join("models/table"), true, Preset::Full, &slower).unwrap().learning_rate,
        1e-3,
        "scratch keeps stage 2's rate"
    );
    let err = finetune_spec("table", &repo.join("models/sofa"), false, Preset::Full, &with(RenderChanges::default()))
        .unwrap_err();
    assert!(err.to_string().contains("sofa model, not table"), "{err}");
    // A probability outside [0, 1] is refused where the config is read.
    let text = toml::to_string(&config).unwrap().replace("mesh_probability = 0.5", "mesh_probability = 2.0");
    let err = NetworkConfig::from_toml(&text).unwrap_err();
    assert!(err.to_string().contains("mesh_probability 2: a probability in [0, 1]"), "{err}");
}

#[test]
fn the_crop_size_of_a_head_on_the_backbone_sets_its_heatmap_grid() {
    use inn3d_model::train::head_spec;
    let weights = Path::new("unused.safetensors");
    let at = |input_size| Overrides { input_size, validation_samples: Some(40), ..Overrides::default() };
    let default = head_spec("chair", Preset::Full, &at(None), weights).unwrap();
    assert_eq!(default.network.keypoints.input_size, [120, 160]);
    assert_eq!(default.synth.heatmap_size, Some([30, 40]), "the grid the shipped interpreters read");
    assert_eq!(default.validation_samples, 40);
    let larger = head_spec("chair", Preset::Full, &at(Some([144, 192])), weights).unwrap();
    assert_eq!(larger.network.keypoints.input_size, [144, 192]);
    assert_eq!(larger.synth.heatmap_size, Some([36, 48]));
    let err = head_spec("chair", Preset::Full, &at(Some([98, 128])), weights).unwrap_err();
    assert!(err.to_string().contains("multiple of 4"), "{err}");
}
