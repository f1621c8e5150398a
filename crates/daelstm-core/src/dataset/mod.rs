//! Datasets: an index of the clips in a folder (naming the files that are missing), the
//! Human3.6M split, and the standard test windows of Martinez et al.

pub mod numpy_random;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::{bvh::load_bvh, expmap_text};
use crate::motion::Motion;
use numpy_random::RandomState;

/// The 15 Human3.6M actions, in the order of Martinez et al.
pub const H36M_ACTIONS: [&str; 15] = [
    "walking",
    "eating",
    "smoking",
    "discussion",
    "directions",
    "greeting",
    "phoning",
    "posing",
    "purchases",
    "sitting",
    "sittingdown",
    "takingphoto",
    "waiting",
    "walkingdog",
    "walkingtogether",
];

/// The subjects of the Human3.6M exp-map release.
pub const H36M_SUBJECTS: [u32; 7] = [1, 5, 6, 7, 8, 9, 11];
/// Training subjects of the standard protocol.
pub const H36M_TRAIN_SUBJECTS: [u32; 6] = [1, 6, 7, 8, 9, 11];
/// The test subject of the standard protocol.
pub const H36M_TEST_SUBJECT: u32 = 5;
/// Seed frames of a test window (2 s at 25 fps).
pub const SEED_FRAMES: usize = 50;
/// Ground-truth frames of a test window (4 s at 25 fps).
pub const TARGET_FRAMES: usize = 100;
/// The seed of Martinez et al.'s `find_indices_srnn`.
pub const TEST_WINDOW_SEED: u32 = 1_234_567_890;

/// Which file format a dataset's clips are in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DatasetKind {
    /// Human3.6M exp-map text, `S{n}/{action}_{sub}.txt`.
    H36m,
    /// Li et al.'s CMU exp-map text, `{train,test}/{action}/{action}_{n}.txt`.
    CmuExpmap,
    /// A folder of BVH files.
    Bvh,
}

/// One clip of a dataset.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Clip {
    /// `S5` for Human3.6M, `train` / `test` for CMU, the sub-folder for BVH.
    pub subject: String,
    /// The action (for BVH: the file stem).
    pub action: String,
    /// The take of the action (Human3.6M subaction, CMU clip number; 1 for BVH).
    pub subaction: u32,
    /// The file.
    pub path: PathBuf,
}

/// The clips found in a dataset folder, and the files expected there but absent.
#[derive(Clone, Debug)]
pub struct DatasetIndex {
    /// The format.
    pub kind: DatasetKind,
    /// The folder the clip paths are under.
    pub root: PathBuf,
    /// Clips present, sorted by subject, action, subaction.
    pub clips: Vec<Clip>,
    /// Expected files that are absent, relative to `root`.
    pub missing: Vec<String>,
    /// Other subjects' files that are byte-for-byte copies of a test file (Human3.6M's S5, CMU's
    /// `test` split), as `(copy, test file)` relative to `root`. The shared Human3.6M release has
    /// five: S8's two smoking takes, S6's two posing takes and S11's sittingdown_2 are S5's, so
    /// the standard protocol trains on those test windows.
    pub copies: Vec<(String, String)>,
}

impl DatasetIndex {
    /// Indexes a Human3.6M exp-map folder: `root` holds `S1 ... S11`, or is a folder above
    /// `h3.6m/dataset` (as unpacked from the archive). Every subject x action x subaction of the
    /// release is expected; the absent ones are listed in `missing`.
    pub fn h36m(root: impl AsRef<Path>) -> Result<Self> {
        let root = resolve(root.as_ref(), &["h3.6m/dataset", "dataset"], "S1")?;
        let mut clips = Vec::new();
        let mut missing = Vec::new();
        for subject in H36M_SUBJECTS {
            for action in H36M_ACTIONS {
                for sub in [1, 2] {
                    let rel = format!("S{subject}/{action}_{sub}.txt");
                    let path = root.join(&rel);
                    if path.is_file() {
                        clips.push(Clip {
                            subject: format!("S{subject}"),
                            action: action.to_string(),
                            subaction: sub,
                            path,
                        });
                    } else {
                        missing.push(rel);
                    }
                }
            }
        }
        let copies = test_copies(&root, &clips, &format!("S{H36M_TEST_SUBJECT}"))?;
        Ok(DatasetIndex {
            kind: DatasetKind::H36m,
            root,
            clips,
            missing,
            copies,
        })
    }

