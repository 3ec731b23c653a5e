//! The networks and the projection layer in burn: shapes, the parameter codec, and agreement of
//! the differentiable projection (values and autodiff gradients) with `camera`.

use burn::prelude::*;
use inn3d_model::camera::{self, SkeletonParams};
use inn3d_model::nn::{
    Interpreter, KeypointNet, NetworkConfig, ParamCodec, ParamDecoder, ProjectionLayer, cpu_device,
    cpu_training_device, tensor_from, tensor_values,
};
use inn3d_model::skeleton::{BUILTIN, Skeleton};
use inn3d_model::synth::{Generator, SynthConfig};

fn samples(cat: &str, count: u64) -> (Skeleton, Vec<SkeletonParams>) {
    let g = Generator::new(Skeleton::builtin(cat).unwrap(), SynthConfig::default(), 3).unwrap();
    let params = (0..count).map(|i| g.sample(i).unwrap().params).collect();
    (g.skeleton, params)
}

fn flat(params: &[SkeletonParams]) -> Vec<f32> {
    params.iter().flat_map(|p| p.to_vector().iter().map(|&v| v as f32).collect::<Vec<_>>()).collect()
}

#[test]
fn every_category_has_a_valid_network_config() {
    for cat in BUILTIN {
        let c = NetworkConfig::builtin(cat).unwrap();
        assert_eq!(c.category, cat);
        let s = Skeleton::builtin(cat).unwrap();
        // The heatmaps cover the skeleton's input plane at 1/8, whatever the network's input resolution.
        let [w, h] = c.keypoints.heatmap_size();
        assert_eq!([w as u32 * 8, h as u32 * 8], s.image_size, "{cat}");
    }
    let err = NetworkConfig::from_toml("category = 1").unwrap_err();
    assert!(err.to_string().contains("invalid configuration"), "{err}");
}

#[test]
fn codec_round_trips_and_maps_ranges_to_unit_interval() {
    for cat in BUILTIN {
        let (skeleton, params) = samples(cat, 50);
        let codec = ParamCodec::new(&skeleton);
        assert_eq!(codec.len(), camera::num_params(skeleton.num_bases()));
        for p in &params {
            let n = codec.encode(p).unwrap();
            for (i, v) in n.iter().enumerate() {
                assert!(v.abs() <= 1.0 + 1e-4, "{cat} {}: {v}", codec.names[i]);
            }
            let back = codec.decode(&n).unwrap();
            let want = p.to_vector();
            for (i, (a, b)) in back.iter().zip(want.iter()).enumerate() {
                assert!((a - b).abs() <= 1e-4 * b.abs().max(1.0), "{cat} {}: {a} vs {b}", codec.names[i]);
            }
        }
        assert!(codec.decode(&[0.0; 3]).is_err());
    }
}

#[test]
fn projection_layer_matches_the_camera_model() {
    let device = cpu_device();
    for cat in BUILTIN {
        let (skeleton, params) = samples(cat, 16);
        let layer = ProjectionLayer::new(&skeleton, &device);
        let p = camera::num_params(skeleton.num_bases());
        let x = tensor_values(layer.forward(tensor_from(flat(&params), [params.len(), p], &device)));
        let n = skeleton.num_keypoints();
        for (b, sp) in params.iter().enumerate() {
            let want = camera::project(&skeleton, sp).unwrap();
            for i in 0..n {
                for axis in 0..2 {
                    let got = x[(b * 2 + axis) * n + i] as f64;
                    assert!(
                        (got - want[(axis, i)]).abs() < 1e-2,
                        "{cat} sample {b} kp {i}: {got} vs {}",
                        want[(axis, i)]
                    );
                }
            }
        }
    }
}

