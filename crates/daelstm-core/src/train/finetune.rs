//! The DAE-LSTM's fine-tuning loss (section 3.3): eq. 2 on its filtered predictions, some of
//! them made from its own fed-back poses, plus eq. 1 on the window's poses with joints dropped,
//! and the gradients of both, the LSTM stack's written out by hand.

use burn::optim::GradientsParams;
use burn::prelude::*;

use crate::model::active_rate;
use crate::model::dae::corrupt;
use crate::model::dae_lstm::DaeLstm;
use crate::model::next_pose::{NextPose, add_noise, split_next_pose, squared_error};
use crate::train::bptt;

impl DaeLstm {
    /// The fine-tuning loss: eq. 2 on the filtered predictions of the (noisy) inputs, the last
    /// `objective.fed_back` of them made from the model's own predictions
    /// ([`Self::forward_fed_back`]), with [`Objective::speed`]'s term on those, plus eq. 1 on the
    /// window's poses with joints dropped by `mask` (`[batch * time, features]`).
    pub fn loss(&self, clean: Tensor<3>, objective: Objective, mask: Tensor<2>) -> Tensor<1> {
        let (seen, target) = split_next_pose(clean.clone());
        let predicted = self.forward_fed_back(
            add_noise(seen.clone(), objective.input_noise),
            objective.fed_back,
            &objective.given,
        );
        objective.prediction_loss(predicted, target, seen) + self.reconstruction_loss(clean, mask)
    }

    /// Eq. 1 on the window's poses with joints dropped by `mask`.
    pub(crate) fn reconstruction_loss(&self, clean: Tensor<3>, mask: Tensor<2>) -> Tensor<1> {
        let [batch, time, features] = clean.dims();
        let poses = clean.reshape([batch * time, features]);
        self.dae.loss(poses.clone(), corrupt(poses, mask, 0.0))
    }

    /// Whether [`Self::loss_and_grads`] covers fine-tuning windows of `time` frames (inputs and
    /// target) with `fed_back` of them fed back: always without fed-back frames; with them when
    /// no dropout between layers is on (fine-tuning turns it off) and at least two seed frames
    /// are left.
    pub fn hand_written_backward(&self, time: usize, fed_back: usize) -> bool {
        fed_back == 0
            || (active_rate(self.lstm.stack_dropout()) == 0.0
                && self.dae.dropout_rate() == 0.0
                && time >= fed_back + 3)
    }

    /// [`Self::loss`] and the gradient of every parameter: the LSTM stack back-propagated by hand
    /// ([`bptt`]), and with `fed_back` frames the read-out and the D-AE of the rollout too
    /// (`bptt::train_step_fed_back`); the rest and both losses by burn's graph. Equal (within
    /// rounding) to burn's `backward` on [`Self::loss`], several times faster on the CPU. See
    /// [`Self::hand_written_backward`] for what it covers.
    pub fn loss_and_grads(
        &self,
        clean: Tensor<3>,
        objective: Objective,
        mask: Tensor<2>,
    ) -> (Tensor<1>, GradientsParams) {
        let fed_back = objective.fed_back;
        let (clean_seen, target) = split_next_pose(clean.clone());
        let seen = add_noise(clean_seen.clone(), objective.input_noise);
        let lstm = self.lstm.layers();
        let layers = lstm.stack;
        let filter = |predicted: Tensor<3>| {
            let [batch, time, features] = predicted.dims();
            let flat = predicted.reshape([batch * time, features]);
            self.dae.forward(flat).reshape([batch, time, features])
        };
        if fed_back > 0 {
            let [_, time, _] = seen.dims();
            let fed = seen.clone().slice(s![.., 0..time - fed_back - 1, ..]);
            let parts = bptt::Rollout {
                layers,
                read_out: self.lstm.output(),
                residual: self.lstm.residual(),
                filter_hidden: self.dae.hidden(),
                filter_output: self.dae.output(),
                residual_filter: self.dae.residual(),
                given: &objective.given,
            };
            return bptt::train_step_fed_back(self, &parts, seen, fed_back, |top, rolled| {
                let seeded = filter(self.lstm.decode(top, fed));
                let predicted = Tensor::cat(vec![seeded, rolled], 1);
                objective.prediction_loss(predicted, target, clean_seen)
                    + self.reconstruction_loss(clean, mask)
            });
        }
        let fed = seen.clone();
        bptt::train_step(
            self,
            layers,
            active_rate(self.lstm.stack_dropout()),
            seen,
            |top| {
                let filtered = filter(self.lstm.decode(top, fed));
                objective.prediction_loss(filtered, target, clean_seen)
                    + self.reconstruction_loss(clean, mask)
            },
        )
    }
}

