//! Open Job Description (specification `jobtemplate-2023-09`, the format AWS Deadline Cloud
//! runs): one job template with a `Shards` step whose task parameter is the shard index, a
//! `Merge` step that depends on it, and a `Report` step (the dailies page) when the job file
//! makes previews.
//!
//! The paths, the binary and the cores per shard are job parameters, defaulting to the plan's,
//! so a submitter can point them at the farm's mount points.

use std::fmt::Write;

use super::{utf8, File, Plan};
use crate::error::{Error, Result};

/// The template's file name (a Deadline Cloud job bundle's).
pub const TEMPLATE: &str = "template.yaml";

/// The parameter values as a Deadline Cloud job bundle holds them.
pub const PARAMETER_VALUES: &str = "parameter_values.yaml";

/// The parameter values as `openjd run -p file://params.json` reads them.
pub const PARAMS: &str = "params.json";

/// `text` as a YAML double-quoted scalar (JSON's string syntax is YAML's).
fn quote(text: &str) -> String {
    serde_json::to_string(text).expect("a string serialises")
}

/// The job template for `plan`.
pub fn files(plan: &Plan) -> Result<Vec<File>> {
    plan.check()?;
    for (what, path) in plan.paths() {
        if utf8(path, what)?.contains("{{") {
            return Err(Error::Argument(format!(
                "{what} {}: `{{{{` starts an Open Job Description format string; rename it",
                path.display()
            )));
        }
    }
    let n = plan.shards;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# omg batch on Open Job Description: the shards, then the merge."
    );
    let _ = writeln!(t, "# Written by `{}`.", plan.command);
    let _ = writeln!(
        t,
        "# Check: openjd check {TEMPLATE}; run here: openjd run {TEMPLATE} -p file://{PARAMS} --step Merge --run-dependencies\n\
         # Deadline Cloud: this folder is a job bundle (deadline bundle submit FOLDER)."
    );
    let _ = writeln!(t, "specificationVersion: jobtemplate-2023-09");
    let _ = writeln!(t, "name: {}", quote(&plan.name));
    let _ = writeln!(t, "parameterDefinitions:");
    // PATH defaults must be relative to the template's folder, so the paths come as parameter
    // values in files of their own beside it.
    let params = [
        (
            "Omg",
            "FILE",
            "NONE",
            &plan.omg,
            "The omg binary the workers run.",
        ),
        ("JobFile", "FILE", "IN", &plan.job_file, "The job file."),
        (
            "OutputDir",
            "DIRECTORY",
            "OUT",
            &plan.out,
            "The batch's output folder, on storage every worker shares.",
        ),
        (
            "TextModel",
            "DIRECTORY",
            "IN",
            &plan.text_model,
            "The text model folder.",
        ),
    ];
    for (name, kind, flow, _, what) in &params {
        let _ = writeln!(t, "- name: {name}");
        let _ = writeln!(t, "  type: PATH");
        let _ = writeln!(t, "  objectType: {kind}");
        let _ = writeln!(t, "  dataFlow: {flow}");
        let _ = writeln!(t, "  description: {}", quote(what));
    }
    let _ = writeln!(t, "- name: Cpus");
    let _ = writeln!(t, "  type: INT");
    let _ = writeln!(t, "  minValue: 1");
    let _ = writeln!(
        t,
        "  description: \"CPU cores per shard; also its omg batch --jobs.\""
    );
    let _ = writeln!(t, "  default: {}", plan.cpus);
    let _ = writeln!(t, "steps:");

    let _ = writeln!(t, "- name: Shards");
    let _ = writeln!(t, "  parameterSpace:");
    let _ = writeln!(t, "    taskParameterDefinitions:");
    let _ = writeln!(t, "    - name: Shard");
    let _ = writeln!(t, "      type: INT");
    let _ = writeln!(t, "      range: \"1-{n}\"");
    host_requirements(&mut t, plan.cpus, plan.memory_mib);
    let shard = format!("{{{{Task.Param.Shard}}}}/{n}");
    let args = [
        "batch",
        "{{Param.JobFile}}",
        "--out",
        "{{Param.OutputDir}}",
        "--text-model",
        "{{Param.TextModel}}",
        "--shard",
        &shard,
        "--jobs",
        "{{Param.Cpus}}",
        "--progress",
        "none",
    ];
    run(&mut t, &args.map(String::from));

    let _ = writeln!(t, "- name: Merge");
    let _ = writeln!(t, "  dependencies:");
    let _ = writeln!(t, "  - dependsOn: Shards");
    host_requirements(&mut t, 1, 512);
    let mut args = vec!["manifest".to_string(), "merge".to_string()];
    args.extend((1..=n).map(|i| format!("{{{{Param.OutputDir}}}}/manifest.shard-{i}-of-{n}.json")));
    args.extend([
        "-o".to_string(),
        "{{Param.OutputDir}}/manifest.json".to_string(),
    ]);
    run(&mut t, &args);

    if plan.previews {
        let _ = writeln!(t, "- name: Report");
        let _ = writeln!(t, "  dependencies:");
        let _ = writeln!(t, "  - dependsOn: Merge");
        host_requirements(&mut t, 1, 512);
        run(
            &mut t,
            &["report".to_string(), "{{Param.OutputDir}}".to_string()],
        );
    }
    let mut values = serde_json::Map::new();
    let mut deadline = String::from(
        "# The job parameters of template.yaml, as `deadline bundle submit` reads them.\nparameterValues:\n",
    );
    for (name, _, _, path, _) in &params {
        let path = utf8(path, name)?;
        values.insert(name.to_string(), path.into());
        let _ = writeln!(deadline, "- name: {name}\n  value: {}", quote(path));
    }
    let values = serde_json::to_string_pretty(&values).expect("values serialise") + "\n";
    Ok(vec![
        File {
            name: TEMPLATE.into(),
            text: t,
            executable: false,
        },
        File {
            name: PARAMETER_VALUES.into(),
            text: deadline,
            executable: false,
        },
        File {
            name: PARAMS.into(),
            text: values,
            executable: false,
        },
    ])
}