#[test]
fn projection_gradients_match_the_analytic_jacobian() {
    let device = cpu_training_device();
    for cat in ["chair", "car", "sofa"] {
        let (skeleton, params) = samples(cat, 4);
        let layer = ProjectionLayer::new(&skeleton, &device);
        let p = camera::num_params(skeleton.num_bases());
        let n = skeleton.num_keypoints();
        for sp in &params {
            let v: Vec<f64> = sp.to_vector().iter().copied().collect();
            let input = tensor_from(v.iter().map(|&x| x as f32).collect(), [1, p], &device).require_grad();
            // A fixed random-looking weighting of the 2N outputs: the gradient is J^T w.
            let w: Vec<f32> = (0..2 * n).map(|j| ((j * 37 % 11) as f32 - 5.0) / 5.0).collect();
            let weights = tensor_from(w.clone(), [1, 2, n], &device);
            let loss = (layer.forward(input.clone()) * weights).sum();
            let grads = loss.backward();
            let g = tensor_values(input.grad(&grads).unwrap());
            let (_, jac) = camera::projection_jacobian(&skeleton, &v).unwrap();
            for col in 0..p {
                let want: f64 =
                    (0..n).map(|i| jac[(2 * i, col)] * w[i] as f64 + jac[(2 * i + 1, col)] * w[n + i] as f64).sum();
                let tol = 2e-3 * want.abs().max(1.0);
                assert!(
                    (g[col] as f64 - want).abs() < tol,
                    "{cat} d/d{}: autodiff {} vs analytic {want}",
                    camera::param_name(skeleton.num_bases(), col),
                    g[col]
                );
            }
        }
    }
}

#[test]
fn decoder_matches_the_codec() {
    let device = cpu_device();
    let (skeleton, params) = samples("swivelchair", 8);
    let codec = ParamCodec::new(&skeleton);
    let normalised: Vec<f32> = params.iter().flat_map(|p| codec.encode(p).unwrap()).collect();
    let decoder = ParamDecoder::new(&codec, &device);
    let out = tensor_values(decoder.forward(tensor_from(normalised.clone(), [8, codec.len()], &device)));
    for (row, chunk) in normalised.chunks(codec.len()).enumerate() {
        let want = codec.decode(chunk).unwrap();
        for (i, w) in want.iter().enumerate() {
            let got = out[row * codec.len() + i] as f64;
            assert!((got - w).abs() < 1e-3 * w.abs().max(1.0), "{}: {got} vs {w}", codec.names[i]);
        }
    }
}

#[test]
fn networks_produce_the_configured_shapes() {
    let device = cpu_device();
    let mut config = NetworkConfig::builtin("car").unwrap();
    config.keypoints.input_size = [64, 32];
    config.keypoints.conv_channels = vec![4, 4, 8];
    config.keypoints.wide_channels = 8;
    config.keypoints.head_channels = [8, 8];
    config.keypoints.refinement = vec![16, 8, 16];
    let net = KeypointNet::new(&config.keypoints, 12, &device);
    let out = net.forward(Tensor::random([2, 3, 32, 64], burn::tensor::Distribution::Default, &device));
    assert_eq!(out.initial.dims(), [2, 12, 4, 8]);
    assert_eq!(out.refined.dims(), [2, 12, 4, 8]);
    let interp = Interpreter::new(&config.interpreter, 12, 4 * 8, 22, &device);
    assert_eq!(interp.forward(out.refined).dims(), [2, 22]);
}

#[test]
fn reprojection_loss_counts_only_visible_keypoints_and_vanishes_at_the_target() {
    use inn3d_model::nn::projection::reprojection_loss;
    let device = cpu_training_device();
    let (skeleton, params) = samples("bed", 2);
    let layer = ProjectionLayer::new(&skeleton, &device);
    let n = skeleton.num_keypoints();
    let p = camera::num_params(skeleton.num_bases());
    let input = tensor_from(flat(&params), [2, p], &device).require_grad();
    let projected = layer.forward(input.clone());
    let target = projected.clone().detach();
    let all = tensor_from(vec![1.0; 2 * n], [2, n], &device);
    assert!(tensor_values(reprojection_loss(projected.clone(), target.clone(), all.clone(), 100.0))[0].abs() < 1e-9);

    // Move keypoint 0 of sample 0 by (3, 4) pixels: 25 px² over 2N visible points, / 100².
    let mut shifted = tensor_values(target.clone());
    shifted[0] += 3.0;
    shifted[n] += 4.0;
    let shifted = tensor_from(shifted, [2, 2, n], &device);
    let loss = reprojection_loss(projected.clone(), shifted.clone(), all, 100.0);
    let want = 25.0 / (2 * n) as f32 / 1e4;
    assert!((tensor_values(loss.clone())[0] - want).abs() < 1e-6 * want.max(1.0) + 1e-7);
    let grads = loss.backward();
    assert!(tensor_values(input.grad(&grads).unwrap()).iter().any(|g| g.abs() > 0.0));

    // The same shift on a keypoint marked invisible costs nothing.
    let mut visible = vec![1.0; 2 * n];
    visible[0] = 0.0;
    let visible = tensor_from(visible, [2, n], &device);
    assert!(tensor_values(reprojection_loss(projected, shifted, visible, 100.0))[0].abs() < 1e-6);
}

