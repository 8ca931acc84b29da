# The published MVGFormer (configs/panoptic/knn5-lr4-q1024.yaml of the official code): the sizes and
# post-processing the released checkpoint mvgformer_q1024_model.pth.tar was trained with. Load that
# file with `mvgformer-import-official src=... out=...ckpt` (or give it to mvgformer-eval as ckpt=
# directly); docs/protocol.md section 7 lists the key mapping. The published eval-time behaviours
# are switched on (docs/official.md): all queries through every layer with the unselected ones at
# exactly 0 (query_flow), the unnormalised float32 SVD DLT after an unguarded undistortion
# (triangulation), the division by z + 1e-5 without a depth test (projection). The forward then
# equals the official one layer by layer (tests/model/test_official_fixture.py).
defaults:
  - mvgformer_paper
  - _self_

net:                           # everything else is model=mvgformer_paper's (the published sizes)
  query_flow: official
  triangulation: official
  projection: official