/// What the fine-tuning loss asks of a window's predictions, besides its frames and mask.
#[derive(Clone, Debug, Default)]
pub struct Objective {
    /// Standard deviation of the Gaussian noise on the inputs the data feeds.
    pub input_noise: f64,
    /// Last inputs of the window that are the model's own previous predictions.
    pub fed_back: usize,
    /// Weight of the speed term on the fed-back frames: the squared difference between each
    /// predicted frame-to-frame step's length and the truth's. Eq. 2 alone rewards slowing down
    /// where the direction of motion is uncertain, which is how a rollout fades into a frozen
    /// mean pose (the energy ratio of `docs/results.md`); this term charges the lost speed
    /// whatever the direction. Not in the paper (0).
    pub speed: f64,
    /// Weight of the posture term on the fed-back frames: per joint feature, the squared
    /// amount by which the rollout's mean over those frames leaves the truth's mean by more
    /// than [`POSTURE_MARGIN`] of the truth's standard deviations there. A seated eater whose
    /// legs slowly straighten pays it, as its still legs have almost no spread; a speaker's
    /// gesturing arms leave their mean freely, so the term does not pay them to stop. Not in
    /// the paper (0).
    pub posture: f64,
    /// Weight of the energy term on the fed-back frames: each window's energy ratio, its mean
    /// step length over those frames against the truth's, charged by its squared distance
    /// from one. The speed term charges absolute lengths, so an action whose steps are a third as
    /// long pays a ninth as much for the same share lost; this charges every action's share
    /// alike. Not in the paper (0).
    pub energy: f64,
    /// Exponent of each predicted frame's weight against zero-velocity's error at that frame
    /// over the batch, or of each feature's of each window's frame ([`Self::relative_unit`];
    /// the last clean pose held: a seed frame's own input, or on the rollout the seed's last
    /// frame). 0 weighs every frame alike (eq. 2, the paper). 1 charges each frame by
    /// its error's ratio to zero-velocity's, so that a rollout's first frames, whose squared
    /// errors are a tenth to a fortieth of its last ones' (zero-velocity's at 80 ms against 1 s),
    /// count as much: eq. 2 leaves them almost nothing of the gradient, while Table 2 scores them
    /// as much as the others. Not in the paper.
    pub relative: f64,
    /// What each of those weights covers, and so what zero-velocity's error is pooled over.
    pub relative_unit: RelativeUnit,
    /// Features that the data gives on fed-back frames too: a steerable model's controls.
    pub given: Vec<usize>,
    /// Features the posture term reads ([`TrainData::posture_features`]); empty reads all.
    ///
    /// [`TrainData::posture_features`]: crate::train::data::TrainData::posture_features
    pub pose: Vec<usize>,
}

/// How far, in the truth's standard deviations over the fed-back frames, the rollout's mean
/// may leave the truth's before [`Objective::posture`] charges it. With no margin the term
/// froze the speaker, and with 2 the walker lost its class; with 3 the eater stays seated
/// and every action moves (`docs/experiments/2026-12-24-posture-term.md`).
pub const POSTURE_MARGIN: f64 = 3.0;

/// The least truth step length [`Objective::energy`] divides by, as a share of the batch's mean:
/// a window held still would otherwise charge any motion without bound.
pub const ENERGY_FLOOR: f64 = 0.25;

