# Panoptic CMU3: HD nodes 10, 12, 16, 18
name: CMU3
rig: panoptic
cameras: ["00_10", "00_12", "00_16", "00_18"]
