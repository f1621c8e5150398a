//! Joint dropout (section 3.1): the D-AE's corruption removes whole joints, all of a joint's
//! feature dimensions at once, so that it must infer them from the joints that remain.

use crate::dataset::numpy_random::RandomState;
use crate::features::Normalizer;
use crate::skeleton::Skeleton;

/// Which model features belong to which joint.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JointGroups {
    /// For each joint with at least one kept feature, the indices of its features.
    pub groups: Vec<Vec<usize>>,
    /// Number of features.
    pub features: usize,
}

impl JointGroups {
    /// Groups the normaliser's kept dimensions by the skeleton joint whose channel they are.
    pub fn new(skeleton: &Skeleton, normalizer: &Normalizer) -> Self {
        let groups = (0..skeleton.len())
            .map(|j| {
                let range = skeleton.channel_range(j);
                (0..normalizer.kept.len())
                    .filter(|&k| range.contains(&normalizer.kept[k]))
                    .collect::<Vec<_>>()
            })
            .filter(|g| !g.is_empty())
            .collect();
        JointGroups {
            groups,
            features: normalizer.feature_dim(),
        }
    }

    /// A `[rows, features]` row-major mask of 1 (kept) and 0 (dropped): each joint of each row is
    /// dropped with probability `rate`. Dropped features are zeroed without rescaling the others:
    /// unlike dropout as a regulariser, the kept joints must stay the true pose.
    pub fn mask(&self, rows: usize, rate: f64, rng: &mut RandomState) -> Vec<f32> {
        let mut mask = vec![1.0f32; rows * self.features];
        for row in mask.chunks_mut(self.features) {
            for group in &self.groups {
                if rng.random_sample() < rate {
                    group.iter().for_each(|&k| row[k] = 0.0);
                }
            }
        }
        mask
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    #[test]
    fn drops_whole_joints_at_the_given_rate() {
        let s = Skeleton::h36m();
        // Vary every channel of joints 1 and 2 only (and the root translation x).
        let frames = Array2::from_shape_fn((4, 99), |(t, c)| match c {
            0 | 6..=11 => t as f64,
            _ => 0.0,
        });
        let n = Normalizer::fit(crate::features::Scaling::MeanStd, &[frames.view()]).unwrap();
        let g = JointGroups::new(&s, &n);
        assert_eq!(g.groups, vec![vec![0], vec![1, 2, 3], vec![4, 5, 6]]);
        let mut rng = RandomState::new(1);
        let mask = g.mask(10_000, 0.25, &mut rng);
        let mut dropped = 0;
        for row in mask.chunks(7) {
            // A joint's features fall together.
            assert!(row[1] == row[2] && row[2] == row[3] && row[4] == row[5] && row[5] == row[6]);
            dropped +=
                (row[0] == 0.0) as usize + (row[1] == 0.0) as usize + (row[4] == 0.0) as usize;
        }
        let rate = dropped as f64 / 30_000.0;
        assert!((rate - 0.25).abs() < 0.01, "dropped {rate}");
        assert!(g.mask(5, 0.0, &mut rng).iter().all(|&m| m == 1.0));
    }
}
