//! Pictures drawn from real motion and real model output, decoded again and looked at: the right
//! size, the limb colours there, and the pixels that should differ between truth and prediction
//! differ. The HTML viewer is played in headless Chromium by `scripts/viewer-test`.

mod common;

use common::{arg, daelstm, scratch};

use std::collections::HashSet;
use std::path::Path;
use std::process::{Command, Output};

use daelstm_core::Motion;
use daelstm_core::io::bvh::load_bvh;
use daelstm_metrics::baseline::zero_velocity;
use daelstm_metrics::dependency::{MAIN_JOINT_NAMES, MainJoints, dependency_f1};
use daelstm_metrics::plot::strip::{StripOptions, pose_strip};
use daelstm_metrics::plot::viewer::viewer;
use daelstm_metrics::plot::{GraphPanel, Sequence, Series, curves, dependency_graphs};
use ndarray::s;

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A decoded RGB picture.
struct Picture {
    width: usize,
    height: usize,
    rgb: Vec<[u8; 3]>,
}

impl Picture {
    fn png(path: &Path) -> Picture {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut reader = png::Decoder::new(file)
            .read_info()
            .unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        let channels = match info.color_type {
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            other => panic!("{}: colour type {other:?}", path.display()),
        };
        let rgb = buf[..info.buffer_size()]
            .chunks(channels)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        Picture {
            width: info.width as usize,
            height: info.height as usize,
            rgb,
        }
    }

    fn at(&self, x: usize, y: usize) -> [u8; 3] {
        self.rgb[y * self.width + x]
    }

    /// Pixels of the rectangle `x0..x1` by `y0..y1`.
    fn block(&self, x: std::ops::Range<usize>, y: std::ops::Range<usize>) -> Vec<[u8; 3]> {
        y.flat_map(|y| x.clone().map(move |x| (x, y)))
            .map(|(x, y)| self.at(x, y))
            .collect()
    }

    /// How many pixels of `block` are within 40 of `colour` in every channel.
    fn count(block: &[[u8; 3]], colour: [u8; 3]) -> usize {
        block
            .iter()
            .filter(|p| (0..3).all(|k| p[k].abs_diff(colour[k]) < 40))
            .count()
    }

    fn distinct(&self) -> usize {
        self.rgb.iter().collect::<HashSet<_>>().len()
    }
}

const LEFT: [u8; 3] = [31, 119, 180];
const RIGHT: [u8; 3] = [214, 39, 40];

/// The CMU fixture at 30 fps: the truth, and the zero-velocity baseline frozen on its first frame.
fn cmu_truth_and_frozen() -> (Motion, Motion) {
    let truth = load_bvh(common::fixture("cmu/131_01.bvh"))
        .unwrap()
        .resample(30.0)
        .unwrap();
    let frozen = Motion::new(
        truth.skeleton.clone(),
        truth.fps,
        zero_velocity(truth.frames.slice(s![..1, ..]), truth.num_frames()),
    )
    .unwrap();
    (truth, frozen)
}

#[test]
fn pose_strip_shows_a_walk_beside_a_frozen_pose() {
    let tmp = scratch("strip");
    let (truth, frozen) = cmu_truth_and_frozen();
    let rows = [
        Sequence {
            name: "ground truth",
            motion: &truth,
        },
        Sequence {
            name: "zero-velocity",
            motion: &frozen,
        },
    ];
    let png = tmp.join("strip.png");
    pose_strip("CMU 131_01", &rows, &StripOptions::default(), &png).unwrap();
    let p = Picture::png(&png);
    // 248 frames at 30 fps: a figure at frames 0, 30, ..., 240 (9 cells of 75 px after the
    // 140-px label column); two rows of 150 px under a 56-px header.
    assert_eq!((p.width, p.height), (140 + 9 * 75 + 10, 56 + 2 * 150 + 10));
    let cell = |row: usize, k: usize| {
        let x = 140 + k * 75;
        let y = 56 + row * 150;
        p.block(x..x + 75, y + 1..y + 150)
    };
    for row in 0..2 {
        for k in 0..9 {
            let c = cell(row, k);
            assert!(
                Picture::count(&c, LEFT) > 20 && Picture::count(&c, RIGHT) > 20,
                "row {row} cell {k}: left and right limbs drawn in their colours"
            );
        }
    }
    // The frozen row repeats one figure; the walk changes from second to second.
    for k in 1..9 {
        assert_eq!(cell(1, k), cell(1, 0), "zero-velocity cell {k}");
        assert_ne!(cell(0, k), cell(0, 0), "truth cell {k}");
    }
    assert_eq!(cell(0, 0), cell(1, 0), "both start from the same pose");
    assert!(p.distinct() > 50, "anti-aliased lines and text");

    // The same strip as SVG: the size, and a line per bone per figure.
    let svg = tmp.join("strip.svg");
    pose_strip("CMU 131_01", &rows, &StripOptions::default(), &svg).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.starts_with("<svg") && text.contains(r#"width="825" height="366""#),
        "{}",
        &text[..200]
    );
    let bones = truth
        .skeleton
        .joints()
        .iter()
        .filter(|j| j.parent.is_some())
        .count();
    let lines = text.matches("<polyline").count();
    assert!(lines >= 2 * 9 * bones, "{lines} lines for {bones} bones");
    assert!(text.contains("ground truth") && text.contains("zero-velocity"));
    // A picture format it does not know is refused by name.
    let err = pose_strip("x", &rows, &StripOptions::default(), &tmp.join("a.jpg")).unwrap_err();
    assert!(err.to_string().contains("a.jpg"), "{err}");
}