/// What one weight of [`Objective::relative`] covers: per feature, a joint that zero-velocity
/// predicts well in one window pays more for each unit of error there.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RelativeUnit {
    /// One weight per frame of the window, zero-velocity's error pooled over the batch: the
    /// rollout's horizons weighed against each other.
    #[default]
    Frame,
    /// One per feature of each window's frame: a joint the actor holds still pays for drifting
    /// as a moving one pays for missing its motion.
    Feature,
}

impl RelativeUnit {
    /// Whether this is [`RelativeUnit::Frame`], which runs saved before the unit existed use.
    pub fn is_frame(&self) -> bool {
        *self == RelativeUnit::Frame
    }
}

impl Objective {
    /// Eq. 2 on `predicted` against `target` (`[batch, time, features]`; frames or features
    /// weighed by [`Self::relative`] against the clean inputs `seen`), plus the speed, posture and
    /// energy terms.
    fn prediction_loss(
        &self,
        predicted: Tensor<3>,
        target: Tensor<3>,
        seen: Tensor<3>,
    ) -> Tensor<1> {
        let [_, time, _] = predicted.dims();
        // The rollout's steps, from the last seeded prediction on.
        let from = time - (self.fed_back + 1).min(time);
        let eq2 = if self.relative == 0.0 {
            squared_error(predicted.clone(), target.clone())
        } else {
            let units = self.unit_weights(&target, &seen, from);
            let squared = (predicted.clone() - target.clone()).powi_scalar(2);
            match self.relative_unit {
                RelativeUnit::Frame => (squared.sum_dim(2) * units).mean(),
                RelativeUnit::Feature => (squared * units).sum_dim(2).mean(),
            }
        };
        if time - from < 2 {
            return eq2;
        }
        let mut loss = eq2;
        if self.posture != 0.0 {
            // The joint features' column indices, built once for both tensors.
            let at: Vec<i32> = self.pose.iter().map(|&k| k as i32).collect();
            let at = (!at.is_empty())
                .then(|| Tensor::<1, Int>::from_ints(at.as_slice(), &target.device()));
            let pick = |x: Tensor<3>| {
                let x = x.slice(s![.., from..time, ..]);
                match &at {
                    None => x,
                    Some(at) => x.select(2, at.clone()),
                }
            };
            let truth = pick(target.clone());
            let truth_mean = truth.clone().mean_dim(1);
            let truth_std = (truth - truth_mean.clone())
                .powi_scalar(2)
                .mean_dim(1)
                .sqrt();
            let gap = (pick(predicted.clone()).mean_dim(1) - truth_mean).abs()
                - truth_std.mul_scalar(POSTURE_MARGIN);
            let drift = burn::tensor::activation::relu(gap)
                .powi_scalar(2)
                .sum_dim(2)
                .mean();
            loss = loss + drift.mul_scalar(self.posture);
        }
        if self.speed == 0.0 && self.energy == 0.0 {
            return loss;
        }
        let step_lengths = |x: Tensor<3>| {
            let x = x.slice(s![.., from..time, ..]);
            let n = time - from;
            let steps = x.clone().slice(s![.., 1..n, ..]) - x.slice(s![.., 0..n - 1, ..]);
            // Shifted off zero, where a length's gradient is undefined.
            steps.powi_scalar(2).sum_dim(2).add_scalar(1e-8).sqrt()
        };
        // Each term takes its own step lengths: shared, their gradients add in another order,
        // and the documented runs would no longer train to the same weights.
        if self.speed != 0.0 {
            let speed = (step_lengths(predicted.clone()) - step_lengths(target.clone()))
                .powi_scalar(2)
                .mean();
            loss = loss + speed.mul_scalar(self.speed);
        }
        if self.energy != 0.0 {
            let truth = step_lengths(target.clone()).mean_dim(1);
            // Floored, so that a window the actor holds still cannot take the whole term.
            let floor = ENERGY_FLOOR * truth.clone().mean().into_scalar::<f32>() as f64;
            let ratio =
                step_lengths(predicted.clone()).mean_dim(1) / truth.clamp_min(floor.max(1e-6));
            let energy = ratio.sub_scalar(1.0).powi_scalar(2).mean();
            loss = loss + energy.mul_scalar(self.energy);
        }
        loss
    }

