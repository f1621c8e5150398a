//! Recipe files: a `daelstm train` command written down as TOML (`recipes/*.toml`).
//!
//! Each key is a `train` flag without its dashes, and each value is what the flag takes: a
//! number, a string, `true` for a switch, a list for a comma-separated flag. `--recipe FILE`
//! puts the file's flags first, so that every flag on the command line overrides it.
//!
//! `train --model dae-lstm --data h36m:DIR --out RUN`, with no other flag, trains by
//! [`H36M_DEFAULT`]: the recipe that meets the most of the long-term issue's targets.
//! `--data bvh:DIR` instead trains by [`BVH_DEFAULT`], the shipped walk model's recipe: steerable,
//! reading the root in its facing, unless DIR's root cannot travel and turn.
//! `--without-test-copies` picks data, not a recipe, so it keeps the recipe too. Any other
//! flag keeps the plain defaults, so that every command written down trains as it did.

use std::ffi::OsString;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::CommandFactory;
use daelstm_core::Motion;
use daelstm_core::dataset::DataSpec;
use daelstm_core::steering::Steering;

/// Flags that name one run rather than a recipe: they stay on the command line.
const NOT_IN_RECIPES: [&str; 4] = ["recipe", "out", "resume", "stop-after"];

/// The recipe of a DAE-LSTM of Human3.6M asked for with no other flag.
pub const H36M_DEFAULT: &str = include_str!("../../../recipes/h36m-four-actions-dae-lstm.toml");

/// The recipe of a DAE-LSTM of a BVH folder asked for with no other flag: the shipped walk
/// model's, whose fed-back windows keep a minute of motion alive. The paper's plain recipe
/// fine-tunes on true frames only, and its rollouts fade.
pub const BVH_DEFAULT: &str = include_str!("../../../recipes/cmu-walk-dae-lstm.toml");

/// `text`'s flags, as `daelstm train` would read them; `name` names the file in errors.
pub fn flags(text: &str, name: &str) -> Result<Vec<String>> {
    let table: toml::Table = text
        .parse()
        .with_context(|| format!("{name}: not a recipe (TOML of `flag = value` lines)"))?;
    let train = crate::Cli::command();
    let train = train
        .find_subcommand("train")
        .expect("daelstm has a train command");
    let mut argv = Vec::new();
    for (key, value) in &table {
        let known = train
            .get_arguments()
            .any(|a| a.get_long() == Some(key.as_str()));
        if !known {
            bail!("{name}: `{key}` is not a flag of daelstm train (see daelstm train --help)");
        }
        if NOT_IN_RECIPES.contains(&key.as_str()) {
            bail!("{name}: `{key}` names one run: give --{key} on the command line");
        }
        let scalar = |v: &toml::Value| match v {
            toml::Value::String(s) => Ok(s.clone()),
            toml::Value::Integer(i) => Ok(i.to_string()),
            toml::Value::Float(f) => Ok(f.to_string()),
            other => bail!(
                "{name}: `{key}` is {}, where a number or a string is wanted",
                other.type_str()
            ),
        };
        match value {
            toml::Value::Boolean(true) => argv.push(format!("--{key}")),
            toml::Value::Boolean(false) => {}
            toml::Value::Array(items) => {
                let items: Result<Vec<_>> = items.iter().map(scalar).collect();
                argv.push(format!("--{key}"));
                argv.push(items?.join(","));
            }
            v => {
                argv.push(format!("--{key}"));
                argv.push(scalar(v)?);
            }
        }
    }
    Ok(argv)
}

