# The in-domain test set of the default training: the Panoptic rig's CMU0 arrangement (the
# synthetic frames of conf/data/synthetic.yaml's CMU0 test set; real Panoptic with
# sources.roots.panoptic=...).
name: in_domain
sets:
  CMU0: {source: panoptic, cameras: CMU0}
pcp_sets: []
tables:
  - title: In-domain (Panoptic rig, CMU0, 5 views)
    sets: [CMU0]
