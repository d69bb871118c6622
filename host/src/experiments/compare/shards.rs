//! The shards of `experiment compare --shard K/N` (`shard-K-of-N.json`) and their join,
//! `experiment merge`, into the output of one run.

use std::collections::BTreeSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::args::{MergeArgs, Shard};
use super::report::finish;
use super::settings::Settings;
use super::trials::TrialRecord;
use crate::errors::CliError;
use crate::experiments::common::{create_out, write_file};

/// The shard file's format tag.
const SHARD_FORMAT: &str = "active-irl/compare-shard-v1";

/// A shard file.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct ShardFile {
    format: String,
    settings: Settings,
    shard: Shard,
    trials: Vec<TrialRecord>,
    wall_seconds: f64,
}

/// Writes the shard file of `records` into `out` and returns the printed line.
pub(super) fn write_shard(
    settings: Settings,
    shard: Shard,
    records: Vec<TrialRecord>,
    wall: f64,
    out: &Path,
) -> Result<String, CliError> {
    let name = format!("shard-{}-of-{}.json", shard.index, shard.count);
    let ran = records.len();
    let file = ShardFile {
        format: SHARD_FORMAT.into(),
        settings,
        shard,
        trials: records,
        wall_seconds: wall,
    };
    let text =
        serde_json::to_string(&file).map_err(|e| CliError::failure(format!("{name}: {e}")))?;
    let path = write_file(out, &name, &format!("{text}\n"))?;
    Ok(format!(
        "compare shard {}/{}: {} of {} trials, {wall:.2} s; wrote {}\n",
        shard.index,
        shard.count,
        ran,
        file.settings.trials,
        path.display()
    ))
}

/// Reads one shard file and checks its format tag.
fn read_shard(name: &str, path: &Path) -> Result<ShardFile, CliError> {
    let bytes = crate::io::open_input(name, path).and_then(|f| crate::io::read_limited(name, f))?;
    let file: ShardFile = serde_json::from_slice(&bytes)
        .map_err(|e| CliError::input(format!("{name}: not a compare shard: {e}")))?;
    if file.format != SHARD_FORMAT {
        return Err(CliError::input(format!(
            "{name}: format: {:?}, expected {SHARD_FORMAT:?}",
            file.format
        )));
    }
    Ok(file)
}

/// The shards read so far: their common settings and shard count, the shards seen, their
/// trials and their summed wall time.
#[derive(Default)]
struct Joined {
    settings: Option<Settings>,
    count: Option<usize>,
    seen_shards: BTreeSet<usize>,
    records: Vec<TrialRecord>,
    wall: f64,
}

impl Joined {
    /// Adds the shard `file` (read from `name`) after checking it against the shards before
    /// it (the first of which is `first`).
    fn add(&mut self, name: &str, file: ShardFile, first: &Path) -> Result<(), CliError> {
        match &self.settings {
            None => self.settings = Some(file.settings.clone()),
            Some(s) if *s != file.settings => {
                return Err(CliError::input(format!(
                    "{name}: settings: differ from those of {}",
                    first.display()
                )));
            }
            Some(_) => {}
        }
        match self.count {
            None => self.count = Some(file.shard.count),
            Some(n) if n != file.shard.count => {
                return Err(CliError::input(format!(
                    "{name}: shard: one of {}, but {} is one of {n}",
                    file.shard.count,
                    first.display()
                )));
            }
            Some(_) => {}
        }
        if !self.seen_shards.insert(file.shard.index) {
            return Err(CliError::input(format!(
                "{name}: shard {}/{} is given twice",
                file.shard.index, file.shard.count
            )));
        }
        let st = self.settings.as_ref().unwrap_or(&file.settings);
        check_trials(name, st, &file)?;
        self.wall += file.wall_seconds;
        self.records.extend(file.trials);
        Ok(())
    }
}

/// Checks that every trial of the shard belongs to it and has a run per criterion with a
/// value per size.
fn check_trials(name: &str, st: &Settings, file: &ShardFile) -> Result<(), CliError> {
    let sizes = st.sizes().len();
    for r in &file.trials {
        let ok = r.trial as usize % file.shard.count == file.shard.index
            && r.runs.len() == st.criteria.len()
            && r.runs
                .iter()
                .all(|c| c.errors.len() == sizes && c.evd.len() == sizes);
        if !ok {
            return Err(CliError::input(format!(
                "{name}: trials: trial {} does not belong to this shard or has the wrong shape",
                r.trial
            )));
        }
    }
    Ok(())
}

/// Runs `experiment merge`.
pub fn merge(args: &MergeArgs) -> Result<String, CliError> {
    let mut joined = Joined::default();
    for path in &args.shards {
        let name = path.display().to_string();
        let file = read_shard(&name, path)?;
        joined.add(&name, file, &args.shards[0])?;
    }
    let Joined {
        settings,
        count,
        seen_shards,
        mut records,
        wall,
    } = joined;
    let (Some(st), Some(n)) = (settings, count) else {
        return Err(CliError::input("experiment merge: give the shard files"));
    };
    if let Some(missing) = (0..n).find(|k| !seen_shards.contains(k)) {
        return Err(CliError::input(format!(
            "experiment merge: shard {missing}/{n} is missing"
        )));
    }
    records.sort_by_key(|r| r.trial);
    let expected: Vec<u64> = (0..st.trials as u64).collect();
    let got: Vec<u64> = records.iter().map(|r| r.trial).collect();
    if got != expected {
        return Err(CliError::input(format!(
            "experiment merge: the shards hold trials {got:?}, expected 0 to {}",
            st.trials - 1
        )));
    }
    let out = match &args.out {
        Some(o) => o.clone(),
        None => args.shards[0]
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default(),
    };
    create_out(&out)?;
    let mut text = finish(&st, &records, &out)?;
    text.push_str(&format!(
        "merged {n} shards ({wall:.2} s of shard wall time in all)\n"
    ));
    Ok(text)
}
