//! Training batches for the interpreter, streamed from `synth::Generator`.
//!
//! Sample `i` of a batch at step `s` is training example `(s·B + i) mod N` of a set of `N`
//! distinct synthetic objects; its salt-and-pepper level is drawn uniformly from `[0, max]` and
//! its noise pattern seeded by `(seed, s, i)`, so every epoch sees fresh noise and a resumed run
//! sees exactly the batches an uninterrupted one would.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::Result;
use crate::nn::ParamCodec;
use crate::skeleton::Skeleton;
use crate::synth::{Generator, Sample, add_salt_and_pepper};

/// Row-major buffers of one batch.
#[derive(Debug, Clone)]
pub struct SynthBatch {
    pub size: usize,
    /// `[B, K, H, W]`.
    pub heatmaps: Vec<f32>,
    /// Normalised parameters `[B, P]`.
    pub targets: Vec<f32>,
    /// Unperturbed 3D keypoints in the object frame, `[B, 3, N]`.
    pub shapes: Vec<f32>,
    /// Squared diagonal of each sample's skeleton, `[B]`.
    pub diagonal_sq: Vec<f32>,
}

/// Which training examples and noise a batch holds.
#[derive(Debug, Clone, Copy)]
pub struct BatchPlan {
    pub step: u64,
    pub batch_size: usize,
    /// Distinct training objects (`None`: a new object for every sample).
    pub train_set: Option<u64>,
    pub salt_pepper_max: f64,
    /// Seed of the noise patterns (independent of the generator's seed).
    pub noise_seed: u64,
}

/// Builds the batch of `plan` (samples generated in parallel).
pub fn synth_batch(generator: &Generator, codec: &ParamCodec, plan: &BatchPlan) -> Result<SynthBatch> {
    let samples: Vec<Sample> = (0..plan.batch_size)
        .into_par_iter()
        .map(|i| {
            let flat = plan.step * plan.batch_size as u64 + i as u64;
            let index = plan.train_set.map_or(flat, |n| flat % n);
            let mut sample = generator.sample(index)?;
            let mut rng = ChaCha8Rng::seed_from_u64(plan.noise_seed ^ 0x5A17_5A17);
            rng.set_stream(flat);
            let level = if plan.salt_pepper_max > 0.0 { rng.random_range(0.0..=plan.salt_pepper_max) } else { 0.0 };
            add_salt_and_pepper(&mut sample.heatmaps, level, &mut rng);
            Ok(sample)
        })
        .collect::<Result<_>>()?;
    batch_from_samples(&generator.skeleton, codec, &samples)
}

/// Packs samples (whatever their noise) into batch buffers.
pub fn batch_from_samples(skeleton: &Skeleton, codec: &ParamCodec, samples: &[Sample]) -> Result<SynthBatch> {
    let mut batch = SynthBatch {
        size: samples.len(),
        heatmaps: Vec::new(),
        targets: Vec::new(),
        shapes: Vec::new(),
        diagonal_sq: Vec::new(),
    };
    for s in samples {
        batch.heatmaps.extend_from_slice(&s.heatmaps);
        batch.targets.extend(codec.encode(&s.params)?);
        let y = skeleton.shape(s.params.alpha.as_slice())?;
        for row in 0..3 {
            batch.shapes.extend(y.row(row).iter().map(|&v| v as f32));
        }
        batch.diagonal_sq.push(Skeleton::diagonal(&y).powi(2) as f32);
    }
    Ok(batch)
}