    /// Indexes Li et al.'s CMU exp-map folder (`train/` and `test/` below `root` or below
    /// `root/cmu_mocap`). Clips are numbered from 1 within an action, so a gap in the numbering is
    /// reported as missing.
    pub fn cmu(root: impl AsRef<Path>) -> Result<Self> {
        let root = resolve(root.as_ref(), &["cmu_mocap"], "train")?;
        let mut clips = Vec::new();
        let mut missing = Vec::new();
        for split in ["train", "test"] {
            let mut by_action: BTreeMap<String, BTreeMap<u32, PathBuf>> = BTreeMap::new();
            for dir in read_dir_sorted(&root.join(split))? {
                let Some(action) = dir.file_name().map(|n| n.to_string_lossy().into_owned()) else {
                    continue;
                };
                if !dir.is_dir() {
                    continue;
                }
                for file in read_dir_sorted(&dir)? {
                    let stem = file.file_stem().unwrap_or_default().to_string_lossy();
                    let number = stem.rsplit('_').next().and_then(|n| n.parse().ok());
                    if let (Some(n), true) = (number, has_extension(&file, "txt")) {
                        by_action.entry(action.clone()).or_default().insert(n, file);
                    }
                }
            }
            for (action, files) in by_action {
                let last = files.keys().max().copied().unwrap_or(0);
                let prefix = files
                    .values()
                    .next()
                    .and_then(|p| p.file_stem())
                    .and_then(|s| {
                        s.to_string_lossy()
                            .rsplit_once('_')
                            .map(|(a, _)| a.to_string())
                    })
                    .unwrap_or_else(|| action.clone());
                for n in 1..=last {
                    match files.get(&n) {
                        Some(path) => clips.push(Clip {
                            subject: split.to_string(),
                            action: action.clone(),
                            subaction: n,
                            path: path.clone(),
                        }),
                        None => missing.push(format!("{split}/{action}/{prefix}_{n}.txt")),
                    }
                }
            }
        }
        let copies = test_copies(&root, &clips, "test")?;
        Ok(DatasetIndex {
            kind: DatasetKind::CmuExpmap,
            root,
            clips,
            missing,
            copies,
        })
    }

    /// Indexes every `.bvh` file below `root` (recursively), sorted by path.
    pub fn bvh(root: impl AsRef<Path>) -> Result<Self> {
        let root = root.as_ref().to_path_buf();
        let mut files = Vec::new();
        collect_bvh(&root, &mut files)?;
        files.sort();
        let clips = files
            .into_iter()
            .map(|path| Clip {
                subject: path
                    .parent()
                    .and_then(|p| p.strip_prefix(&root).ok())
                    .map(|p| p.display().to_string())
                    .unwrap_or_default(),
                action: path
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned(),
                subaction: 1,
                path,
            })
            .collect::<Vec<_>>();
        if clips.is_empty() {
            return Err(Error::invalid(
                root.display().to_string(),
                "no .bvh files in this folder or below it",
            ));
        }
        Ok(DatasetIndex {
            kind: DatasetKind::Bvh,
            root,
            clips,
            missing: Vec::new(),
            copies: Vec::new(),
        })
    }

