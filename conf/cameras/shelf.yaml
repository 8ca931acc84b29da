# Shelf: its 5 cameras
name: shelf
rig: shelf
cameras: ["0", "1", "2", "3", "4"]