/// The category's config with a keypoint estimator small enough to train in a test: 32×32
/// input, three 4-channel convolutions (4×4 heatmaps), an 8-wide refinement.
fn tiny_keypoint_config(category: &str) -> NetworkConfig {
    let mut config = NetworkConfig::builtin(category).unwrap();
    config.keypoints.input_size = [32, 32];
    config.keypoints.conv_channels = vec![4, 4, 4];
    config.keypoints.wide_channels = 4;
    config.keypoints.head_channels = [4, 4];
    config.keypoints.refinement = vec![8];
    config
}

#[test]
fn heatmap_loss_trains_the_keypoint_net_towards_its_targets() {
    use burn::optim::{AdamConfig, GradientsParams};
    use inn3d_model::nn::keypoint_net::heatmap_loss;
    let device = cpu_training_device();
    device.seed(3);
    let config = tiny_keypoint_config("chair");
    let mut net = KeypointNet::new(&config.keypoints, 2, &device);
    let image = Tensor::random([2, 3, 32, 32], burn::tensor::Distribution::Default, &device);
    let mut target = vec![0.0f32; 2 * 2 * 4 * 4];
    target[5] = 1.0;
    target[16 + 10] = 1.0;
    let target = tensor_from(target, [2, 2, 4, 4], &device);
    let mut optim = AdamConfig::new().init();
    let first = tensor_values(heatmap_loss(&net.forward(image.clone()), target.clone()))[0];
    for _ in 0..30 {
        let loss = heatmap_loss(&net.forward(image.clone()), target.clone());
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(1e-2, net, grads);
    }
    let last = tensor_values(heatmap_loss(&net.forward(image), target))[0];
    assert!(last < 0.5 * first, "heatmap loss {first} -> {last}");
}

/// Layers that start at zero (the residual refinement's last layer, the heatmap head's output
/// layer) must still learn: zeroed after init through `Param::map`, they once had no gradient,
/// and the refinement of every shipped residual config stayed exactly the identity.
#[test]
fn zero_initialised_layers_still_learn() {
    use burn::optim::{AdamConfig, GradientsParams};
    use inn3d_model::nn::keypoint_net::heatmap_loss;
    use inn3d_model::nn::{HeatmapHead, HeatmapHeadConfig};
    let device = cpu_training_device();
    device.seed(5);
    let config = tiny_keypoint_config("sofa");
    assert!(config.keypoints.refinement_residual);
    let mut net = KeypointNet::new(&config.keypoints, 2, &device);
    let image = Tensor::random([2, 3, 32, 32], burn::tensor::Distribution::Default, &device);
    let target = Tensor::random([2, 2, 4, 4], burn::tensor::Distribution::Default, &device);
    let mut optim = AdamConfig::new().init();
    for _ in 0..3 {
        let loss = heatmap_loss(&net.forward(image.clone()), target.clone());
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(1e-2, net, grads);
    }
    let out = net.forward(image);
    let correction = tensor_values((out.refined - out.initial).abs().max())[0];
    assert!(correction > 0.0, "the residual refinement never left zero");

    let mut head =
        HeatmapHead::new(&HeatmapHeadConfig { channels: 4, blocks: 1 }, &[(3, 4), (5, 8)], [8, 8], 2, &device);
    let levels = || {
        vec![
            Tensor::random([2, 3, 8, 8], burn::tensor::Distribution::Default, &device),
            Tensor::random([2, 5, 4, 4], burn::tensor::Distribution::Default, &device),
        ]
    };
    let (a, b) = (levels(), levels());
    let mut optim = AdamConfig::new().init();
    for _ in 0..3 {
        let loss = (head.forward(a.clone()) - 1.0).powi_scalar(2).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &head);
        head = optim.step(1e-2, head, grads);
    }
    // The output depends on the input again: the output layer's weights left zero.
    let spread = tensor_values((head.forward(a) - head.forward(b)).abs().max())[0];
    assert!(spread > 0.0, "the head's output layer never left zero");
}