    /// The clip of `subject`, `action` and `subaction`, or an [`Error::Missing`] naming its file.
    pub fn clip(&self, subject: &str, action: &str, subaction: u32) -> Result<&Clip> {
        self.clips
            .iter()
            .find(|c| c.subject == subject && c.action == action && c.subaction == subaction)
            .ok_or_else(|| Error::Missing {
                root: self.root.clone(),
                missing: vec![match self.kind {
                    DatasetKind::H36m => format!("{subject}/{action}_{subaction}.txt"),
                    _ => format!("{subject}/{action} (take {subaction})"),
                }],
            })
    }

    /// Reads a clip in this dataset's format, at the file's own frame rate.
    pub fn load(&self, clip: &Clip) -> Result<Motion> {
        match self.kind {
            DatasetKind::H36m => expmap_text::load_h36m(&clip.path),
            DatasetKind::CmuExpmap => expmap_text::load_cmu_expmap(&clip.path),
            DatasetKind::Bvh => load_bvh(&clip.path),
        }
    }

    /// Drops the [`Self::copies`] from the clips, so that no test window is trained on; they
    /// stay listed in `copies`.
    pub fn leave_out_copies(&mut self) {
        let (root, copies) = (&self.root, &self.copies);
        self.clips.retain(|c| !is_copy(root, copies, c));
    }

    /// A note on the [`Self::copies`] of `actions` (every action if empty), or `None`: whether
    /// training reads them or they were left out.
    pub fn copies_note(&self, actions: &[String]) -> Option<String> {
        let listed: Vec<String> = self
            .copies
            .iter()
            .filter(|(copy, _)| {
                actions.is_empty() || actions.iter().any(|a| copy.contains(&format!("/{a}_")))
            })
            .map(|(copy, test)| format!("{copy} = {test}"))
            .collect();
        let kept = self
            .clips
            .iter()
            .any(|c| is_copy(&self.root, &self.copies, c));
        let what = if kept {
            "so their test windows are trained on"
        } else {
            "left out by --without-test-copies"
        };
        (!listed.is_empty()).then(|| {
            format!(
                "{} training files are copies of test files, {what}: {}",
                listed.len(),
                listed.join(", ")
            )
        })
    }

    /// The distinct subjects present, sorted.
    pub fn subjects(&self) -> Vec<String> {
        let mut s: Vec<String> = self.clips.iter().map(|c| c.subject.clone()).collect();
        s.sort();
        s.dedup();
        s
    }
}

/// Whether `clip` is one of the `copies` of a test file found under `root`.
fn is_copy(root: &Path, copies: &[(String, String)], clip: &Clip) -> bool {
    let rel = clip.path.strip_prefix(root).unwrap_or(&clip.path);
    copies.iter().any(|(copy, _)| Path::new(copy) == rel)
}

