# Run directories: <repo>/outputs/<task>/runs/<time> and, for multiruns,
# <repo>/outputs/<task>/multiruns/<sweep_name>/<time>/<job number>. Resuming from
# RUN/checkpoints/*.ckpt reuses RUN (mvgformer.run_dir). Jobs keep the caller's working
# directory (job.chdir: false); the log is <run dir>/<task_name>.log.
# SweepSummary writes summary.csv / summary.md into every multirun directory.
run:
  dir: ${mvgformer.run_dir:${oc.select:ckpt_path,null},${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d_%H-%M-%S}}
sweep:
  dir: ${paths.log_dir}/${task_name}/multiruns/${oc.select:sweep_name,adhoc}/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  name: ${task_name}
  chdir: false
callbacks:
  summary:
    _target_: mvgformer.tasks.summary.SweepSummary
