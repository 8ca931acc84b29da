# Campus: its 3 cameras
name: campus
rig: campus
cameras: ["0", "1", "2"]
