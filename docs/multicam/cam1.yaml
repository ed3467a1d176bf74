# Camera cam1 of the two-camera example (to the person's left, looking across the hand-over point).
# Run: handtrack serve --config docs/multicam/cam1.yaml
camera: {name: cam1, frame_id: cam1_rgb_optical_frame}
source:
  kind: synthetic
  scenario: arm_handover   # the robot's arm reaches the hand-over point
  shared_world: true       # every camera renders the same world at the same wall-clock moment
  seed: 0
robot:
  position_frame: base              # one hand-over point for every camera, in the base frame
  position_m: [0.5, 0.303, 1.14]
  base_frame_id: base_link
  base_from_camera: {translation_m: [1.6, 1.2, 1.5], rotation_xyzw: [-0.541643, -0.578954, 0.445052, 0.41637]}
output: {frame: base}      # positions in base_link: what the fusion (and a controller) wants
zenoh:
  enabled: true
  connect: ["tcp/127.0.0.1:7447"]   # the fusion service listens here
server: {port: 8002}
