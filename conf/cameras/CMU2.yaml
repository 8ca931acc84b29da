# Panoptic CMU2: HD nodes 12, 16, 18, 19, 22, 23, 30
name: CMU2
rig: panoptic
cameras: ["00_12", "00_16", "00_18", "00_19", "00_22", "00_23", "00_30"]
