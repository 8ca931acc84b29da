# Run directories: <repo>/outputs/<task>/runs/<time> and, for multiruns,
# <repo>/outputs/<task>/multiruns/<sweep_name>/<time>/<job number>. Resuming from
# RUN/checkpoints/*.ckpt reuses RUN (mvgformer.run_dir). Jobs keep the caller's working
# directory (job.chdir: false); the log is <run dir>/<task_name>.log.
# SweepSummary writes summary.csv / summary.md into every multirun directory.
run:
  dir: ${mvgformer.run_dir:${oc.select:ckpt_path,null},${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d_%H-%M-%S}}
sweep:
  # resume=true: the latest sweep of this name (its finished jobs are skipped, interrupted ones
  # resume from last.ckpt, failed ones run again; hydra.sweep.dir=DIR resumes DIR the same way)
  dir: ${mvgformer.sweep_dir:${oc.select:resume,false},${paths.log_dir}/${task_name}/multiruns/${oc.select:sweep_name,adhoc},${now:%Y-%m-%d_%H-%M-%S}}
  # a job's directory is chosen by its overrides, not its index (mvgformer.tasks.sweep_jobs): a
  # resumed sweep (reordered, extended, shrunk) maps every job to its own directory, a finished
  # job's directory is never entered again (its launch writes to .skipped/<job>), a new override
  # set gets a new number
  subdir: ${mvgformer.job_subdir:${hydra.sweep.dir},${hydra.job.num}}
job:
  name: ${task_name}
  chdir: false
callbacks:
  summary:
    _target_: mvgformer.tasks.summary.SweepSummary
