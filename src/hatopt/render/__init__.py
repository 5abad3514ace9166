"""Pictures of the robot: mesh snapshots and GIFs (matplotlib), and a self-contained HTML animation (meshcat)."""