/// `argv` with a `train` command's `--recipe FILE` replaced by the file's flags, put right after
/// `train` so that the command line's own flags win; [`H36M_DEFAULT`]'s or [`BVH_DEFAULT`]'s
/// flags where the command asks for a DAE-LSTM of that data and nothing else. Other commands
/// pass through unchanged.
pub fn expand(argv: Vec<OsString>) -> Result<Vec<OsString>> {
    if argv.get(1).and_then(|a| a.to_str()) != Some("train") {
        return Ok(argv);
    }
    let (head, rest) = argv.split_at(2);
    let mut own = Vec::with_capacity(rest.len());
    let mut recipes = Vec::new();
    let mut args = rest.iter();
    while let Some(arg) = args.next() {
        let text = arg.to_string_lossy();
        if text == "--recipe" {
            match args.next() {
                Some(file) => recipes.push(PathBuf::from(file)),
                // Left for clap, which says what is missing.
                None => own.push(arg.clone()),
            }
        } else if let Some(file) = text.strip_prefix("--recipe=") {
            recipes.push(PathBuf::from(file));
        } else {
            own.push(arg.clone());
        }
    }
    let mut out = head.to_vec();
    if let Some((text, name, data)) = recipes.is_empty().then(|| default_recipe(&own)).flatten() {
        let mut recipe = flags(text, name)?;
        if let Some(why) = data.strip_prefix("bvh:").and_then(cannot_steer) {
            println!(
                "{why}: training reads the root of {} as recorded, not in its facing",
                &data["bvh:".len()..]
            );
            if let Some(at) = recipe.iter().position(|f| f == "--control") {
                recipe.drain(at..at + 2);
            }
        }
        out.extend(recipe.into_iter().map(OsString::from));
    }
    for file in &recipes {
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("--recipe: cannot read {}", file.display()))?;
        out.extend(
            flags(&text, &file.display().to_string())?
                .into_iter()
                .map(OsString::from),
        );
    }
    out.extend(own);
    Ok(out)
}

/// Why the first take of the BVH folder `dir` cannot be read in its facing, as the walk
/// recipe's `--control` reads it; `None` when it can, or when the folder does not load, which
/// `train` then reports. A root without x and z channels, say, cannot travel.
fn cannot_steer(dir: &str) -> Option<String> {
    let spec: DataSpec = format!("bvh:{dir}").parse().ok()?;
    let index = spec.index().ok()?;
    let first: Motion = index.clips.iter().find_map(|c| index.load(c).ok())?;
    Steering::supports(&first.skeleton)
        .err()
        .map(|e| e.to_string())
}

