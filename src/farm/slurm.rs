//! Slurm: `shards.sbatch` (an array job, one `omg batch --shard auto` per task), `merge.sbatch`
//! (the merged manifest, and the dailies page when there are previews), `submit.sh`, which
//! submits the array and then the merge with `--dependency=afterok` on it, and `rerun.sh`, which
//! resubmits some shards (cancelled or failed ones) with a merge of their own.
//!
//! Shard tasks are requeue-safe: `--requeue` lets Slurm rerun a task whose node failed or that
//! an operator requeued, and the rerun resumes from the shard's journal (its lock names the same
//! array task, so the rerun takes it over at once). Logs append (`--open-mode=append`), one file
//! per shard, so a rerun's log follows the killed one's.

use std::fmt::Write;
use std::path::Path;

use super::{shell_quote as q, utf8, File, Plan};
use crate::error::Result;

/// The Slurm files for `plan`, whose logs go to `templates/logs` (the folder the files are
/// written to, absolute).
pub fn files(plan: &Plan, templates: &Path) -> Result<Vec<File>> {
    plan.check()?;
    let logs = templates.join("logs");
    let logs = utf8(&logs, "the templates folder")?;
    let omg = q(utf8(&plan.omg, "the omg binary")?);
    let out = utf8(&plan.out, "the output folder")?;
    let n = plan.shards;

    let mut shards = String::new();
    let _ = writeln!(shards, "#!/bin/bash");
    let _ = writeln!(shards, "#SBATCH --job-name={}", q(&plan.name));
    let _ = writeln!(shards, "#SBATCH --array=1-{n}");
    let _ = writeln!(shards, "#SBATCH --cpus-per-task={}", plan.cpus);
    let _ = writeln!(shards, "#SBATCH --mem={}M", plan.memory_mib);
    let _ = writeln!(shards, "#SBATCH --output={logs}/shard-%a-of-{n}.log");
    let _ = writeln!(shards, "#SBATCH --open-mode=append");
    let _ = writeln!(shards, "#SBATCH --requeue");
    header(&mut shards, plan, "one shard of the batch per array task");
    let _ = writeln!(
        shards,
        "# Every shard writes only its own files, journal and manifest under the output folder.\n\
         # A requeued shard resumes from its journal; rerun.sh I reruns shard I alone (the array\n\
         # task ID is the shard, of OMG_SHARD_COUNT).\n\
         set -euo pipefail\n\
         export OMG_SHARD_COUNT={n}\n\
         echo \"omg: shard ${{SLURM_ARRAY_TASK_ID}}/{n} on $(hostname), start \
         $((${{SLURM_RESTART_COUNT:-0}} + 1))\"\n\
         exec {omg} batch {} \\\n    --out {} \\\n    --text-model {} \\\n    \
         --shard auto --jobs \"${{SLURM_CPUS_PER_TASK:-{}}}\" --progress none",
        q(utf8(&plan.job_file, "the job file")?),
        q(out),
        q(utf8(&plan.text_model, "the text model")?),
        plan.cpus,
    );

    let mut merge = String::new();
    let _ = writeln!(merge, "#!/bin/bash");
    let _ = writeln!(
        merge,
        "#SBATCH --job-name={}",
        q(&format!("{}-merge", plan.name))
    );
    let _ = writeln!(merge, "#SBATCH --cpus-per-task=1");
    let _ = writeln!(merge, "#SBATCH --mem=512M");
    let _ = writeln!(merge, "#SBATCH --output={logs}/merge.log");
    let _ = writeln!(merge, "#SBATCH --open-mode=append");
    header(
        &mut merge,
        plan,
        "the merge, once every shard has succeeded",
    );
    let _ = writeln!(merge, "set -euo pipefail");
    let _ = write!(merge, "{omg} manifest merge");
    for m in plan.shard_manifests() {
        let _ = write!(merge, " \\\n    {}", q(utf8(&m, "the output folder")?));
    }
    let _ = writeln!(merge, " \\\n    -o {}", q(&format!("{out}/manifest.json")));
    if plan.previews {
        let _ = writeln!(merge, "{omg} report {}", q(out));
    }

    let submit = format!(
        "#!/usr/bin/env bash\n\
         # Submits the batch to Slurm: the shard array, then the merge once every shard succeeded.\n\
         # Written by `{}`.\n\
         set -euo pipefail\n\
         here=\"$(cd \"$(dirname \"${{BASH_SOURCE[0]}}\")\" && pwd)\"\n\
         {}\
         echo \"omg: submitted the shards as array job $shards (1-{n}) and the merge as job $merge\"\n\
         echo \"omg: logs in $here/logs; the merged manifest will be {}/manifest.json\"\n",
        plan.command,
        chain("\"$@\"", "\"$@\" "),
        out
    );

    let rerun = format!(
        "#!/usr/bin/env bash\n\
         # Reruns some shards as a new array job, then the merge once they succeed: after a shard\n\
         # was cancelled (scancel) or failed, which cancels the first merge. `bash rerun.sh 2 5`.\n\
         # Each resumes from its journal. Written by `{}`.\n\
         set -euo pipefail\n\
         here=\"$(cd \"$(dirname \"${{BASH_SOURCE[0]}}\")\" && pwd)\"\n\
         if [[ $# -eq 0 ]]; then echo \"usage: rerun.sh SHARD... (each 1-{n})\" >&2; exit 2; fi\n\
         list=\"\"\n\
         for i in \"$@\"; do\n\
         \x20   if ! [[ \"$i\" =~ ^[0-9]+$ ]] || (( i < 1 || i > {n} )); then\n\
         \x20       echo \"rerun.sh: shard $i: expected a number from 1 to {n}\" >&2; exit 2\n\
         \x20   fi\n\
         \x20   list=\"${{list:+$list,}}$i\"\n\
         done\n\
         {}\
         echo \"omg: submitted shards $list as array job $shards and the merge as job $merge\"\n",
        plan.command,
        chain("--array=\"$list\"", "")
    );

    Ok(vec![
        File {
            name: "shards.sbatch".into(),
            text: shards,
            executable: false,
        },
        File {
            name: "merge.sbatch".into(),
            text: merge,
            executable: false,
        },
        File {
            name: "submit.sh".into(),
            text: submit,
            executable: true,
        },
        File {
            name: "rerun.sh".into(),
            text: rerun,
            executable: true,
        },
    ])
}