#[test]
fn curves_and_graphs_from_the_metrics() {
    let tmp = scratch("curves");
    let (truth, frozen) = cmu_truth_and_frozen();
    // MPJPE of the frozen pose against the walk: a real error curve.
    let n = truth.num_frames();
    let per_frame =
        daelstm_metrics::mpjpe::mpjpe(&truth.skeleton, truth.frames.view(), frozen.frames.view())
            .unwrap();
    let series = [
        Series::new(
            "zero-velocity",
            (0..n).map(|t| (t as f64 / 30.0, per_frame[t])).collect(),
        ),
        Series::new(
            "half",
            (0..n)
                .map(|t| (t as f64 / 30.0, per_frame[t] / 2.0))
                .collect(),
        ),
    ];
    let png = tmp.join("mpjpe.png");
    curves("CMU 131_01", "horizon (s)", "MPJPE", &series, &png).unwrap();
    let p = Picture::png(&png);
    assert_eq!((p.width, p.height), (800, 500));
    let all = p.block(0..800, 0..500);
    assert!(
        Picture::count(&all, [31, 119, 180]) > 200,
        "first series colour"
    );
    assert!(
        Picture::count(&all, [255, 127, 14]) > 200,
        "second series colour"
    );
    let svg = tmp.join("mpjpe.svg");
    curves("CMU 131_01", "horizon (s)", "MPJPE", &series, &svg).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("MPJPE") && text.contains("zero-velocity"));
    // Nothing finite to draw is an error naming the file.
    let empty = [Series::new("nan", vec![(0.0, f64::NAN)])];
    let err = curves("t", "x", "y", &empty, &tmp.join("empty.png")).unwrap_err();
    assert!(err.to_string().contains("empty.png"), "{err}");

    // Fig. 4 from the dependency metric: truth against itself and against the frozen pose.
    let joints = MainJoints::for_skeleton(&truth.skeleton).unwrap();
    let score = |pred: &Motion| {
        dependency_f1(
            &truth.skeleton,
            &joints,
            truth.frames.slice(s![..120, ..]),
            pred.frames.slice(s![..120, ..]),
            &[120],
        )
        .unwrap()
        .remove(0)
    };
    let (same, still) = (score(&truth), score(&frozen));
    let panels = [
        GraphPanel::from_graph("ground truth", &same.truth).unwrap(),
        GraphPanel::from_graph("zero-velocity", &still.pred).unwrap(),
    ];
    assert!(panels[0].edges.iter().flatten().filter(|&&e| e).count() == 15);
    assert!(panels[1].edges.iter().flatten().all(|&e| !e));
    let png = tmp.join("graphs.png");
    dependency_graphs("CMU 131_01, 4 s", &MAIN_JOINT_NAMES, &panels, &png).unwrap();
    let p = Picture::png(&png);
    assert_eq!((p.width, p.height), (640, 390));
    let (left, right) = (p.block(0..320, 40..360), p.block(320..640, 40..360));
    // Truth: filled discs and arrows; frozen: hollow discs and no arrow.
    let dark = |b: &[[u8; 3]]| Picture::count(b, [70, 70, 70]);
    // (The frozen panel's dark pixels are its labels and the spine's outline.)
    let (d_left, d_right) = (dark(&left), dark(&right));
    assert!(d_left > 3 * d_right, "{d_left} {d_right}");
    assert!(Picture::count(&left, RIGHT) > 1000 && Picture::count(&right, RIGHT) < 600);
}

