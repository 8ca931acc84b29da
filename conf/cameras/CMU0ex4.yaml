# Panoptic CMU0ex4: the first 4 of (3, 6, 12, 13, 23, 10, 16)
name: CMU0ex4
rig: panoptic
cameras: ["00_03", "00_06", "00_12", "00_13"]
