//! The Structural-RNN of Jain et al. (CVPR 2016), a baseline of the paper's tables: the body as a
//! spatio-temporal graph of five nodes, the torso, both arms and both legs ([`BodyPart`]).
//!
//! Each node's features are its joints' features. An edge RNN reads the features at the two ends
//! of each spatial edge (torso-arm, torso-leg, arm-arm, leg-leg), and a temporal edge RNN reads
//! each node's own features. A node RNN reads its node's features and the outputs of the edge
//! RNNs that touch it, through an input encoder, and predicts the node's next features. Nodes of
//! one kind share their RNNs, as edges of one kind do: the left and right arm are one arm model.
//! A kind's nodes are zero-padded to the widest of them, so that they can share weights.

use burn::nn::{Dropout, Linear, LinearConfig, Lstm, LstmConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use super::next_pose::{StackState, read_out_layer};
use super::{LayerDropout, dropout};
use crate::body_parts::BodyPart;
use crate::error::{Error, Result};

/// The kinds of node, whose nodes share their RNNs.
pub(crate) const TORSO: usize = 0;
const ARM: usize = 1;
const LEG: usize = 2;

/// Each node's kind, nodes in [`BodyPart::ALL`] order: right leg, left leg, torso, left arm,
/// right arm.
pub(crate) const NODE_KIND: [usize; 5] = [LEG, LEG, TORSO, ARM, ARM];

/// The spatial edges: the two nodes and the edge's kind, 0 torso-arm, 1 torso-leg, 2 arm-arm,
/// 3 leg-leg.
pub(crate) const EDGES: [(usize, usize, usize); 6] = [
    (2, 3, 0),
    (2, 4, 0),
    (2, 1, 1),
    (2, 0, 1),
    (3, 4, 2),
    (1, 0, 3),
];

/// The spatial edge kinds that touch each node kind: a node reads the sum of each kind's edges.
pub(crate) const TOUCHING: [[usize; 2]; 3] = [[0, 1], [0, 2], [1, 3]];

/// Hyperparameters of the S-RNN.
#[derive(Config, Debug)]
pub struct SrnnConfig {
    /// Model features per pose.
    pub features: usize,
    /// Each node's features, nodes in [`BodyPart::ALL`] order; every feature in exactly one.
    pub nodes: Vec<Vec<usize>>,
    /// Units of each edge RNN's LSTM (Jain et al.: 512).
    #[config(default = 512)]
    pub edge_hidden: usize,
    /// Units of each node RNN's LSTM (Jain et al.: 256).
    #[config(default = 256)]
    pub node_hidden: usize,
    /// Units of a node RNN's input encoder (Jain et al.: 256).
    #[config(default = 256)]
    pub encoder: usize,
    /// Predict the change from the input pose, as [`super::lstm::Lstm3Config::residual`] does.
    pub residual: Option<bool>,
}

impl SrnnConfig {
    /// A config of the paper's sizes for poses of `skeleton` that `normalizer` keeps: each node
    /// holds the features of its body part's joints. An error names a part with no kept feature.
    pub fn for_skeleton(
        skeleton: &crate::skeleton::Skeleton,
        normalizer: &crate::features::Normalizer,
    ) -> Result<SrnnConfig> {
        let parts = BodyPart::split(skeleton)?;
        let mut nodes = vec![Vec::new(); 5];
        for (j, part) in parts.iter().enumerate() {
            let range = skeleton.channel_range(j);
            let node = BodyPart::ALL
                .iter()
                .position(|p| p == part)
                .expect("a part");
            nodes[node].extend(
                (0..normalizer.kept.len()).filter(|&k| range.contains(&normalizer.kept[k])),
            );
        }
        // Columns after the skeleton's, an action's one-hot or a control, are the whole
        // body's: the torso reads them.
        let channels = skeleton.num_channels();
        let torso = BodyPart::ALL.iter().position(|p| *p == BodyPart::Torso);
        nodes[torso.expect("a torso")]
            .extend((0..normalizer.kept.len()).filter(|&k| normalizer.kept[k] >= channels));
        if let Some(empty) = nodes.iter().position(|n| n.is_empty()) {
            return Err(Error::invalid(
                "S-RNN nodes",
                format!(
                    "the {} holds no feature that moves in the training data",
                    BodyPart::ALL[empty].name()
                ),
            ));
        }
        Ok(SrnnConfig::new(normalizer.feature_dim(), nodes))
    }

    /// The widest node of each kind: the kind's padded width.
    fn kind_widths(&self) -> [usize; 3] {
        let mut widths = [0; 3];
        for (node, kind) in NODE_KIND.iter().enumerate() {
            widths[*kind] = widths[*kind].max(self.nodes[node].len());
        }
        widths
    }

    /// An S-RNN with fresh weights on `device`. Panics unless the nodes cover every feature once.
    pub fn init(&self, device: &Device) -> Srnn {
        let mut seen = vec![0; self.features];
        self.nodes.iter().flatten().for_each(|&k| seen[k] += 1);
        assert!(
            self.nodes.len() == 5 && seen.iter().all(|&n| n == 1),
            "the five nodes must hold every feature once"
        );
        let widths = self.kind_widths();
        let lstm = |input, hidden| LstmConfig::new(input, hidden, true).init(device);
        let spatial_kinds = [(TORSO, ARM), (TORSO, LEG), (ARM, ARM), (LEG, LEG)];
        let node_input = |kind: usize| widths[kind] + 3 * self.edge_hidden;
        let residual = self.residual == Some(true);
        Srnn {
            temporal: widths.iter().map(|&w| lstm(w, self.edge_hidden)).collect(),
            spatial: spatial_kinds
                .iter()
                .map(|&(a, b)| lstm(widths[a] + widths[b], self.edge_hidden))
                .collect(),
            encoder: (0..3)
                .map(|kind| LinearConfig::new(node_input(kind), self.encoder).init(device))
                .collect(),
            node: (0..3)
                .map(|_| lstm(self.encoder, self.node_hidden))
                .collect(),
            output: widths
                .iter()
                .map(|&w| read_out_layer(self.node_hidden, w, residual, device))
                .collect(),
            nodes: self.nodes.clone(),
            widths: widths.to_vec(),
            dropout: dropout(0.0),
            residual,
        }
    }
}

/// The S-RNN: per kind, temporal and spatial edge RNNs, node encoders, node RNNs and read-outs.
#[derive(Module, Debug)]
pub struct Srnn {
    /// A temporal edge RNN per node kind.
    temporal: Vec<Lstm>,
    /// A spatial edge RNN per edge kind.
    spatial: Vec<Lstm>,
    /// A node RNN's input encoder (ReLU) per node kind.
    encoder: Vec<Linear>,
    /// A node RNN's LSTM per node kind.
    node: Vec<Lstm>,
    /// A node RNN's read-out per node kind, to the kind's padded width.
    output: Vec<Linear>,
    /// See [`SrnnConfig::nodes`].
    nodes: Vec<Vec<usize>>,
    /// Each node kind's padded width.
    widths: Vec<usize>,
    /// On every LSTM's output, in training only.
    dropout: Dropout,
    /// See [`SrnnConfig::residual`].
    residual: bool,
}

/// An S-RNN's weights by kind, as [`Srnn`] holds them, and its node map.
pub(crate) struct SrnnGraph<'a> {
    pub temporal: &'a [Lstm],
    pub spatial: &'a [Lstm],
    pub encoder: &'a [Linear],
    pub node: &'a [Lstm],
    pub output: &'a [Linear],
    pub nodes: &'a [Vec<usize>],
    pub widths: &'a [usize],
    pub residual: bool,
}

