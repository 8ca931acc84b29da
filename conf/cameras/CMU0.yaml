# Panoptic CMU0: HD nodes 3, 6, 12, 13, 23 (the paper's training arrangement)
name: CMU0
rig: panoptic
cameras: ["00_03", "00_06", "00_12", "00_13", "00_23"]