/// The default recipe, its file's name and the data, where a `train` command's own flags are
/// `--model dae-lstm`, `--data h36m:DIR` or `bvh:DIR`, perhaps `--without-test-copies`, and the
/// run's own (`--out`, `--resume`, `--stop-after`).
fn default_recipe(own: &[OsString]) -> Option<(&'static str, &'static str, String)> {
    let (mut model, mut data) = (false, None);
    let mut args = own.iter().map(|a| a.to_string_lossy());
    while let Some(arg) = args.next() {
        let flag = arg.strip_prefix("--")?;
        let (name, inline) = match flag.split_once('=') {
            Some((name, value)) => (name, Some(value.to_string())),
            None => (flag, None),
        };
        let mut value = || {
            inline
                .clone()
                .or_else(|| args.next().map(|v| v.into_owned()))
        };
        match name {
            "resume" | "without-test-copies" => {}
            "out" | "stop-after" => {
                value();
            }
            "model" => model = value().as_deref() == Some("dae-lstm"),
            "data" => {
                data = match value() {
                    Some(v) if v.starts_with("h36m:") => {
                        Some((H36M_DEFAULT, "recipes/h36m-four-actions-dae-lstm.toml", v))
                    }
                    Some(v) if v.starts_with("bvh:") => {
                        Some((BVH_DEFAULT, "recipes/cmu-walk-dae-lstm.toml", v))
                    }
                    _ => None,
                }
            }
            _ => return None,
        }
    }
    data.filter(|_| model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// `daelstm train`'s flags alone, parsed as `main` parses them.
    #[derive(Parser)]
    #[command(args_override_self = true)]
    struct Train {
        #[command(flatten)]
        args: crate::train::TrainArgs,
    }

    fn root() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    /// `argv` (after `train`) as the flags it sets, the run folder left out.
    fn parsed(argv: &[String]) -> String {
        let mut full = vec!["train".to_string()];
        full.extend_from_slice(argv);
        let mut args = Train::try_parse_from(&full)
            .expect("train parses the flags")
            .args;
        args.out = PathBuf::new();
        format!("{args:?}")
    }

    /// `daelstm train` with `args`, as [`expand`] rewrites it, the program and `train` left out.
    fn expanded(args: &[&str]) -> Vec<String> {
        let argv = ["daelstm", "train"].iter().chain(args).map(OsString::from);
        let out = expand(argv.collect()).unwrap();
        out.into_iter()
            .skip(2)
            .map(|a| a.into_string().unwrap())
            .collect()
    }

    /// The recipe of each shipped model gives the flags its run.json recorded.
    #[test]
    fn shipped_recipes_are_the_commands_that_made_the_models() {
        for (recipe, model) in [
            ("cmu-walk-dae-lstm", "cmu-walk-dae-lstm"),
            ("bandai-steer-dae-lstm", "bandai-steer-dae-lstm"),
        ] {
            let run: serde_json::Value = serde_json::from_slice(
                &std::fs::read(root().join("models").join(model).join("run.json")).unwrap(),
            )
            .unwrap();
            let command: Vec<String> = run["command"]
                .as_array()
                .unwrap()
                .iter()
                .skip(2)
                .map(|a| a.as_str().unwrap().to_string())
                .collect();
            let file = root().join("recipes").join(format!("{recipe}.toml"));
            let mut from_recipe = flags(&std::fs::read_to_string(&file).unwrap(), recipe).unwrap();
            from_recipe.extend(["--out".into(), "elsewhere".into()]);
            assert_eq!(parsed(&from_recipe), parsed(&command), "{recipe}");
        }
    }

    /// Every recipe in recipes/ names a model and parses as `daelstm train` flags.
    #[test]
    fn every_recipe_parses() {
        let mut seen = 0;
        for entry in std::fs::read_dir(root().join("recipes")).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            let mut argv = flags(&text, &path.display().to_string()).unwrap();
            assert!(argv.contains(&"--model".to_string()), "{}", path.display());
            argv.extend(["--out".into(), "x".into()]);
            parsed(&argv);
            seen += 1;
        }
        assert!(seen >= 5, "{seen} recipes");
    }

    /// Flags on the command line win over the recipe's, lists included.
    #[test]
    fn the_command_line_overrides_the_recipe() {
        let dir = std::env::temp_dir().join(format!("daelstm-recipe-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("r.toml");
        std::fs::write(
            &file,
            "model = \"dae\"\nepochs = 20\nnoise = [0.01, 0.02]\n",
        )
        .unwrap();
        let argv = ["daelstm", "train", "--epochs", "3", "--recipe"]
            .into_iter()
            .map(OsString::from)
            .chain([file.clone().into_os_string()])
            .chain(["--noise", "0.5", "--data", "h36m:d", "--out", "o"].map(OsString::from))
            .collect();
        let expanded: Vec<String> = expand(argv)
            .unwrap()
            .into_iter()
            .map(|a| a.into_string().unwrap())
            .collect();
        let text = parsed(&expanded[2..]);
        assert!(text.contains("epochs: Some(3)"), "{text}");
        assert!(text.contains("noise: Some([0.5])"), "{text}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// `--model dae-lstm --data h36m:DIR` alone trains the default recipe on DIR; one more flag
    /// and it does not.
    #[test]
    fn a_dae_lstm_of_h36m_alone_trains_the_default_recipe() {
        let expanded = |extra: &[&str]| {
            let base = ["--model", "dae-lstm", "--data=h36m:d", "--out", "o"];
            expanded(&[&base[..], extra].concat())
        };
        let mut wanted = flags(H36M_DEFAULT, "default").unwrap();
        wanted.extend(["--data".into(), "h36m:d".into(), "--out".into(), "o".into()]);
        let default = expanded(&["--resume", "--stop-after", "3"]);
        wanted.extend(["--resume".into(), "--stop-after".into(), "3".into()]);
        assert_eq!(parsed(&default), parsed(&wanted));
        assert!(
            default.contains(&"--action-input".to_string()),
            "{default:?}"
        );
        // Leaving out the test copies picks the data, and keeps the recipe.
        let without = expanded(&["--without-test-copies"]);
        assert!(
            without.contains(&"--action-input".to_string()),
            "{without:?}"
        );
        for extra in [
            &["--epochs", "3"][..],
            &["--action-input"],
            &["--model", "erd"],
        ] {
            // Nothing is put in: the command is as typed.
            assert_eq!(expanded(extra).len(), 5 + extra.len(), "{extra:?}");
        }
    }

    /// `--model dae-lstm --data bvh:DIR` alone trains the walk recipe on DIR, at its 30 fps and
    /// with its fed-back windows; `--fps` or any other flag leaves the plain defaults.
    #[test]
    fn a_dae_lstm_of_a_bvh_folder_alone_trains_the_walk_recipe() {
        let of_mine = |extra: &[&str]| {
            expanded(&[&["--model", "dae-lstm", "--data", "bvh:mine"][..], extra].concat())
        };
        let mut wanted = flags(BVH_DEFAULT, "default").unwrap();
        wanted.extend([
            "--data".into(),
            "bvh:mine".into(),
            "--out".into(),
            "o".into(),
        ]);
        let text = parsed(&of_mine(&["--out", "o"]));
        assert_eq!(text, parsed(&wanted));
        assert!(text.contains("bvh:mine"), "{text}");
        assert!(text.contains("fed_back: 50"), "{text}");
        for extra in [
            &["--out", "o", "--fps", "30"][..],
            &["--out", "o", "--residual"],
        ] {
            assert_eq!(of_mine(extra).len(), 4 + extra.len(), "{extra:?}");
        }
        // Other data keeps the plain defaults too.
        assert_eq!(
            expanded(&["--model", "dae-lstm", "--data", "cmu:d"]).len(),
            4
        );
    }

    /// A folder's default reads the root in its facing, as the walk model's recipe does, where
    /// the root can travel and turn; a root without position channels is read as recorded.
    #[test]
    fn a_bvh_folder_trains_steerable_by_default_where_its_root_can_turn() {
        let still = std::env::temp_dir().join(format!("daelstm-still-root-{}", std::process::id()));
        std::fs::create_dir_all(&still).unwrap();
        std::fs::write(
            still.join("still.bvh"),
            "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  \
             End Site\n  {\n    OFFSET 0 10 0\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n\
             0 0 0\n0 1 0\n",
        )
        .unwrap();
        for (dir, steered) in [
            (root().join("tests/fixtures/cmu"), true),
            (root().join("tests/fixtures/cmu-walk"), true),
            (still.clone(), false),
        ] {
            let data = format!("bvh:{}", dir.display());
            let text = parsed(&expanded(&[
                "--model", "dae-lstm", "--data", &data, "--out", "o",
            ]));
            let control = text.contains(r#"control: Some("heading,speed")"#);
            assert_eq!(control, steered, "{}: {text}", dir.display());
            assert!(text.contains("fed_back: 50"), "{text}");
        }
        std::fs::remove_dir_all(&still).unwrap();
    }

    /// A key that is no flag, a run's own flag and a wrong type are refused, naming file and key.
    #[test]
    fn bad_recipes_are_refused_with_the_file_and_key() {
        for (text, wanted) in [
            ("modle = \"dae\"", "`modle` is not a flag"),
            ("out = \"runs/x\"", "`out` names one run"),
            ("epochs = { a = 1 }", "`epochs` is table"),
            ("epochs = ", "not a recipe"),
        ] {
            let err = flags(text, "recipes/bad.toml").unwrap_err();
            let message = format!("{err:#}");
            assert!(message.contains("recipes/bad.toml"), "{message}");
            assert!(message.contains(wanted), "{message}");
        }
    }
}
