# Panoptic CMU1: HD nodes 1, 2, 3, 4, 6, 7, 10
name: CMU1
rig: panoptic
cameras: ["00_01", "00_02", "00_03", "00_04", "00_06", "00_07", "00_10"]
