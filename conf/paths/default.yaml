# Where things go. root_dir is the checkout the package is installed from (pip install -e .),
# so runs land in <repo>/outputs from any working directory.
root_dir: ${mvgformer.root:}
data_dir: ${paths.root_dir}/data             # real datasets (data=panoptic|shelf|campus read <data_dir>/<dataset>)
log_dir: ${paths.root_dir}/outputs           # run and multirun directories
cache_dir: ${oc.env:MVGFORMER_CACHE_DIR,${paths.log_dir}/cache}   # pre-trained backbones
output_dir: ${hydra:runtime.output_dir}      # this run's directory
work_dir: ${hydra:runtime.cwd}
