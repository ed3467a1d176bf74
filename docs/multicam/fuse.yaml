# The fusion service of the two-camera example.
# Run: handtrack fuse --config docs/multicam/fuse.yaml
fuse:
  cameras: [cam0, cam1]     # camera.name of each server; they publish in base_link already
  name: fused               # output: handtrack/fused/hand_followed
robot: {base_frame_id: base_link}
zenoh:
  listen: ["tcp/127.0.0.1:7447"]
server: {port: 8000}