/// Pairs of another subject's file and the file of `test` it copies byte for byte. Each file
/// is measured once; only files of a test file's length are read.
fn test_copies(root: &Path, clips: &[Clip], test: &str) -> Result<Vec<(String, String)>> {
    let read = |c: &Clip| std::fs::read(&c.path).map_err(|e| Error::io(&c.path, e));
    let rel = |c: &Clip| {
        c.path
            .strip_prefix(root)
            .unwrap_or(&c.path)
            .display()
            .to_string()
    };
    let sizes = clips
        .iter()
        .map(|c| {
            std::fs::metadata(&c.path)
                .map(|m| m.len())
                .map_err(|e| Error::io(&c.path, e))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut copies = Vec::new();
    for (t, &size) in clips.iter().zip(&sizes).filter(|(c, _)| c.subject == test) {
        let mut bytes = None;
        for (c, _) in clips
            .iter()
            .zip(&sizes)
            .filter(|&(c, &s)| c.subject != test && s == size)
        {
            let test_bytes = match &bytes {
                Some(b) => b,
                None => bytes.insert(read(t)?),
            };
            if read(c)? == *test_bytes {
                copies.push((rel(c), rel(t)));
            }
        }
    }
    copies.sort();
    Ok(copies)
}

/// `root` itself if it contains `marker`, else the first of `root/<sub>` that does.
fn resolve(root: &Path, subs: &[&str], marker: &str) -> Result<PathBuf> {
    std::iter::once(root.to_path_buf())
        .chain(subs.iter().map(|s| root.join(s)))
        .find(|p| p.join(marker).exists())
        .ok_or_else(|| {
            Error::invalid(
                root.display().to_string(),
                format!(
                    "no `{marker}` here or in {}: is this the unpacked dataset folder?",
                    subs.join(", ")
                ),
            )
        })
}

fn read_dir_sorted(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut entries = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .map(|e| e.map(|e| e.path()).map_err(|err| Error::io(dir, err)))
        .collect::<Result<Vec<_>>>()?;
    entries.sort();
    Ok(entries)
}

fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

fn collect_bvh(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    for path in read_dir_sorted(dir)? {
        if path.is_dir() {
            collect_bvh(&path, out)?;
        } else if has_extension(&path, "bvh") {
            out.push(path);
        }
    }
    Ok(())
}

/// A dataset named on the command line: `h36m:DIR`, `cmu:DIR` or `bvh:DIR`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DataSpec {
    /// The format.
    pub kind: DatasetKind,
    /// The folder.
    pub dir: PathBuf,
    /// The actions to keep, by name (`walking`); empty for every clip.
    pub actions: Vec<String>,
    /// Whether each frame carries its clip's action as a one-hot ([`crate::action`]).
    pub action_input: bool,
    /// Whether training leaves out the files that copy a test file ([`DatasetIndex::copies`]).
    pub without_test_copies: bool,
}

impl std::str::FromStr for DataSpec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let (kind, dir) = s.split_once(':').ok_or_else(|| {
            Error::invalid(s, "expected FORMAT:DIR with FORMAT one of h36m, cmu, bvh")
        })?;
        let kind = match kind {
            "h36m" => DatasetKind::H36m,
            "cmu" => DatasetKind::CmuExpmap,
            "bvh" => DatasetKind::Bvh,
            other => {
                return Err(Error::invalid(
                    s,
                    format!("unknown data format `{other}`: use h36m, cmu or bvh"),
                ));
            }
        };
        Ok(DataSpec {
            kind,
            dir: PathBuf::from(dir),
            actions: Vec::new(),
            action_input: false,
            without_test_copies: false,
        })
    }
}

impl DataSpec {
    /// Indexes the folder.
    pub fn index(&self) -> Result<DatasetIndex> {
        let mut index = match self.kind {
            DatasetKind::H36m => DatasetIndex::h36m(&self.dir),
            DatasetKind::CmuExpmap => DatasetIndex::cmu(&self.dir),
            DatasetKind::Bvh => DatasetIndex::bvh(&self.dir),
        }?;
        if self.without_test_copies {
            index.leave_out_copies();
        }
        Ok(index)
    }
}

/// How many test windows an action gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindowCount {
    /// Martinez et al.'s 8 windows (4 per subaction), the paper's protocol.
    Eight,
    /// The 256-window variant of LTD / HRI (128 per subaction).
    TwoFiftySix,
    /// Any other count, drawn the same way: e.g. 64 for the long-term targets.
    Drawn(usize),
}

impl WindowCount {
    /// The number of windows.
    pub fn count(self) -> usize {
        match self {
            WindowCount::Eight => 8,
            WindowCount::TwoFiftySix => 256,
            WindowCount::Drawn(n) => n,
        }
    }
}

/// A test window: `SEED_FRAMES` seed frames from `start`, then `TARGET_FRAMES` of ground truth,
/// on the 25 fps sequence of the test subject's `action`, `subaction`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TestWindow {
    /// The action.
    pub action: String,
    /// 1 or 2.
    pub subaction: u32,
    /// First seed frame, at 25 fps.
    pub start: usize,
}

