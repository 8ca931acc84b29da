# @package _global_
# Sweep: the recipe ablation, one lever at a time (conf/lever/: each file changes one thing of the
# recipe; `ref` changes nothing). docs/results.md "The recipe ablation" ran it at commit cd0e083
# (64 queries, top-score NMS; its levers then included queries100 and nms_medoid, today's
# defaults) at the budget of experiment=cpu_sweep with two seeds:
#
#   mvgformer-train sweep=recipe experiment=cpu_sweep seed=42,1
#   mvgformer-train sweep=recipe experiment=cpu_sweep lever=ref,queries144      # some levers
#   mvgformer-train sweep=recipe                                                # the main job's budget
#
# Levers combine on the command line like any other override (`+lever@_global_=...` is not
# needed: `lever` is a config group of conf/train.yaml). summary.csv has a row per job and, for
# jobs that differ only in seed, mean / std rows per lever.
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      lever: ref,queries64,queries144,quality_all,tau75,tau300,lr1e-3,lr4e-3,layers2,layers4,knn5,nms_top,nms_mean,input384
sweep_name: recipe