impl LayerDropout for Srnn {
    fn set_layer_dropout(&mut self, rate: f64) {
        self.dropout = dropout(rate);
    }
}

impl Srnn {
    /// Runs poses `[batch, time, features]` through the graph from `state` (zeros if `None`).
    /// Output `[batch, time, features]`: the prediction at `t` is for frame `t + 1`. The state
    /// holds every LSTM's: the five temporal edges, the six spatial edges, the five nodes.
    pub fn forward(&self, poses: Tensor<3>, state: Option<StackState>) -> (Tensor<3>, StackState) {
        let mut initial = match state {
            Some(StackState(states)) => {
                assert_eq!(states.len(), 16, "an S-RNN state has 16 LSTM states");
                states.into_iter().map(Some).collect()
            }
            None => vec![None; 16],
        };
        let mut finals = Vec::with_capacity(16);
        let mut run = |lstm: &Lstm, x: Tensor<3>, at: usize| {
            let (hidden, last) = lstm.forward(x, initial[at].take());
            finals.push(last);
            self.dropout.forward(hidden)
        };
        let x: Vec<Tensor<3>> = (0..5).map(|n| self.node_features(&poses, n)).collect();
        let temporal: Vec<Tensor<3>> = (0..5)
            .map(|n| run(&self.temporal[NODE_KIND[n]], x[n].clone(), n))
            .collect();
        let spatial: Vec<Tensor<3>> = EDGES
            .iter()
            .enumerate()
            .map(|(e, &(a, b, kind))| {
                let ends = Tensor::cat(vec![x[a].clone(), x[b].clone()], 2);
                run(&self.spatial[kind], ends, 5 + e)
            })
            .collect();
        let mut predicted = Vec::with_capacity(5);
        for n in 0..5 {
            let kind = NODE_KIND[n];
            let mut inputs = vec![x[n].clone(), temporal[n].clone()];
            for edge_kind in TOUCHING[kind] {
                let sum = EDGES
                    .iter()
                    .zip(&spatial)
                    .filter(|((a, b, k), _)| *k == edge_kind && (*a == n || *b == n))
                    .map(|(_, out)| out.clone())
                    .reduce(|a, b| a + b)
                    .expect("every node kind touches both its edge kinds");
                inputs.push(sum);
            }
            let encoded = relu(self.encoder[kind].forward(Tensor::cat(inputs, 2)));
            let hidden = run(&self.node[kind], encoded, 11 + n);
            let out = self.output[kind].forward(hidden);
            predicted.push(out.slice(s![.., .., 0..self.nodes[n].len()]));
        }
        let change = self.scatter(Tensor::cat(predicted, 2));
        let next = if self.residual {
            change + poses
        } else {
            change
        };
        (next, StackState(finals))
    }