/// A step's `hostRequirements`: cores and memory (MiB).
fn host_requirements(t: &mut String, cpus: usize, memory_mib: u64) {
    let _ = writeln!(t, "  hostRequirements:");
    let _ = writeln!(t, "    amounts:");
    let _ = writeln!(t, "    - name: amount.worker.vcpu");
    let _ = writeln!(t, "      min: {cpus}");
    let _ = writeln!(t, "    - name: amount.worker.memory");
    let _ = writeln!(t, "      min: {memory_mib}");
}

/// A step's script: the omg binary with `args`.
fn run(t: &mut String, args: &[String]) {
    let _ = writeln!(t, "  script:");
    let _ = writeln!(t, "    actions:");
    let _ = writeln!(t, "      onRun:");
    let _ = writeln!(t, "        command: \"{{{{Param.Omg}}}}\"");
    let _ = writeln!(t, "        args:");
    for a in args {
        let _ = writeln!(t, "        - {}", quote(a));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::farm::tests::plan;

    #[test]
    fn the_template_has_a_task_per_shard_and_a_merge_after_them() {
        let t = &files(&plan(4, false)).unwrap()[0].text;
        assert!(
            t.contains("specificationVersion: jobtemplate-2023-09\n"),
            "{t}"
        );
        assert!(t.contains("      range: \"1-4\"\n"));
        assert!(t.contains("        - \"{{Task.Param.Shard}}/4\"\n"));
        assert!(t.contains("  - dependsOn: Shards\n"));
        let written = files(&plan(4, false)).unwrap();
        let params: serde_json::Value = serde_json::from_str(&written[2].text).unwrap();
        assert_eq!(params["JobFile"], "/shared/jobs/farm's.toml");
        assert!(written[1]
            .text
            .contains("- name: JobFile\n  value: \"/shared/jobs/farm's.toml\"\n"));
        for i in 1..=4 {
            assert!(t.contains(&format!("manifest.shard-{i}-of-4.json")));
        }
        assert!(!t.contains("name: Report"));
        assert!(files(&plan(4, true)).unwrap()[0]
            .text
            .contains("- name: Report\n  dependencies:\n  - dependsOn: Merge\n"));
        let braces = crate::farm::Plan {
            out: "/shared/{{x}}".into(),
            ..plan(4, false)
        };
        assert!(files(&braces)
            .unwrap_err()
            .to_string()
            .contains("format string"));
    }
}