/// The lines of `submit.sh` and `rerun.sh` that submit `shards.sbatch` with the sbatch options
/// `shards` (shell words), then `merge.sbatch` with `merge` once that array has succeeded,
/// leaving their job ids in `$shards` and `$merge`.
fn chain(shards: &str, merge: &str) -> String {
    format!(
        "mkdir -p \"$here/logs\"\n\
         shards=\"$(sbatch --parsable {shards} \"$here/shards.sbatch\")\"\n\
         shards=\"${{shards%%;*}}\"\n\
         merge=\"$(sbatch --parsable {merge}--dependency=afterok:\"$shards\" --kill-on-invalid-dep=yes \"$here/merge.sbatch\")\"\n\
         merge=\"${{merge%%;*}}\"\n"
    )
}

/// The comment lines after the `#SBATCH` block.
fn header(text: &mut String, plan: &Plan, what: &str) {
    let _ = writeln!(text, "#\n# omg batch on Slurm: {what}.");
    let _ = writeln!(
        text,
        "# Written by `{}`; submit with submit.sh.",
        plan.command
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::farm::tests::plan;

    #[test]
    fn the_array_covers_every_shard_and_the_merge_reads_each() {
        let files = files(&plan(4, false), Path::new("/shared/out/farm/farm/slurm")).unwrap();
        let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            ["shards.sbatch", "merge.sbatch", "submit.sh", "rerun.sh"]
        );
        let shards = &files[0].text;
        assert!(shards.contains("#SBATCH --array=1-4\n"), "{shards}");
        assert!(shards.contains("#SBATCH --cpus-per-task=4\n"));
        assert!(shards.contains("#SBATCH --mem=1024M\n"));
        assert!(shards.contains("#SBATCH --requeue\n"));
        assert!(shards.contains("--output=/shared/out/farm/farm/slurm/logs/shard-%a-of-4.log"));
        assert!(
            shards.contains(r"'/shared/jobs/farm'\''s.toml'"),
            "{shards}"
        );
        assert!(shards.contains("--shard auto"));
        assert!(shards.contains("export OMG_SHARD_COUNT=4\n"));
        assert!(files[3].executable && files[3].text.contains("i > 4"));
        // Every #SBATCH line comes before the first command, or sbatch ignores it.
        let first_command = shards.find("set -euo").unwrap();
        assert!(shards.rfind("#SBATCH").unwrap() < first_command);
        let merge = &files[1].text;
        for i in 1..=4 {
            assert!(
                merge.contains(&format!("manifest.shard-{i}-of-4.json")),
                "{merge}"
            );
        }
        assert!(!merge.contains("manifest.shard-5-of-4.json"));
        assert!(!merge.contains(" report "), "no previews, no dailies page");
        let with_previews = super::files(&plan(4, true), Path::new("/t")).unwrap();
        assert!(with_previews[1]
            .text
            .contains("omg report /shared/out/farm\n"));
        assert!(files[2].executable && files[2].text.contains("--dependency=afterok:"));
    }
}
