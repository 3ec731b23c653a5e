//! Per-sample cost of the Zhou-perp baseline and of the pieces around it.
//! Run: `cargo bench -p inn3d-model --bench baseline`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use inn3d_model::baseline::{self, BaselineConfig};
use inn3d_model::camera;
use inn3d_model::skeleton::Skeleton;
use inn3d_model::synth::{Generator, SynthConfig};

fn bench(c: &mut Criterion) {
    for cat in ["chair", "sofa", "car"] {
        let s = Skeleton::builtin(cat).unwrap();
        let g = Generator::new(s.clone(), SynthConfig { salt_pepper: 0.05, ..Default::default() }, 1).unwrap();
        let geo = g.geometry();
        let samples: Vec<_> = (0..32).map(|i| g.sample(i).unwrap()).collect();
        let mut i = 0;
        c.bench_function(&format!("baseline/heatmaps/{cat}"), |b| {
            b.iter(|| {
                i = (i + 1) % samples.len();
                black_box(
                    baseline::fit_heatmaps(&s, &samples[i].heatmaps, &geo, &BaselineConfig::for_heatmaps()).unwrap(),
                )
            })
        });
        let weak = BaselineConfig { lm_iterations: 0, ..BaselineConfig::for_heatmaps() };
        c.bench_function(&format!("baseline/heatmaps_weak_only/{cat}"), |b| {
            b.iter(|| {
                i = (i + 1) % samples.len();
                black_box(baseline::fit_heatmaps(&s, &samples[i].heatmaps, &geo, &weak).unwrap())
            })
        });
        c.bench_function(&format!("synth/sample/{cat}"), |b| {
            b.iter(|| {
                i += 1;
                black_box(g.sample(i as u64).unwrap())
            })
        });
        let v = samples[0].params.to_vector();
        c.bench_function(&format!("camera/projection_jacobian/{cat}"), |b| {
            b.iter(|| black_box(camera::projection_jacobian(&s, v.as_slice()).unwrap()))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