    /// One frame `[batch, features]`: predicts the next one and returns the updated state.
    pub fn step(&self, pose: Tensor<2>, state: Option<StackState>) -> (Tensor<2>, StackState) {
        let (next, state) = self.forward(pose.unsqueeze_dim(1), state);
        (next.squeeze_dim(1), state)
    }

    /// Whether the model predicts changes of the input pose ([`SrnnConfig::residual`]).
    pub fn residual(&self) -> bool {
        self.residual
    }

    /// The weights and the node map, for the engine that runs the graph by hand.
    pub(crate) fn graph(&self) -> SrnnGraph<'_> {
        SrnnGraph {
            temporal: &self.temporal,
            spatial: &self.spatial,
            encoder: &self.encoder,
            node: &self.node,
            output: &self.output,
            nodes: &self.nodes,
            widths: &self.widths,
            residual: self.residual,
        }
    }

    /// Node `n`'s features of `poses`, zero-padded to its kind's width: `[batch, time, width]`.
    fn node_features(&self, poses: &Tensor<3>, n: usize) -> Tensor<3> {
        let device = poses.device();
        let indices: Vec<i64> = self.nodes[n].iter().map(|&k| k as i64).collect();
        let picked = poses
            .clone()
            .select(2, Tensor::<1, Int>::from_ints(indices.as_slice(), &device));
        let [batch, time, width] = picked.dims();
        let pad = self.widths[NODE_KIND[n]] - width;
        if pad == 0 {
            return picked;
        }
        Tensor::cat(vec![picked, Tensor::zeros([batch, time, pad], &device)], 2)
    }

    /// The pose from the nodes' features laid end to end, node after node.
    fn scatter(&self, by_node: Tensor<3>) -> Tensor<3> {
        let order: Vec<usize> = self.nodes.iter().flatten().copied().collect();
        let mut at = vec![0i64; order.len()];
        for (position, &feature) in order.iter().enumerate() {
            at[feature] = position as i64;
        }
        let device = by_node.device();
        by_node.select(2, Tensor::<1, Int>::from_ints(at.as_slice(), &device))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::next_pose::next_pose_loss;
    use crate::model::next_pose::tests::*;
    use burn::tensor::Distribution;

    /// Six features in five nodes, the torso holding two; small sizes.
    fn small_config(residual: bool) -> SrnnConfig {
        SrnnConfig::new(6, vec![vec![5], vec![0], vec![1, 4], vec![2], vec![3]])
            .with_edge_hidden(16)
            .with_node_hidden(12)
            .with_encoder(10)
            .with_residual(Some(residual))
    }

    /// Stepping frame by frame with the carried state gives one forward's outputs.
    #[test]
    fn steps_like_its_forward() {
        let device = Device::flex();
        let _rng = seeded(&device, 1);
        let model = small_config(false).init(&device);
        let poses = Tensor::random([3, 9, 6], Distribution::Default, &device);
        let (whole, state) = model.forward(poses.clone(), None);
        assert_eq!(whole.dims(), [3, 9, 6]);
        assert_eq!(state.0.len(), 16);
        let (stepped, _) = step_through(poses, |x, st| model.step(x, st));
        let diff = max_abs_diff(whole, stepped);
        assert!(diff < 1e-5, "outputs differ by {diff}");
    }

    /// A node's prediction moves with the features of the nodes its edges reach, and the output
    /// puts each node's features back in their places.
    #[test]
    fn a_node_reads_its_neighbours_and_writes_its_own_features() {
        let device = Device::flex();
        let _rng = seeded(&device, 2);
        let model = small_config(false).init(&device);
        let poses = Tensor::<3>::random([1, 4, 6], Distribution::Default, &device);
        let (base, _) = model.forward(poses.clone(), None);
        // Feature 2 is the left arm's: it reaches the right arm (feature 3) by the arm-arm edge.
        let nudged = poses.clone()
            + Tensor::<3>::zeros([1, 4, 6], &device)
                .slice_assign(s![.., .., 2..3], Tensor::ones([1, 4, 1], &device));
        let (moved, _) = model.forward(nudged, None);
        let change = (moved - base)
            .abs()
            .slice(s![.., .., 3..4])
            .max()
            .into_scalar::<f32>();
        assert!(change > 1e-4, "the right arm ignores the left: {change}");
        // Padding: the right leg's one feature comes back where it was taken from.
        let scattered = model.scatter(Tensor::<3>::from_floats(
            [[[5.0, 0.0, 1.0, 4.0, 2.0, 3.0]]],
            &device,
        ));
        let values: Vec<f32> = scattered.into_data().iter::<f32>().collect();
        assert_eq!(values, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    }

    /// Untrained, the residual S-RNN repeats its input; trained on sinusoids it beats
    /// zero-velocity.
    #[test]
    fn learns_a_periodic_motion() {
        let device = Device::flex();
        let _rng = seeded(&device, 3);
        let data = sinusoids(8, 30, 6, &device);
        let zero_velocity = zero_velocity_loss(data.clone());
        let untrained = small_config(true).init(&device);
        let loss: f32 = next_pose_loss(data, |x| untrained.forward(x, None).0).into_scalar();
        assert!((loss - zero_velocity).abs() < 1e-6 * zero_velocity.max(1.0));
        let device = Device::flex().autodiff();
        let data = sinusoids(8, 30, 6, &device);
        let model = small_config(false).init(&device);
        let loss = |m: &Srnn, x| next_pose_loss(x, |seen| m.forward(seen, None).0);
        let (_, initial, last) = train(model, loss, data, 300, 1e-2);
        eprintln!(
            "S-RNN: initial {initial:.4}, trained {last:.5}, zero-velocity {zero_velocity:.5}"
        );
        assert!(last < 0.25 * zero_velocity, "{last} vs {zero_velocity}");
    }

    /// Human3.6M's kept features fall in five nodes, each joint's in its part's.
    #[test]
    fn the_human36m_pose_splits_into_five_nodes() {
        let skeleton = crate::skeleton::Skeleton::h36m();
        let channels = skeleton.num_channels();
        let frames = ndarray::Array2::from_shape_fn((5, channels), |(t, c)| (t * c) as f64);
        let normalizer =
            crate::features::Normalizer::fit(crate::features::Scaling::MinMax, &[frames.view()])
                .unwrap();
        let config = SrnnConfig::for_skeleton(&skeleton, &normalizer).unwrap();
        let sizes: Vec<usize> = config.nodes.iter().map(Vec::len).collect();
        assert_eq!(sizes.iter().sum::<usize>(), config.features);
        // The arms and legs mirror each other.
        assert_eq!((sizes[0], sizes[3]), (sizes[1], sizes[4]));
        let device = Device::flex();
        let _rng = seeded(&device, 4);
        config.init(&device);
    }
}
