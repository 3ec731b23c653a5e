//! The renderer's labels and visibility, and the crop that brings a camera image back to the
//! network input exactly as training saw it.

use inn3d_model::camera::project_shape;
use inn3d_model::crop::{BoxXywh, CropWindow};
use inn3d_model::render::{RenderConfig, Renderer};
use inn3d_model::skeleton::Skeleton;
use inn3d_model::synth::SynthConfig;

fn renderer(config: RenderConfig) -> Renderer {
    Renderer::new(Skeleton::builtin("chair").unwrap(), SynthConfig::default(), config, 5).unwrap()
}

fn clean() -> RenderConfig {
    RenderConfig::plain()
}

#[test]
fn labels_are_the_projected_3d_keypoints_and_renders_are_deterministic() {
    let r = renderer(RenderConfig::default());
    let s = Skeleton::builtin("chair").unwrap();
    let centre = [s.image_size[0] as f64 / 2.0, s.image_size[1] as f64 / 2.0];
    for i in 0..8 {
        let a = r.render(i).unwrap();
        let x = project_shape(&a.sample.keypoints_3d, &a.sample.params, centre).unwrap();
        assert_eq!(x, a.sample.keypoints_2d, "sample {i}");
        assert_eq!((a.width, a.height), (240, 320));
        assert_eq!(a.rgb.len(), 240 * 320 * 3);
        let b = r.render(i).unwrap();
        assert_eq!(a.rgb, b.rgb, "same index, same image");
    }
}

#[test]
fn visibility_follows_the_z_buffer() {
    // Without occluders, a keypoint's own sphere is the nearest surface at its pixel, unless
    // the object hides it from itself; an occluding bar in front can only hide more.
    let plain = renderer(clean());
    let occluded = renderer(RenderConfig { occluder_probability: 1.0, ..clean() });
    let (mut visible_plain, mut visible_occluded, mut total) = (0, 0, 0);
    for i in 0..40 {
        let a = plain.render(i).unwrap();
        let b = occluded.render(i).unwrap();
        for (va, vb) in a.visible.iter().zip(&b.visible) {
            assert!(*va || !*vb, "sample {i}: an occluder cannot reveal a hidden keypoint");
            visible_plain += *va as usize;
            visible_occluded += *vb as usize;
            total += 1;
        }
    }
    assert!(visible_plain as f64 > 0.7 * total as f64, "{visible_plain} of {total} visible without occluders");
    assert!(visible_occluded < visible_plain, "occluders hide keypoints ({visible_occluded} vs {visible_plain})");
}

#[test]
fn the_crop_of_a_pasted_render_is_what_training_saw() {
    let r = renderer(RenderConfig::default());
    let s = r.render(3).unwrap();
    let (fw, fh, ox, oy) = (640usize, 480usize, 301usize, 97usize);
    let mut frame = vec![0u8; fw * fh * 3];
    for row in 0..s.height {
        let dst = 3 * ((oy + row) * fw + ox);
        frame[dst..dst + 3 * s.width].copy_from_slice(&s.rgb[row * s.width * 3..(row + 1) * s.width * 3]);
    }
    let detection = BoxXywh {
        cx: (ox + s.width / 2) as f64,
        cy: (oy + s.height / 2) as f64,
        width: s.width as f64,
        height: s.height as f64,
    };
    let window = CropWindow::new(detection, 1.0, [240, 320], [fw, fh]).unwrap();
    let mut crop = Vec::new();
    window.sample_rgb8(&frame, [fw, fh], [120, 160], &mut crop).unwrap();
    let expected = s.planar_f32_shrunk(2);
    let worst = crop.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-5, "crop differs from the training input by {worst}");
    // Plane ↔ image coordinates invert each other and put the labels on the frame.
    let image = window.plane_to_image(&s.sample.keypoints_2d);
    assert!((image[(0, 0)] - (s.sample.keypoints_2d[(0, 0)] + ox as f64)).abs() < 1e-9);
    let back = window.image_to_plane(&image);
    assert!((back - &s.sample.keypoints_2d).abs().max() < 1e-9);
    // At the crop-size study's other sizes (not a whole factor of the plane) training resamples
    // the render with the same sampler, so the camera's crop is again what training saw.
    for size in [[96, 128], [144, 192], [192, 256]] {
        let mut crop = Vec::new();
        window.sample_rgb8(&frame, [fw, fh], size, &mut crop).unwrap();
        let expected = s.network_input(size[0]);
        assert_eq!(expected.len(), 3 * size[0] * size[1]);
        let worst = crop.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(worst < 1e-5, "{size:?}: crop differs from the training input by {worst}");
    }
}

