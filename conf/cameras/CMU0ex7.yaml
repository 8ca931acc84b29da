# Panoptic CMU0ex7: the first 7 of (3, 6, 12, 13, 23, 10, 16)
name: CMU0ex7
rig: panoptic
cameras: ["00_03", "00_06", "00_12", "00_13", "00_23", "00_10", "00_16"]
