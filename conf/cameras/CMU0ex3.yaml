# Panoptic CMU0ex3: the first 3 of (3, 6, 12, 13, 23, 10, 16)
name: CMU0ex3
rig: panoptic
cameras: ["00_03", "00_06", "00_12"]