#[test]
fn bad_boxes_are_refused_with_a_reason() {
    let ok = BoxXywh { cx: 100.0, cy: 100.0, width: 50.0, height: 80.0 };
    for (b, why) in [
        (BoxXywh { width: 0.0, ..ok }, "empty"),
        (BoxXywh { cx: f64::NAN, ..ok }, "not finite"),
        (BoxXywh { cx: 2000.0, ..ok }, "outside"),
    ] {
        let e = CropWindow::new(b, 1.0, [240, 320], [640, 480]).unwrap_err().to_string();
        assert!(e.contains(why), "{e}");
    }
    // A box partly outside the image is fine: the outside reads as zeros.
    let edge = CropWindow::new(BoxXywh { cx: 5.0, ..ok }, 1.0, [240, 320], [640, 480]).unwrap();
    let mut crop = Vec::new();
    edge.sample_rgb8(&vec![255u8; 640 * 480 * 3], [640, 480], [12, 16], &mut crop).unwrap();
    assert_eq!(crop[0], 0.0);
    assert!(crop.iter().any(|&v| v > 0.99));
}

#[test]
fn jpeg_artefacts_change_pixels_a_little_and_deterministically() {
    let mut config = clean();
    let plain = renderer(config.clone()).render(3).unwrap();
    config.degradation.jpeg_probability = 1.0;
    config.degradation.jpeg_quality = [30, 30];
    let r = renderer(config);
    let (a, b) = (r.render(3).unwrap(), r.render(3).unwrap());
    assert_eq!(a.rgb, b.rgb, "same index, same artefacts");
    assert_eq!(a.sample.keypoints_2d, plain.sample.keypoints_2d, "labels do not move");
    let diff: f64 =
        a.rgb.iter().zip(&plain.rgb).map(|(x, y)| (*x as f64 - *y as f64).abs()).sum::<f64>() / a.rgb.len() as f64;
    assert!(diff > 0.3 && diff < 12.0, "mean absolute change {diff:.2} levels");
}

#[test]
fn a_triangle_covers_its_inside_with_interpolated_depth() {
    use inn3d_model::render::raster::{Canvas, Material, Projected};
    let mut canvas = Canvas::new(20, 20);
    let at = |x, y, depth| Projected { x, y, depth, radius: 0.0, world_radius: 0.0 };
    let m = Material { albedo: [1.0; 3], ambient: 0.5, light: [0.0, 0.0, -1.0], light_colour: [1.0; 3] };
    canvas.triangle([at(2.0, 2.0, 1.0), at(18.0, 2.0, 1.0), at(2.0, 18.0, 3.0)], [0.0, 0.0, 1.0], &m);
    // Pixel (5, 5) has its centre at (5.5, 5.5): 3.5/16 of the way from the top edge to the apex.
    assert!((canvas.depth_at(5.0, 5.0) - (1.0 + 2.0 * 3.5 / 16.0)).abs() < 1e-6);
    assert_eq!(canvas.depth_at(15.0, 15.0), f32::INFINITY, "beyond the hypotenuse");
    assert_eq!(canvas.depth_at(1.0, 10.0), f32::INFINITY, "left of the triangle");
    // The normal faces away from the camera: it is turned round, so the face is lit (not black).
    assert_eq!(&canvas.rgb[3 * (5 * 20 + 5)..][..3], [255, 255, 255]);
}