/// Window starts of Martinez et al.'s `find_indices_srnn`: one fresh `RandomState(1234567890)` per
/// action, alternately drawing `randint(16, T - 150)` on subaction 1 and 2 (`len1`, `len2` frames at
/// 25 fps). Returns `(subaction, start)`; errors if a sequence is too short for a window.
pub fn martinez_window_starts(
    len1: usize,
    len2: usize,
    count: WindowCount,
) -> Result<Vec<(u32, usize)>> {
    window_starts(len1, len2, count.count(), TARGET_FRAMES)
}

/// The same draws for windows of `SEED_FRAMES` plus `target` frames (`randint(16, T - 50 -
/// target)`), so that long-horizon windows (e.g. 12 s: 300 frames) are drawn exactly as the
/// protocol's; with `target = TARGET_FRAMES` they are the protocol's.
pub fn window_starts(
    len1: usize,
    len2: usize,
    count: usize,
    target: usize,
) -> Result<Vec<(u32, usize)>> {
    let span = SEED_FRAMES + target;
    for (sub, len) in [(1, len1), (2, len2)] {
        if len <= span + 16 {
            return Err(Error::invalid(
                format!("subaction {sub}"),
                format!("{len} frames at 25 fps, too short for a {span}-frame test window"),
            ));
        }
    }
    let mut rng = RandomState::new(TEST_WINDOW_SEED);
    Ok((0..count)
        .map(|i| {
            let (sub, len) = if i % 2 == 0 { (1, len1) } else { (2, len2) };
            (sub, rng.randint(16, (len - span) as i64) as usize)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_starts_follow_the_alternating_draws() {
        let w = martinez_window_starts(1500, 1261, WindowCount::Eight).unwrap();
        let subs: Vec<u32> = w.iter().map(|(s, _)| *s).collect();
        assert_eq!(subs, [1, 2, 1, 2, 1, 2, 1, 2]);
        // The first draw is randint(16, 1350) of RandomState(1234567890), checked against numpy.
        assert_eq!(w[0], (1, 1087));
        let long = martinez_window_starts(1500, 1261, WindowCount::TwoFiftySix).unwrap();
        assert_eq!(long.len(), 256);
        assert_eq!(&long[..8], &w[..]);
        assert!(
            long.iter()
                .all(|&(s, t)| t >= 16 && t < if s == 1 { 1350 } else { 1111 })
        );
        assert!(martinez_window_starts(160, 1000, WindowCount::Eight).is_err());
    }

    /// A training file with the test file's bytes is a copy; one of the same length with
    /// other bytes, or the same bytes under the test subject, is not.
    #[test]
    fn copies_of_test_files_are_named() {
        let dir = std::env::temp_dir().join(format!("daelstm-copies-{}", std::process::id()));
        let write = |rel: &str, text: &str| {
            let path = dir.join(rel);
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(path, text).unwrap();
        };
        write("S5/smoking_1.txt", "0.1,0.2\n");
        write("S5/smoking_2.txt", "0.3,0.4\n");
        write("S8/smoking_1.txt", "0.1,0.2\n");
        write("S1/smoking_1.txt", "0.1,0.3\n");
        let index = DatasetIndex::h36m(&dir).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let pair = (
            "S8/smoking_1.txt".to_string(),
            "S5/smoking_1.txt".to_string(),
        );
        assert_eq!(index.copies, [pair]);
        let note = index.copies_note(&["smoking".into()]).unwrap();
        assert!(
            note.contains("S8/smoking_1.txt = S5/smoking_1.txt"),
            "{note}"
        );
        assert_eq!(index.copies_note(&["walking".into()]), None);
        let mut without = index.clone();
        without.leave_out_copies();
        assert_eq!(without.clips.len(), index.clips.len() - 1);
        assert!(!without.clips.iter().any(|c| c.subject == "S8"));
        let note = without.copies_note(&[]).unwrap();
        assert!(note.contains("left out"), "{note}");
    }
}
