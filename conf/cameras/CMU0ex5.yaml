# Panoptic CMU0ex5: the first 5 of (3, 6, 12, 13, 23, 10, 16), the cameras of CMU0
name: CMU0ex5
rig: panoptic
cameras: ["00_03", "00_06", "00_12", "00_13", "00_23"]