#[test]
fn panels_keep_the_labels_and_can_only_hide_keypoints() {
    use inn3d_model::render::panels::panels;
    for (category, count) in [("chair", 2), ("swivelchair", 2), ("sofa", 4), ("bed", 2), ("table", 1), ("car", 7)] {
        assert_eq!(panels(&Skeleton::builtin(category).unwrap()).len(), count, "{category}");
    }
    for category in ["chair", "sofa", "car"] {
        let make = |panel_probability| {
            let config = RenderConfig { panel_probability, ..clean() };
            Renderer::new(Skeleton::builtin(category).unwrap(), SynthConfig::default(), config, 5).unwrap()
        };
        let (plain, solid) = (make(0.0), make(1.0));
        let (mut hidden_plain, mut hidden_solid, mut changed) = (0, 0, 0usize);
        for i in 0..30 {
            let (a, b) = (plain.render(i).unwrap(), solid.render(i).unwrap());
            assert_eq!(a.sample.keypoints_2d, b.sample.keypoints_2d, "{category} {i}: labels");
            for (va, vb) in a.visible.iter().zip(&b.visible) {
                assert!(*va || !*vb, "{category} {i}: a panel cannot reveal a hidden keypoint");
                hidden_plain += !*va as usize;
                hidden_solid += !*vb as usize;
            }
            changed += a.rgb.chunks(3).zip(b.rgb.chunks(3)).filter(|(p, q)| p != q).count();
        }
        assert!(hidden_solid > hidden_plain, "{category}: panels hide keypoints ({hidden_plain} -> {hidden_solid})");
        // Panels cover a real part of the frame: at least 2 % of 30 renders' pixels.
        assert!(changed > 30 * 240 * 320 / 50, "{category}: {changed} pixels changed");
    }
}

#[test]
fn a_detectors_box_moves_the_labels_with_the_object_and_cuts_some_at_the_frame() {
    use inn3d_model::heatmap;
    use inn3d_model::render::BoxJitter;
    let exact = renderer(clean());
    let jittered = renderer(RenderConfig { box_jitter: BoxJitter::detector(), ..clean() });
    let always_cut = renderer(RenderConfig {
        box_jitter: BoxJitter { truncation_probability: 1.0, ..BoxJitter::detector() },
        ..clean()
    });
    let g = exact.generator.geometry();
    let (mut moved, mut outside) = (0, 0);
    for i in 0..30 {
        let (a, b) = (exact.render(i).unwrap(), jittered.render(i).unwrap());
        assert_eq!(a.sample.keypoints_3d, b.sample.keypoints_3d, "same object");
        // The labels are one similarity of the exact ones: distances between keypoints scale alike.
        let dist = |x: &nalgebra::Matrix2xX<f64>, p: usize, q: usize| (x.column(p) - x.column(q)).norm();
        let ratio = dist(&b.sample.keypoints_2d, 0, 1) / dist(&a.sample.keypoints_2d, 0, 1);
        assert!((1.0 / 1.1 - 1e-9..=1.1 + 1e-9).contains(&ratio), "{i}: scale {ratio}");
        for (p, q) in [(2, 3), (4, 9)] {
            let r = dist(&b.sample.keypoints_2d, p, q) / dist(&a.sample.keypoints_2d, p, q);
            assert!((r - ratio).abs() < 1e-9, "{i}: {r} vs {ratio}");
        }
        moved += (a.sample.keypoints_2d != b.sample.keypoints_2d) as usize;
        // Heatmap targets follow the moved labels.
        assert_eq!(b.sample.heatmaps, heatmap::render(&b.sample.keypoints_2d, &g, 1.0), "{i}");
        // Cut objects: some keypoints leave the frame, and those are never visible.
        let c = always_cut.render(i).unwrap();
        let (w, h) = (c.width as f64, c.height as f64);
        for (k, p) in c.sample.keypoints_2d.column_iter().enumerate() {
            if p[0] < 0.0 || p[1] < 0.0 || p[0] >= w || p[1] >= h {
                outside += 1;
                assert!(!c.visible[k], "{i}: keypoint {k} outside the frame is not visible");
            }
        }
    }
    assert_eq!(moved, 30);
    assert!(outside >= 30, "every cut object loses a keypoint or more: {outside}");
}