/// A tiny model trained here on the CMU BVH data predicts from the fixture with `--plots`; then
/// every `render` subcommand draws from its outputs and run folders.
#[test]
fn pictures_of_a_trained_model() {
    let Some(dir) = common::data("bvh11-cmu131") else {
        return;
    };
    let tmp = scratch("model");
    let data = format!("bvh:{}", dir.display());
    let lstm = tmp.join("lstm");
    ok(&daelstm(&[
        "train",
        "--model",
        "lstm3lr",
        "--data",
        &data,
        "--out",
        arg(&lstm),
        "--epochs",
        "2",
        "--batches-per-epoch",
        "3",
        "--hidden",
        "16",
        "--window",
        "30",
    ]));
    let dae = tmp.join("dae");
    ok(&daelstm(&[
        "train",
        "--model",
        "dae",
        "--data",
        &data,
        "--out",
        arg(&dae),
        "--epochs",
        "2",
        "--batches-per-epoch",
        "20",
        "--hidden",
        "32",
    ]));

    // predict --plots: strip, GIF and viewer of the truth and the prediction.
    let seed = common::fixture("cmu/131_01.bvh");
    let plots = tmp.join("plots");
    let pred = tmp.join("pred.bvh");
    let out = ok(&daelstm(&[
        "predict",
        "--model",
        arg(&lstm),
        "--seed",
        arg(&seed),
        "--seed-range",
        "0..50",
        "--frames",
        "300",
        "--with-ground-truth",
        "--out",
        arg(&pred),
        "--plots",
        arg(&plots),
    ]));
    assert!(
        out.contains("strip.png") && out.contains("viewer.html"),
        "{out}"
    );
    // 300 frames at the data's 120 fps: a figure a second, at 0, 1 and 2 s.
    let strip = Picture::png(&plots.join("strip.png"));
    assert_eq!(
        (strip.width, strip.height),
        (140 + 3 * 75 + 10, 56 + 2 * 150 + 10)
    );
    let row = |r: usize| strip.block(140..140 + 3 * 75, 56 + r * 150 + 1..56 + (r + 1) * 150);
    assert_ne!(row(0), row(1), "the prediction differs from the truth");
    for r in 0..2 {
        assert!(Picture::count(&row(r), LEFT) > 50 && Picture::count(&row(r), RIGHT) > 50);
    }
    check_gif(&plots.join("motion.gif"), (480, 240), 31);
    let html = std::fs::read_to_string(plots.join("viewer.html")).unwrap();
    assert!(html.contains("\"ground truth\"") && html.contains("\"lstm\""));
    assert!(!html.contains("http://") && !html.contains("https://") && !html.contains(" src="));

    // The render subcommands, on the predict outputs and the run folders.
    let truth = tmp.join("pred.truth.bvh");
    let losses = tmp.join("loss.png");
    ok(&daelstm(&[
        "render",
        "losses",
        "--run",
        arg(&lstm),
        "--run",
        arg(&dae),
        "--out",
        arg(&losses),
    ]));
    let p = Picture::png(&losses);
    assert_eq!((p.width, p.height), (800, 500));
    assert!(p.distinct() > 20);
    let fig2 = tmp.join("fig2.png");
    let out = ok(&daelstm(&[
        "render",
        "dropout",
        "--run",
        arg(&dae),
        "--out",
        arg(&fig2),
        "--poses",
        "300",
    ]));
    let dropped: Vec<f64> = out
        .lines()
        .filter_map(|l| l.split("dropped input ").nth(1)?.trim().parse().ok())
        .collect();
    assert_eq!(dropped.len(), 11, "{out}");
    assert_eq!(dropped[0], 0.0, "nothing dropped at rate 0");
    assert!(
        dropped[10] > dropped[5] && dropped[5] > dropped[1],
        "{dropped:?}"
    );
    assert_eq!(Picture::png(&fig2).width, 800);
    for (kind, name) in [
        ("graphs", "graphs.svg"),
        ("errors", "errors.png"),
        ("strip", "s.svg"),
    ] {
        let path = tmp.join(name);
        ok(&daelstm(&[
            "render",
            kind,
            "--bvh",
            arg(&truth),
            "--bvh",
            arg(&pred),
            "--out",
            arg(&path),
            "--name",
            "truth",
            "--name",
            "model",
        ]));
        let text = std::fs::read(&path).unwrap();
        assert!(text.len() > 2000, "{name}: {} bytes", text.len());
    }
    let svg = std::fs::read_to_string(tmp.join("graphs.svg")).unwrap();
    assert!(
        svg.contains("model (F1 ") && svg.contains("RightLeg"),
        "{}",
        &svg[..300]
    );
    let gif = tmp.join("a.gif");
    ok(&daelstm(&[
        "render",
        "gif",
        "--bvh",
        arg(&truth),
        "--bvh",
        arg(&pred),
        "--out",
        arg(&gif),
        "--seconds",
        "1",
        "--panel",
        "120",
    ]));
    check_gif(&gif, (240, 120), 13);
    let html = tmp.join("v.html");
    ok(&daelstm(&[
        "render",
        "html",
        "--bvh",
        arg(&truth),
        "--out",
        arg(&html),
    ]));
    assert!(
        std::fs::read_to_string(&html)
            .unwrap()
            .contains("requestAnimationFrame")
    );
    // A wrong run kind is named.
    let o = daelstm(&[
        "render",
        "dropout",
        "--run",
        arg(&lstm),
        "--out",
        arg(&fig2),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("lstm3lr"));
}

/// A GIF of `size` with at least `min_frames` frames, whose frames are not all alike.
fn check_gif(path: &Path, size: (u16, u16), min_frames: usize) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: not a GIF: {e}", path.display()));
    assert_eq!((decoder.width(), decoder.height()), size);
    let mut frames = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        frames.push(frame.buffer.to_vec());
    }
    assert!(frames.len() >= min_frames, "{} frames", frames.len());
    let distinct: HashSet<&Vec<u8>> = frames.iter().collect();
    assert!(distinct.len() > frames.len() / 2, "the figures move");
    let colours: HashSet<&[u8]> = frames[0].chunks(4).collect();
    assert!(colours.len() > 8, "{} colours", colours.len());
}

