//! A run folder's result files: one JSON file per trial, written atomically as it finishes,
//! read back for a resume or a merge, and `trials.csv`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::TrialResult;
use crate::vocab::RendererKind;

/// `<policy>__<map>__<trial>`, file-system safe: the name of a trial's files.
pub(crate) fn trial_stem(policy: &str, map: &str, trial: u32) -> String {
    format!("{}__{}__{trial:03}", file_stem(policy), file_stem(map))
}

/// File-system-safe form of a policy spec such as `3dcnn:runs/a`: every character but ASCII
/// letters, digits and `-` becomes `_`.
pub fn file_stem(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Writes one trial as `DIR/trials/<policy>__<map>__<trial>.json`, atomically.
pub fn write_trial_json(dir: &Path, result: &TrialResult) -> std::io::Result<PathBuf> {
    let folder = dir.join("trials");
    std::fs::create_dir_all(&folder)?;
    let path = folder.join(format!(
        "{}.json",
        trial_stem(&result.policy, &result.map, result.trial)
    ));
    let json = serde_json::to_string(result).map_err(std::io::Error::other)?;
    // Whole or absent, so an interrupted run resumes from whole results only.
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, json)?;
    std::fs::rename(&tmp, &path)?;
    Ok(path)
}

/// Every trial result of a run folder, `DIR/trials/*.json`, in file-name order. A file
/// that does not parse is an error naming it.
pub fn read_results(dir: &Path) -> Result<Vec<TrialResult>, String> {
    let folder = dir.join("trials");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&folder)
        .map_err(|e| format!("{}: {e}", folder.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    paths
        .iter()
        .map(|path| {
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            serde_json::from_str(&text)
                .map_err(|e| format!("{}: not a trial result: {e}", path.display()))
        })
        .collect()
}

/// `text` as one CSV field: quoted (and its quotes doubled) when it holds a comma, a quote or
/// a line break, as a policy spec such as `teacher:range=3,memory=1` does.
pub fn csv_field(text: &str) -> std::borrow::Cow<'_, str> {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\"")).into()
    } else {
        text.into()
    }
}

/// One row per trial, without the trajectory: `DIR/trials.csv`.
pub fn write_trials_csv(dir: &Path, results: &[TrialResult]) -> std::io::Result<()> {
    let mut csv = String::from(
        "policy,map,trial,seed,renderer,outcome,farthest_x_m,time_s,min_clearance_m\n",
    );
    for r in results {
        writeln!(
            csv,
            "{},{},{},{},{},{},{:.3},{:.4},{:.4}",
            csv_field(&r.policy),
            csv_field(&r.map),
            r.trial,
            r.seed,
            r.renderer.map_or("none", RendererKind::as_str),
            r.outcome.as_str(),
            r.farthest_x,
            r.time_s,
            r.min_clearance
        )
        .expect("writing to a String cannot fail");
    }
    std::fs::write(dir.join("trials.csv"), csv)
}