/// Real photos behind the object: with a folder of photos, every background is a window of one
/// of them (the labels unchanged, the renders deterministic); a missing or empty folder falls
/// back to the procedural backgrounds, and the loader's error says how to get photos.
#[test]
fn background_photos_are_used_when_given_and_fall_back_when_absent() {
    use inn3d_model::render::photo_background::{PhotoBackgrounds, PhotoSource};
    let dir = tempfile::tempdir().unwrap();
    // One photo of a single colour that the procedural backgrounds never paint everywhere.
    let photo = image::RgbImage::from_pixel(400, 300, image::Rgb([7, 200, 9]));
    photo.save(dir.path().join("green.png")).unwrap();
    std::fs::write(dir.path().join("notes.txt"), "not a photo").unwrap();
    let with_photos = |probability| RenderConfig {
        background_photos: Some(PhotoSource { dir: dir.path().to_path_buf(), probability }),
        ..clean()
    };
    let photos = renderer(with_photos(1.0));
    assert_eq!(photos.background_photos(), 1);
    let procedural = renderer(clean());
    for i in 0..4 {
        let a = photos.render(i).unwrap();
        let b = procedural.render(i).unwrap();
        assert_eq!(a.sample.keypoints_2d, b.sample.keypoints_2d, "labels do not depend on the background");
        assert_eq!(a.rgb, photos.render(i).unwrap().rgb, "deterministic");
        let green = a.rgb.chunks_exact(3).filter(|p| *p == [7, 200, 9]).count();
        assert!(green > a.rgb.len() / 3 / 4, "render {i}: {green} photo pixels");
        assert!(b.rgb.chunks_exact(3).filter(|p| *p == [7, 200, 9]).count() < 10);
    }
    // Probability 0 of the folder, and a missing or empty folder: the procedural renders exactly.
    let empty = tempfile::tempdir().unwrap();
    for (config, what) in [
        (with_photos(0.0), "probability 0"),
        (
            RenderConfig {
                background_photos: Some(PhotoSource { dir: "/no/such/folder".into(), probability: 1.0 }),
                ..clean()
            },
            "missing",
        ),
        (
            RenderConfig {
                background_photos: Some(PhotoSource { dir: empty.path().into(), probability: 1.0 }),
                ..clean()
            },
            "empty",
        ),
    ] {
        let r = renderer(config);
        assert_eq!(r.render(2).unwrap().rgb, procedural.render(2).unwrap().rgb, "{what}");
    }
    let err = PhotoBackgrounds::load(empty.path()).unwrap_err().to_string();
    assert!(err.contains("holds no PNG or JPEG photo") && err.contains("scripts/fetch-backgrounds"), "{err}");
    let err = PhotoBackgrounds::load(std::path::Path::new("/no/such/folder")).unwrap_err().to_string();
    assert!(err.contains("not a readable folder"), "{err}");
}

#[test]
fn cantilever_chairs_and_tables_in_front_keep_the_labels_and_only_change_the_image() {
    use inn3d_model::render::BoxJitter;
    // With box jitter too, so the frame is projected as the keypoints are.
    let base = RenderConfig { box_jitter: BoxJitter::detector(), ..clean() };
    let stick = renderer(base.clone());
    let cantilever = renderer(RenderConfig { cantilever_probability: 1.0, ..base.clone() });
    let table = renderer(RenderConfig { table_occluder_probability: 1.0, ..base });
    let (mut changed, mut hidden_stick, mut hidden_table) = (0usize, 0, 0);
    for i in 0..20 {
        let (a, b, c) = (stick.render(i).unwrap(), cantilever.render(i).unwrap(), table.render(i).unwrap());
        assert_eq!(a.sample.keypoints_2d, b.sample.keypoints_2d, "{i}: labels");
        assert_eq!(a.sample.keypoints_2d, c.sample.keypoints_2d, "{i}: labels");
        changed += a.rgb.chunks(3).zip(b.rgb.chunks(3)).filter(|(p, q)| p != q).count();
        for (va, vc) in a.visible.iter().zip(&c.visible) {
            assert!(*va || !*vc, "{i}: a table in front cannot reveal a hidden keypoint");
            hidden_stick += !*va as usize;
            hidden_table += !*vc as usize;
        }
    }
    assert!(changed > 20 * 240 * 320 / 50, "the cantilever frame and cushion change the image ({changed} pixels)");
    assert!(hidden_table > hidden_stick, "tables hide keypoints ({hidden_stick} -> {hidden_table})");
    // Off, nothing changes: the renders of every recipe without them stay byte-identical.
    let off = renderer(RenderConfig { cantilever_probability: 0.0, table_occluder_probability: 0.0, ..clean() });
    assert_eq!(off.render(3).unwrap().rgb, renderer(clean()).render(3).unwrap().rgb);
    // A skeleton without four legs is drawn as before.
    let make = |p| {
        let config = RenderConfig { cantilever_probability: p, ..clean() };
        Renderer::new(Skeleton::builtin("swivelchair").unwrap(), SynthConfig::default(), config, 5).unwrap()
    };
    assert_eq!(make(1.0).render(2).unwrap().rgb, make(0.0).render(2).unwrap().rgb);
}
