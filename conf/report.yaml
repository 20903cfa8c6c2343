# `python src/report.py runs=[logs/train/multiruns/<dir>,logs/train/runs/<dir>] out=reports/<name>`:
# every metrics.json (evaluations), summary.json (simulated robot runs) and Optuna sweep folder
# under `runs` (searched recursively; single runs and multiruns alike) -> tables (Markdown + CSV),
# figures and report.md in `out` (vergnet/report/). The Markdown is printed to stdout too.
# `python src/report.py compare=[<runA>,<runB>] out=<dir>`: run A vs run B on the same test images
# (per_image.csv): difference with Newcombe's 95 % interval, exact McNemar p, discordant counts,
# written to <out>/comparison.md|json and printed; no report is made.
defaults:
  - _self_
  - paths: default
  - hydra: default

task_name: report
runs:
  - ${paths.log_dir}
out: ${paths.root_dir}/reports/latest
compare: null           # [<run dir or metrics.json>, <run dir or metrics.json>]: a paired comparison
paper_reference: true   # add the paper's published numbers, and ours beside them
skip_bad: false         # true: skip (and list) malformed metrics.json / summary.json instead of failing
dedupe: true            # a checkpoint evaluated twice under identical settings counts once
note: null              # added to every caption, e.g. note="CPU-sized runs"
print: true             # print report.md (or the comparison) to stdout
