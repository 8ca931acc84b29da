# Number of views on the Panoptic rig: CMU0ex3, CMU0ex4, CMU0 (5), CMU0ex6, CMU0ex7.
name: views
sets:
  CMU0ex3: {source: panoptic, cameras: CMU0ex3}
  CMU0ex4: {source: panoptic, cameras: CMU0ex4}
  CMU0: {source: panoptic, cameras: CMU0}
  CMU0ex6: {source: panoptic, cameras: CMU0ex6}
  CMU0ex7: {source: panoptic, cameras: CMU0ex7}
pcp_sets: []
tables:
  - title: Number of views (Panoptic rig)
    sets: [CMU0ex3, CMU0ex4, CMU0, CMU0ex6, CMU0ex7]