    /// Each predicted unit's weight under [`Self::relative`] (`[1, time, 1]` or
    /// `[batch, time, features]` by [`Self::relative_unit`]), scaled so that zero-velocity's
    /// own loss is eq. 2's: a model no better than it sees the same loss.
    fn unit_weights(&self, target: &Tensor<3>, seen: &Tensor<3>, from: usize) -> Tensor<3> {
        let [batch, time, features] = target.dims();
        let device = target.device();
        let (target, seen) = (bptt::values(target.clone()), bptt::values(seen.clone()));
        // Zero-velocity's squared error at each window, frame and feature.
        let mut held = Vec::with_capacity(batch * time * features);
        for b in 0..batch {
            for t in 0..time {
                let truth = &target[(b * time + t) * features..][..features];
                let last = &seen[(b * time + t.min(from)) * features..][..features];
                held.extend(
                    truth
                        .iter()
                        .zip(last)
                        .map(|(x, y)| f64::from(x - y).powi(2)),
                );
            }
        }
        let (shape, units) = match self.relative_unit {
            RelativeUnit::Frame => {
                let mut frames = vec![0.0; time];
                for (i, window_frame) in held.chunks(features).enumerate() {
                    frames[i % time] += window_frame.iter().sum::<f64>();
                }
                ([1, time, 1], frames)
            }
            RelativeUnit::Feature => ([batch, time, features], held),
        };
        let total = units.iter().sum::<f64>();
        if total == 0.0 {
            // A batch of frozen windows: nothing to weigh against.
            return Tensor::ones(shape, &device);
        }
        // Floored, so that units held still across the batch cannot take every weight.
        let floor = 1e-3 * total / units.len() as f64;
        let weights: Vec<f64> = units
            .iter()
            .map(|e| e.max(floor).powf(-self.relative))
            .collect();
        let scale = total / units.iter().zip(&weights).map(|(e, w)| e * w).sum::<f64>();
        let weights: Vec<f32> = weights.iter().map(|w| (w * scale) as f32).collect();
        Tensor::from_data(burn::tensor::TensorData::new(weights, shape), &device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::LayerDropout;
    use crate::model::dae::DaeConfig;
    use crate::model::dae_lstm::DaeLstmConfig;
    use crate::model::lstm::Lstm3Config;
    use crate::model::next_pose::tests::seeded;
    use crate::train::bptt::tests::{assert_same_gradients, linears};
    use crate::train::bptt::{StackTape, dropout_masks, train_step_with};
    use burn::tensor::Distribution;

    /// The hand-written stack inside the fine-tuning loss (eq. 2 through the D-AE plus eq. 1)
    /// gives burn's autodiff gradients for every parameter, LSTM, read-out and D-AE, with the same
    /// dropout masks between the LSTM layers.
    #[test]
    fn finetuning_gradients_equal_burns_autodiff_graph() {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 8);
        let (features, hidden) = (6, 10);
        let config = DaeLstmConfig::new(
            Lstm3Config::new(features).with_hidden(hidden),
            DaeConfig::new(features).with_hidden(14).with_layers(2),
        );
        let mut model = config.init(&device);
        model.lstm.set_layer_dropout(0.5);
        let clean = Tensor::<3>::random([4, 8, features], Distribution::Default, &device);
        let mask = Tensor::<2>::random([32, features], Distribution::Bernoulli(0.8), &device);
        let (seen, target) = split_next_pose(clean.clone());
        let masks = dropout_masks(0.5, 3, [4, 7, hidden], &device.clone().inner()).unwrap();
        let head = |top: Tensor<3>| {
            let predicted = model.lstm.output().forward(top);
            let filtered = model.dae.forward(predicted.reshape([28, features]));
            squared_error(filtered.reshape([4, 7, features]), target.clone())
                + model.reconstruction_loss(clean.clone(), mask.clone())
        };
        let mut x = seen.clone();
        for (layer, m) in model.lstm.layers().stack.iter().zip(&masks) {
            x = layer.forward(x, None).0 * m.clone().autodiff();
        }
        let reference = head(x);
        let reference_value: f32 = reference.clone().into_scalar();
        let reference = GradientsParams::from_grads(reference.backward(), &model);
        let tape = StackTape::forward(model.lstm.layers().stack, seen.inner(), Some(&masks));
        let (loss, ours) = train_step_with(&model, model.lstm.layers().stack, tape, &device, head);
        let worst = assert_same_step(&model, (loss, ours), reference_value, &reference);
        eprintln!("DAE-LSTM fine-tuning: worst relative gradient difference {worst:e}");
    }

    /// Checks a hand-written step's loss and gradients against burn's graph for every `Linear`
    /// of `model`; returns the worst relative gradient difference.
    fn assert_same_step(
        model: &DaeLstm,
        (loss, ours): (Tensor<1>, GradientsParams),
        reference_value: f32,
        reference: &GradientsParams,
    ) -> f32 {
        let value: f32 = loss.into_scalar();
        assert!(
            ((value - reference_value) / reference_value).abs() < 1e-5,
            "loss {value} vs {reference_value}"
        );
        let mut extra = vec![("read-out", model.lstm.output())];
        extra.extend(model.dae.hidden().iter().map(|l| ("D-AE hidden", l)));
        extra.push(("D-AE output", model.dae.output()));
        assert_same_gradients(
            &linears(model.lstm.layers().stack, &extra),
            &ours,
            reference,
            1e-4,
        )
    }

    /// Through fed-back frames too: the hand-written rollout (every layer frame by frame, the
    /// read-out and the D-AE, with the gradient of each fed-back pose passed to the frame before)
    /// gives burn's autodiff gradients of [`DaeLstm::loss`], for residual and plain parts, with
    /// and without the speed and posture terms, the frames' weights and features the data
    /// gives (a steerable model's controls).
    #[test]
    fn fed_back_gradients_equal_burns_autodiff_graph() {
        let device = Device::flex().autodiff();
        let _rng = seeded(&device, 12);
        let (batch, time, features) = (3, 10, 6);
        use RelativeUnit::{Feature, Frame};
        let cases = [
            (true, 4, 0.0, 0.0, Frame, 0.0, vec![]),
            (false, 6, 0.0, 0.0, Frame, 1.5, vec![]),
            (true, 1, 0.0, 0.0, Frame, 0.0, vec![]),
            (true, 5, 3.0, 0.0, Frame, 2.0, vec![]),
            (true, 4, 2.0, 0.0, Frame, 0.0, vec![]),
            (true, 4, 0.0, 1.0, Frame, 0.0, vec![]),
            (false, 3, 2.0, 0.5, Frame, 2.0, vec![]),
            (true, 4, 0.0, 1.0, Feature, 0.0, vec![]),
            (false, 5, 1.0, 0.5, Feature, 0.0, vec![]),
            (true, 4, 1.0, 0.0, Frame, 2.0, vec![1, 5]),
            (false, 5, 0.0, 0.5, Feature, 0.0, vec![0]),
        ];
        for (residual, fed_back, speed, relative, relative_unit, posture, given) in cases {
            let config = DaeLstmConfig::new(
                Lstm3Config::new(features)
                    .with_hidden(9)
                    .with_residual(Some(residual)),
                DaeConfig::new(features)
                    .with_hidden(11)
                    .with_layers(2)
                    .with_residual(Some(residual)),
            );
            let model = config.init(&device);
            assert!(model.hand_written_backward(time, fed_back));
            // Inputs in [-1.5, 1.5]: gates saturate and ReLUs switch off in places.
            let clean = Tensor::<3>::random(
                [batch, time, features],
                Distribution::Uniform(-1.5, 1.5),
                &device,
            );
            let mask = Tensor::<2>::random(
                [batch * time, features],
                Distribution::Bernoulli(0.8),
                &device,
            );
            // Where the posture term weighs, it reads some features only.
            let objective = Objective {
                fed_back,
                speed,
                posture,
                relative,
                relative_unit,
                given: given.clone(),
                pose: if posture > 1.0 { vec![0, 2, 3] } else { vec![] },
                ..Objective::default()
            };
            let reference = model.loss(clean.clone(), objective.clone(), mask.clone());
            let reference_value: f32 = reference.clone().into_scalar();
            let reference = GradientsParams::from_grads(reference.backward(), &model);
            let step = model.loss_and_grads(clean, objective, mask);
            let worst = assert_same_step(&model, step, reference_value, &reference);
            eprintln!(
                "residual {residual}, {fed_back} fed back, speed {speed}, posture {posture}, relative {relative} per {relative_unit:?}, given {given:?}: worst relative gradient difference {worst:e}"
            );
        }
    }

    /// What `objective` charges beyond eq. 2 for `predicted` against `truth`, one sequence of
    /// 6 frames of any width, the truth also the inputs seen.
    fn beyond_eq2(objective: &Objective, truth: &[f32], predicted: Vec<f32>) -> f32 {
        let device = Device::flex();
        let frames = |v: Vec<f32>| {
            Tensor::<3>::from_data(TensorData::new(v, [1, 6, truth.len() / 6]), &device)
        };
        let target = frames(truth.to_vec());
        let eq2: f32 = squared_error(frames(predicted.clone()), target.clone()).into_scalar();
        let total: f32 = objective
            .prediction_loss(frames(predicted), target.clone(), target)
            .into_scalar();
        total - eq2
    }

    /// The speed term charges the step lengths the rollout loses or adds, on its frames only:
    /// nothing for the truth itself or a copy of it moved off by a constant, the mean squared
    /// step length for a frozen rollout.
    #[test]
    fn speed_term_charges_lost_speed_on_the_rollout() {
        // One sequence of 6 frames in 2 features; its steps from frame 2 on are 3-4-5 triangles.
        let truth: Vec<f32> = vec![9., 9., 0., 0., 0., 0., 3., 4., 6., 8., 9., 12.];
        let objective = Objective {
            fed_back: 3,
            speed: 2.0,
            ..Objective::default()
        };
        let loss = |predicted: Vec<f32>| beyond_eq2(&objective, &truth, predicted);
        assert!(loss(truth.clone()).abs() < 1e-3);
        let shifted = truth.iter().map(|x| x + 1.0).collect();
        assert!(loss(shifted).abs() < 1e-3);
        // Frozen from frame 2 (the last seeded prediction): three steps of length 5 lost. The
        // jump of the seed (frames 0 to 1) is outside the rollout and not charged.
        let mut frozen = truth.clone();
        for f in 3..6 {
            frozen[2 * f] = 0.0;
            frozen[2 * f + 1] = 0.0;
        }
        let charged = loss(frozen);
        assert!((charged - 2.0 * 25.0).abs() < 1e-2, "{charged}");
    }

    /// The energy term charges the share of motion a rollout loses or adds, whatever the
    /// action's scale: nothing for the truth, its weight for a frozen rollout, a quarter of it
    /// for one at half the truth's pace, small steps or large.
    #[test]
    fn energy_term_charges_the_share_of_motion_lost() {
        let objective = Objective {
            fed_back: 3,
            energy: 2.0,
            ..Objective::default()
        };
        for scale in [1.0f32, 0.1] {
            // Frames 2 to 5 step by 3-4-5 triangles; frames 0 and 1 are the seed's.
            let paced = |pace: f32| -> Vec<f32> {
                let mut v = vec![9., 9., 0., 0.];
                for k in 1..5 {
                    v.extend([3. * pace * (k - 1) as f32, 4. * pace * (k - 1) as f32]);
                }
                v.iter().map(|x| x * scale).collect()
            };
            let truth = paced(1.0);
            let charged = |predicted: Vec<f32>| beyond_eq2(&objective, &truth, predicted);
            assert!(charged(truth.clone()).abs() < 1e-4, "{scale}");
            let frozen = charged(paced(0.0));
            assert!((frozen - 2.0).abs() < 1e-3, "{scale}: {frozen}");
            let half = charged(paced(0.5));
            assert!((half - 0.5).abs() < 1e-3, "{scale}: {half}");
        }
    }

    /// The posture term charges the rollout's mean pose where it leaves the truth's by more
    /// than three of the truth's standard deviations, on the rollout's frames only: nothing for
    /// the truth or for its rollout frames played backwards (out of phase, same mean); a shift
    /// of a held feature from the first unit on, of a moving one only beyond its margin.
    #[test]
    fn posture_term_charges_drift_beyond_the_truths_spread() {
        assert_eq!(
            POSTURE_MARGIN, 3.0,
            "the numbers below assume a margin of 3"
        );
        // Frames 2 to 5: feature 0 held at 0 (spread 0); feature 1 at 0, 2, 0, 2 (mean 1, spread 1).
        let truth: Vec<f32> = vec![9., 9., 5., 5., 0., 0., 0., 2., 0., 0., 0., 2.];
        let objective = Objective {
            fed_back: 3,
            posture: 2.0,
            ..Objective::default()
        };
        let charged = |predicted: Vec<f32>| beyond_eq2(&objective, &truth, predicted);
        assert!(charged(truth.clone()).abs() < 1e-4);
        let mut backwards = truth.clone();
        for f in 2..6 {
            backwards[2 * f..2 * f + 2].copy_from_slice(&truth[2 * (7 - f)..2 * (7 - f) + 2]);
        }
        assert!(charged(backwards).abs() < 1e-4);
        let shifted = |by: f32| -> Vec<f32> {
            let mut v = truth.clone();
            for x in &mut v[4..] {
                *x += by;
            }
            v
        };
        // Off by 1: the held feature pays 1, the moving one is within its margin of 3; weighed 2.
        let small = charged(shifted(1.0));
        assert!((small - 2.0).abs() < 1e-3, "{small}");
        // Off by 4: the held feature pays 16, the moving one (4 - 3) squared; weighed 2.
        let large = charged(shifted(4.0));
        assert!((large - 34.0).abs() < 1e-3, "{large}");
    }

    /// With Human3.6M's posture features a rollout whose root leans, one exp-map channel of its
    /// rotation off the truth's held value, pays the posture term; one whose root only stands
    /// elsewhere, a position channel off as much, does not.
    #[test]
    fn a_leaning_root_pays_the_posture_term() {
        let data = crate::train::data::tests::h36m_layout(12);
        let dim = data.normalizer.feature_dim();
        let objective = Objective {
            fed_back: 3,
            posture: 1.0,
            pose: data.posture_features(),
            ..Objective::default()
        };
        // Six frames of one held pose: no spread, so any shift of the rollout's mean pays.
        let truth = vec![0.5f32; 6 * dim];
        let moved = |column: usize| {
            let k = data.normalizer.kept.iter().position(|&d| d == column);
            let mut v = truth.clone();
            for t in 2..6 {
                v[t * dim + k.expect("every channel moves, so each is kept")] += 0.5;
            }
            beyond_eq2(&objective, &truth, v)
        };
        let (leaning, elsewhere) = (moved(4), moved(0));
        assert!((leaning - 0.25).abs() < 1e-4, "{leaning}");
        assert!(elsewhere.abs() < 1e-5, "{elsewhere}");
    }

    /// `relative` charges each frame by its ratio to zero-velocity's error there: the clean
    /// poses 0, 1, 3, 6, 10 with the last two inputs fed back hold zero-velocity's squared errors
    /// at 1, 4 (the seed's own inputs), 25 and 81 (the seed's last pose, 1, held).
    #[test]
    fn relative_weighs_each_frame_against_zero_velocity() {
        let device = Device::flex();
        let frames =
            |v: [f32; 4]| Tensor::<3>::from_data(TensorData::new(v.to_vec(), [1, 4, 1]), &device);
        let (seen, target) = (frames([0., 1., 3., 6.]), frames([1., 3., 6., 10.]));
        let loss = |relative: f64, predicted: [f32; 4]| -> f32 {
            let objective = Objective {
                fed_back: 2,
                relative,
                ..Objective::default()
            };
            objective
                .prediction_loss(frames(predicted), target.clone(), seen.clone())
                .into_scalar()
        };
        let held = [0., 1., 1., 1.];
        let eq2 = (1. + 4. + 25. + 81.) / 4.;
        for relative in [0.0, 0.5, 1.0] {
            let l = loss(relative, held);
            assert!(
                (l - eq2).abs() < 1e-3,
                "zero-velocity at {relative}: {l} against {eq2}"
            );
        }
        // One unit of error on the first frame against one on the last.
        let (first, last) = ([2., 3., 6., 10.], [1., 3., 6., 11.]);
        assert!((loss(0.0, first) - loss(0.0, last)).abs() < 1e-6);
        let ratio = loss(1.0, first) / loss(1.0, last);
        assert!((ratio - 81.0).abs() < 1e-2, "{ratio}");
        let ratio = loss(0.5, first) / loss(0.5, last);
        assert!((ratio - 9.0).abs() < 1e-3, "{ratio}");
        assert!((loss(1.0, first) - eq2 / 4.0).abs() < 1e-3);
    }

    /// Per feature, windows and features are weighed apart: of two motions, the second twice as
    /// far each step (zero-velocity's squared errors four times the first's), held as two
    /// windows or as two features of one, the second pays a quarter as much for one unit of
    /// error on its first frame at P = 1; per frame, pooled, as much. Zero-velocity's loss
    /// stays eq. 2's in each.
    #[test]
    fn relative_per_feature_weighs_windows_and_features_apart() {
        let device = Device::flex();
        let (seen, target) = ([0f32, 1., 3., 6.], [1f32, 3., 6., 10.]);
        // As two windows of one feature, or one window of two features.
        let layouts = [(true, [2, 4, 1]), (false, [1, 4, 2])];
        for (as_windows, shape) in layouts {
            let tensor = |first: [f32; 4], second: [f32; 4]| {
                let values: Vec<f32> = if as_windows {
                    first.into_iter().chain(second).collect()
                } else {
                    first
                        .into_iter()
                        .zip(second)
                        .flat_map(|(a, b)| [a, b])
                        .collect()
                };
                Tensor::<3>::from_data(TensorData::new(values, shape), &device)
            };
            let double = |x: [f32; 4]| x.map(|v| 2.0 * v);
            let loss = |unit: RelativeUnit, first: [f32; 4], second: [f32; 4]| -> f32 {
                let objective = Objective {
                    fed_back: 2,
                    relative: 1.0,
                    relative_unit: unit,
                    ..Objective::default()
                };
                objective
                    .prediction_loss(
                        tensor(first, second),
                        tensor(target, double(target)),
                        tensor(seen, double(seen)),
                    )
                    .into_scalar()
            };
            let held = [0., 1., 1., 1.];
            let eq2 = 5.0 * (1. + 4. + 25. + 81.) / (shape[0] * 4) as f32;
            let off = [2., 3., 6., 10.];
            for unit in [RelativeUnit::Frame, RelativeUnit::Feature] {
                let l = loss(unit, held, double(held));
                assert!((l - eq2).abs() < 1e-3 * eq2, "{unit:?}: {l} against {eq2}");
                let apart = unit == RelativeUnit::Feature;
                let ratio =
                    loss(unit, off, double(target)) / loss(unit, target, [3., 6., 12., 20.]);
                let expected = if apart { 4.0 } else { 1.0 };
                assert!(
                    (ratio - expected).abs() < 1e-3,
                    "{unit:?}, as windows {as_windows}: {ratio}"
                );
            }
        }
    }
}