/// Plays the viewer in headless Chromium: two moments of a paused page (scrubbing) and two
/// screenshots of a playing one at different times must show the walk in different poses, while
/// the frozen pose beside it stays put. Needs `chromium`: run by `scripts/viewer-test`.
#[test]
#[ignore = "needs Debian's chromium; scripts/viewer-test runs it"]
fn html_viewer_plays_in_headless_chromium() {
    let tmp = scratch("viewer");
    let (truth, frozen) = cmu_truth_and_frozen();
    let html = tmp.join("viewer.html");
    let rows = [
        Sequence {
            name: "ground truth",
            motion: &truth,
        },
        Sequence {
            name: "zero-velocity",
            motion: &frozen,
        },
    ];
    viewer("CMU 131_01", &rows, &html).unwrap();
    let url = format!("file://{}", html.display());
    let shot = |name: &str, fragment: &str, budget_ms: u32| {
        let png = tmp.join(name);
        let profile = tmp.join(format!("profile-{name}"));
        let o = Command::new(std::env::var("CHROMIUM").unwrap_or_else(|_| "chromium".into()))
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--hide-scrollbars",
                &format!("--user-data-dir={}", profile.display()),
                "--window-size=1000,500",
                &format!("--virtual-time-budget={budget_ms}"),
                &format!("--screenshot={}", png.display()),
                &format!("{url}{fragment}"),
            ])
            .output()
            .expect("chromium runs (apt-get install chromium)");
        assert!(
            png.exists(),
            "no screenshot: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        Picture::png(&png)
    };
    // The panels: left half the truth, right half the frozen pose; below the labels.
    let halves = |p: &Picture| {
        let (w, h) = (p.width, p.height);
        (p.block(0..w / 2, 90..h), p.block(w / 2 + 2..w, 90..h))
    };
    let a = shot("paused-0.png", "#t=0&paused", 500);
    let b = shot("paused-4.png", "#t=4&paused", 500);
    assert_eq!((a.width, a.height), (1000, 500));
    let ((a_walk, a_still), (b_walk, b_still)) = (halves(&a), halves(&b));
    for block in [&a_walk, &a_still, &b_walk] {
        assert!(Picture::count(block, LEFT) > 100 && Picture::count(block, RIGHT) > 100);
    }
    assert_ne!(a_walk, b_walk, "scrubbing to 4 s moves the walk");
    assert_eq!(a_still, b_still, "and leaves the frozen pose where it was");
    // Playing: virtual time runs the animation; two budgets, two moments.
    let early = shot("play-early.png", "", 800);
    let late = shot("play-late.png", "", 3000);
    let ((early_walk, _), (late_walk, _)) = (halves(&early), halves(&late));
    let changed = early_walk
        .iter()
        .zip(&late_walk)
        .filter(|(x, y)| x != y)
        .count();
    assert!(
        changed > 200,
        "the playing figure moved ({changed} pixels changed)"
    );
}
